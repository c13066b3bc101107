"""hybridgen: an arm file or URDF -> C for kinematically stable hybrid position/force control.

The package's layers, each a sub-package, import only the layers below them (tests/test_layers.py):

    cli        the command line, one module per command family
    analysis   analyses of the closed loop on a generated library (stability, paper, contact, ...)
    evidence   the product's own checks: the numpy reference, verification, robustness, firmware
    library    using a generated library from Python (the ctypes loader, the C controller's face)
    kit        emitting and building a kit: contract, emit, build, footprint, codegen
    symbolic   the CasADi model and kernels, and the C printer
    arm        reading and validating arm files and URDFs
    base       leaves used by all: output folders, package resources, the version
"""

from .base.version import __version__

__all__ = ["Controller", "HybridgenError", "Library", "NotAKitError", "load", "__version__"]


def __getattr__(name: str):
    """``load``, ``Library``, ``Controller`` and the errors, imported on first use (numpy with
    them), so that the `hybridgen` command's Ctrl-C guard (hybridgen.cli.entry) is in place
    before any import."""
    if name == "Controller":
        from .library import controller

        return controller.Controller
    if name in __all__:
        from .library import loader

        return getattr(loader, name)
    raise AttributeError(f"module 'hybridgen' has no attribute {name!r}")
