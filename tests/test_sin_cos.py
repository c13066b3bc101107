"""The kernels' own sine and cosine (templates/runtime/sin_cos.c) beyond the joint
limits the other tests sample: every range of its argument reduction, the quadrant boundaries,
tiny angles, and the libm fallback (above 8192 rad in float, 1e5 rad in double).

Through fk of the 3-link planar arm (unlimited revolute joints, every entry of T a sum of
products of sines and cosines of the joint angles), against the numpy reference at the same
(rounded) angles, with gen/evidence/verify.py's fk tolerance: 1e-10 (double) or 1000 float eps (float)
of max|T|. A wrong quadrant or reduction gives errors of order 1.
"""

import numpy as np
import pytest

from conftest import ROOT, shared_codegen
from hybridgen import load
from hybridgen.arm import armfile
from hybridgen.evidence import reference

HALF_PI = np.pi / 2
ANGLES = [
    0.0,
    1e-30,
    -1e-7,
    HALF_PI,
    -HALF_PI,
    np.pi,
    3 * HALF_PI,
    np.pi / 4,
    -np.pi / 4 - 1e-9,
    7.0,
    -100.25,
    1000.5,
    -8191.0,
    8192.5,
    -9000.0,
    5e4,
    -99999.0,
    1.5e5,
    -1e6,
    3e8,
]


def configurations():
    """Three angles at a time, every angle in each joint's place at least once."""
    a = np.array(ANGLES)
    return [np.array([a[i], a[(i + 7) % len(a)], a[(i + 13) % len(a)]]) for i in range(len(a))]


@pytest.fixture(scope="module")
def arm():
    return armfile.load(ROOT / "arms" / "planar_3r.yaml")


@pytest.mark.parametrize("real, rtol", [("double", 1e-10), ("float", 1000 * float(np.finfo(np.float32).eps))])
def test_fk_at_large_and_boundary_angles(arm, tmp_path_factory, real, rtol):
    lib = load(shared_codegen(tmp_path_factory, ROOT / "arms" / "planar_3r.yaml", real))
    dtype = np.float64 if real == "double" else np.float32
    for q in configurations():
        q = q.astype(dtype).astype(float)  # the reference sees the angles the library sees
        want = reference.fk(arm, q)
        got = lib.fk(q)
        assert np.max(np.abs(got - want)) <= rtol * np.max(np.abs(want)), (q, got, want)
