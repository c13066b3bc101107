"""Every C function of every bundled arm equals the numpy reference at 1000 random configurations."""
import numpy as np
import pytest

from conftest import BUNDLED, sample_q
from equivalence import check_configuration

N_CONFIGURATIONS = 1000


@pytest.mark.parametrize("name", BUNDLED)
def test_random_configurations(compiled, name):
    arm, lib = compiled(name)
    rng = np.random.default_rng(20261213)
    for _ in range(N_CONFIGURATIONS):
        q = sample_q(arm, rng)
        check_configuration(arm, lib, q, rng.normal(size=arm.nq), rng, sample_q)
