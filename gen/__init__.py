"""hybridgen: an arm file or URDF -> C for kinematically stable hybrid position/force control.

The command ``hybridgen`` generates a kit (``hybridgen codegen panda --out panda/``); from Python,
with numpy only:

    load(folder)          the kit's compiled library: a Library, its C functions without the
                          prefix (lib.fk, lib.hybrid_step, ...), each with help() and keywords
    Controller(lib, ...)  the sampled C controller of a library, one step per period
    HybridgenError        a C function returned an error status (its name in the message)
    NotAKitError          load was given something that is not a generated folder

    lib = hybridgen.load("panda")
    tau = lib.hybrid_step(q, qd, T_des, S, f, f_des, kp=400, kv=40, kf=0.5, formulation="damped")

The documentation ships with the package: ``hybridgen docs api``.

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


def __dir__() -> list[str]:
    """The lazy names too, so that dir(), help() and tab completion show the API."""
    return sorted(set(globals()) | set(__all__))
