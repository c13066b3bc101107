"""hybridgen: DH arm file -> C for kinematically stable hybrid position/force control."""

__version__ = "0.1.0"

from .controller import Controller  # noqa: E402
from .loader import HybridgenError, Library, load  # noqa: E402

__all__ = ["Controller", "HybridgenError", "Library", "load", "__version__"]
