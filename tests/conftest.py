"""Shared fixtures: bundled arms compiled from their committed generated/ sources."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gen import armfile, build, load

ROOT = Path(__file__).resolve().parent.parent
BUNDLED = sorted(p.stem for p in (ROOT / "arms").glob("*.yaml"))


def sample_q(arm: armfile.Arm, rng: np.random.Generator) -> np.ndarray:
    """Uniform within the joint limits; unlimited joints: [-pi, pi] rad or [-0.5, 0.5] m."""
    lo = [j.limits[0] if j.limits else (-np.pi if j.revolute else -0.5) for j in arm.joints]
    hi = [j.limits[1] if j.limits else (np.pi if j.revolute else 0.5) for j in arm.joints]
    return rng.uniform(lo, hi)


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
