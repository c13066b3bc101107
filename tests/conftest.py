"""Shared fixtures: bundled arms compiled from their committed generated/ sources."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

from hybridgen import armfile, build, load
from hybridgen.verify import sample_q  # noqa: F401  (re-exported for the tests)

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted(p.stem for p in (ROOT / "arms").glob("*.yaml"))


def copy_sources(folder: Path, dest: Path) -> Path:
    """The sources and manifest of a generated folder (not its library) copied into ``dest``."""
    for f in Path(folder).iterdir():
        if f.suffix in (".c", ".h", ".json"):
            (dest / f.name).write_bytes(f.read_bytes())
    return dest


def require(*tools, install: str):
    """Skip when a tool is missing, except under CI (CI=true), where that fails the test."""
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        message = f"missing {', '.join(missing)}: apt-get install {install}"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


@pytest.fixture(scope="session")
def compiled(tmp_path_factory):
    """name -> (Arm, Library) of a bundled arm, built from generated/<name>/ as committed."""
    cache = {}

    def get(name: str):
        if name not in cache:
            folder = ROOT / "generated" / name
            out = copy_sources(folder, tmp_path_factory.mktemp(name))
            build.compile_library(out, name)
            cache[name] = (armfile.load(ROOT / "arms" / f"{name}.yaml"), load(out))
        return cache[name]

    return get


@pytest.fixture(scope="session")
def float_folders(tmp_path_factory):
    """name -> folder of every bundled arm generated and compiled with REAL=float (once per
    session: the float tests share it)."""
    from hybridgen.codegen import codegen

    out = tmp_path_factory.mktemp("float")
    return {name: codegen(ROOT / "arms" / f"{name}.yaml", out / name, "float") for name in BUNDLED}
