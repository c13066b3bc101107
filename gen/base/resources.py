"""Files the package reads at run time, found through the package itself (never the current
folder): the templates and the bundled arm files, installed inside the wheel as
``hybridgen.templates``, ``hybridgen.arms`` and ``hybridgen.examples`` (``templates/``, ``arms/``
and ``examples/`` in the checkout)."""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path


def template_dir(*parts: str) -> Path:
    """The templates folder, or a subfolder of it (``template_dir("firmware")``)."""
    return Path(str(files("hybridgen.templates"))).joinpath(*parts)


def arms_dir() -> Path:
    return Path(str(files("hybridgen.arms")))


def bundled_arms() -> list[Path]:
    """The arm files shipped with hybridgen, sorted by name."""
    return sorted(arms_dir().glob("*.yaml"))


def bundled_arm(name: str) -> Path | None:
    """The bundled arm file called ``name`` (``"panda"``), or None."""
    path = arms_dir() / f"{name}.yaml"
    return path if path.is_file() else None


def example_dir(name: str = "control_loop") -> Path:
    """The folder of a shipped example (``examples/control_loop`` in the checkout)."""
    return Path(str(files("hybridgen.examples"))) / name
