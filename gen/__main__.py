"""`python -m hybridgen`: the same as the `hybridgen` command."""

import sys

from .cli.entry import main

sys.exit(main())
