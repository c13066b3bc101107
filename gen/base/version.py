"""The package's version, a leaf every layer may import (the package root imports the loader)."""

__version__ = "0.1.0"
