"""Files the package reads at run time, found through the package itself (never the current
folder): the templates, the bundled arm files, the examples and the docs, installed inside the
wheel as ``hybridgen.templates``, ``hybridgen.arms``, ``hybridgen.examples`` and
``hybridgen.docs`` (``templates/``, ``arms/``, ``examples/`` and ``docs/`` in the checkout)."""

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


def bundled_name(path: str | Path) -> str | None:
    """The name of the bundled arm whose file ``path`` is (``panda`` for its panda.yaml), or None:
    how messages and suggested commands name it, rather than by where the package is installed."""
    path = Path(path)
    bundled = bundled_arm(path.stem)
    return path.stem if bundled is not None and bundled.resolve() == path.resolve() else None


def example_dir(name: str = "control_loop") -> Path:
    """The folder of a shipped example (``examples/control_loop`` in the checkout)."""
    return Path(str(files("hybridgen.examples"))) / name


def docs_dir() -> Path:
    """The docs folder (``docs/`` in the checkout): one Markdown file per topic."""
    return Path(str(files("hybridgen.docs")))


def doc_topics() -> dict[str, Path]:
    """Topic (``arm-file``) -> its Markdown file, sorted by topic."""
    return {p.stem: p for p in sorted(docs_dir().glob("*.md"))}
