"""REAL=float: the same API on float, with no double arithmetic anywhere, against the reference.

The reference runs in double at the float-rounded inputs. Tolerance: 1000 float eps
(1.2e-4) wherever the double tests use 1e-10 (about 5e5 double eps), with the same scalings
by conditioning (gen/evidence/verify.py).
"""

import re
import subprocess

import numpy as np
import pytest

from conftest import BUNDLED, ROOT
from hybridgen import load
from hybridgen.arm import armfile
from hybridgen.evidence import verify

RTOL_FLOAT = 1000 * float(np.finfo(np.float32).eps)


@pytest.fixture(scope="module")
def float_libs(float_folders):
    return float_folders


@pytest.mark.parametrize("name", BUNDLED)
def test_no_double_arithmetic(float_libs, name):
    folder = float_libs[name]
    source = (folder / f"{name}.c").read_text() + (folder / f"{name}.h").read_text()
    code = re.sub(r"/\*.*?\*/", "", source, flags=re.S)  # comments may say "double-shift"
    assert not re.search(r"\bdouble\b", code)
    symbols = subprocess.run(
        ["nm", "-u", str(folder / f"lib{name}.so")], capture_output=True, text=True
    ).stdout
    libm = {line.split()[-1].split("@")[0] for line in symbols.splitlines() if " U " in f" {line}"}
    assert libm and all(s.endswith("f") for s in libm), libm


@pytest.mark.parametrize("name", BUNDLED)
def test_float_matches_reference(float_libs, name):
    arm, lib = armfile.load(ROOT / "arms" / f"{name}.yaml"), load(float_libs[name])
    rng = np.random.default_rng(99)
    for _ in range(200):
        verify.check_case(
            arm, lib, verify.random_case(arm, rng, np.float32), RTOL_FLOAT, lib.manifest["numerics"]
        )
