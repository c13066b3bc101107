"""`python -m hybridgen`: the same as the `hybridgen` command."""

import sys

from .cli.app import main

sys.exit(main())
