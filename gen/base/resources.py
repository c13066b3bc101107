"""Files the package reads at run time, found through the package itself (never the current
folder): the templates and the bundled arm files, installed inside the wheel as
``hybridgen.templates`` and ``hybridgen.arms`` (``templates/`` and ``arms/`` in the checkout)."""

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
