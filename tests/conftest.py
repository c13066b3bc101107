"""Shared fixtures: bundled arms compiled from their committed generated/ sources."""
from __future__ import annotations

from pathlib import Path

import pytest

from gen import armfile, build, load
from gen.verify import sample_q  # noqa: F401  (re-exported for the tests)

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted(p.stem for p in (ROOT / "arms").glob("*.yaml"))


@pytest.fixture(scope="session")
def compiled(tmp_path_factory):
    """name -> (Arm, Library) of a bundled arm, built from generated/<name>/ as committed."""
    cache = {}

    def get(name: str):
        if name not in cache:
            folder = ROOT / "generated" / name
            out = tmp_path_factory.mktemp(name)
            source = out / f"{name}.c"
            for f in folder.iterdir():
                if f.suffix in (".c", ".h", ".json"):
                    (out / f.name).write_bytes(f.read_bytes())
            build.compile_library(source.parent, name)
            cache[name] = (armfile.load(ROOT / "arms" / f"{name}.yaml"), load(out))
        return cache[name]

    return get
