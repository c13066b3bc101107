"""Every C function of every bundled arm equals the numpy reference at 1000 random cases
(gen/evidence/verify.py: the calls, and the tolerance of each)."""

import numpy as np
import pytest

from conftest import BUNDLED
from hybridgen.evidence import verify

N_CASES = 1000
RTOL = 1e-10


@pytest.mark.parametrize("name", BUNDLED)
def test_random_cases(compiled, name):
    arm, lib = compiled(name)
    rng = np.random.default_rng(20261213)
    for _ in range(N_CASES):
        verify.check_case(arm, lib, verify.random_case(arm, rng), RTOL, lib.manifest["numerics"])
