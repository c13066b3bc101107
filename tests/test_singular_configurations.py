"""Exactly singular configurations and rank-deficient S: the pseudoinverse of the C library
equals numpy.linalg.pinv, never NaN; ORIGINAL refuses a singular square J."""

import numpy as np
import pytest

from conftest import BUNDLED, sample_q
from hybridgen import HybridgenError
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, norm, random_selection, range_cond

RTOL = 1e-10  # double; see gen/evidence/verify.py

# Each is exactly singular (checked below with LAPACK's SVD: sigma_min/sigma_max < 1e-15).
SINGULAR = {
    "an_hollerbach_2r": [[0.3, 0.0], [0.3, np.pi], [-1.2, -np.pi]],  # arm stretched or folded
    "planar_3r": [[0.4, 0.0, 0.0], [0.4, np.pi, 0.0], [1.0, 0.0, np.pi]],  # all links collinear
    "puma560": [[0.1, 0.5, -0.3, 0.2, 0.0, 0.4], [0.0] * 6],  # wrist: q5 = 0 aligns joints 4 and 6
    "stanford": [[0.2, 0.4, 0.5, 0.3, 0.0, 0.7], [0.0, 0.0, 0.6, 0.0, 0.0, 0.0]],  # wrist: q5 = 0
    # q2 = 0 makes joints 1 and 3 coaxial; q6 found by bisection on the determinant of J
    # without its duplicate column.
    "panda": [[0.0, 0.0, 0.0, -1.2, 0.0, 3.342746062697759, 0.0]],
}


def selections(nt, rng):
    yield np.eye(nt)
    yield np.zeros((nt, nt))
    for _ in range(6):
        yield random_selection(nt, rng)


def check_min_norm(lib, q, J, S, xe, rcond):
    """MIN_NORM joint error against numpy.linalg.pinv(S J) with the library's cutoff, within cond x RTOL."""
    P = np.linalg.pinv(S @ J, rcond=rcond)
    check(
        "min_norm",
        lib.joint_error(q, S, xe, "min_norm"),
        P @ xe,
        range_cond(S @ J, rcond) * max(norm(P), 1.0) * norm(xe),
        RTOL,
    )


def test_every_bundled_arm_has_singular_cases():
    assert sorted(SINGULAR) == BUNDLED


@pytest.mark.parametrize("name", BUNDLED)
def test_exactly_singular(compiled, name):
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(7)
    for q in map(np.array, SINGULAR[name]):
        J = ref.jacobian(arm, q)
        s = np.linalg.svd(J, compute_uv=False)
        assert s[-1] < 1e-15 * s[0] if arm.nq <= arm.nt else np.linalg.matrix_rank(J) < arm.nt
        for S in selections(arm.nt, rng):
            sv = np.linalg.svd(S @ J, compute_uv=False)
            # The rank decision is unambiguous: no singular value within 1e3 of the cutoff.
            assert not np.any((sv > 1e-3 * rcond * sv[0]) & (sv < 1e3 * rcond * sv[0]))
            xe = rng.normal(size=arm.nt)
            check_min_norm(lib, q, J, S, xe, rcond)
            if arm.nq == arm.nt:
                with pytest.raises(HybridgenError, match="ERR_SINGULAR"):
                    lib.joint_error(q, S, xe, "original")
            else:
                Pj = np.linalg.pinv(J, rcond=rcond) @ S
                check(
                    "original",
                    lib.joint_error(q, S, xe, "original"),
                    Pj @ xe,
                    range_cond(J, rcond) * max(norm(Pj), 1.0) * norm(xe),
                    RTOL,
                )


@pytest.mark.parametrize("name", BUNDLED)
def test_near_singular(compiled, name):
    """1e-9 to 1e-3 rad from a singularity: finite, and equal to pinv within cond x 1e-10."""
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(11)
    for q0 in map(np.array, SINGULAR[name]):
        for distance in (1e-9, 1e-6, 1e-3):
            q = q0 + distance * rng.choice([-1.0, 1.0], size=arm.nq)
            J = ref.jacobian(arm, q)
            for S in selections(arm.nt, rng):
                check_min_norm(lib, q, J, S, rng.normal(size=arm.nt), rcond)


@pytest.mark.parametrize("name", BUNDLED)
def test_numpy_default_cutoff_agrees_away_from_singularities(compiled, name):
    """At random configurations the documented cutoff changes nothing: C = numpy.linalg.pinv(S @ J)."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(3)
    for _ in range(200):
        q = sample_q(arm, rng)
        J = ref.jacobian(arm, q)
        S = random_selection(arm.nt, rng)
        xe = rng.normal(size=arm.nt)
        P = np.linalg.pinv(S @ J)
        check(
            "min_norm",
            lib.joint_error(q, S, xe, "min_norm"),
            P @ xe,
            range_cond(S @ J, 1e-15) * max(norm(P), 1.0) * norm(xe),
            RTOL,
        )


def exact_pinv_times(B, z):
    """B^+ z for a full-rank B, at 50 digits (mpmath): B^T (B B^T)^-1 z or (B^T B)^-1 B^T z."""
    import mpmath

    with mpmath.workdps(50):
        Bm, zm = mpmath.matrix(B.tolist()), mpmath.matrix(list(map(float, z)))
        if B.shape[0] <= B.shape[1]:
            x = Bm.T * mpmath.lu_solve(Bm * Bm.T, zm)
        else:
            x = mpmath.lu_solve(Bm.T * Bm, Bm.T * zm)
        return np.array([float(v) for v in x])


@pytest.mark.parametrize("name", BUNDLED)
def test_fast_path_error_is_eps_times_cond(compiled, name):
    """Near singularities, where the QR fast path still runs (cond(B) <= 1e7 < 1e8), the maps'
    error against B^+ z at 50 digits of the same double J is <= 1e3 eps cond(B) |B^+| |z|:
    the ~eps cond(B) of a stable method (J's rounding alone gives a few eps cond). The normal
    equations, error ~eps cond^2, fail it on every bundled arm (by 20 to 500 times, numpy on
    these cases); numpy's lstsq stays below 1/100 of it."""
    arm, lib = compiled(name)
    eps = lib.manifest["numerics"]["eps"]
    rng = np.random.default_rng(5)
    conds = []
    for q0 in map(np.array, SINGULAR[name]):
        for distance in (1e-2, 1e-4, 1e-6):
            q = q0 + distance * rng.choice([-1.0, 1.0], size=arm.nq)
            J = ref.jacobian(arm, q)
            for rows in [np.arange(arm.nt)] + [np.flatnonzero(rng.integers(0, 2, arm.nt)) for _ in range(3)]:
                if rows.size == 0:
                    continue
                S, xe = np.diag(np.isin(np.arange(arm.nt), rows).astype(float)), rng.normal(size=arm.nt)
                cases = [("min_norm", J[rows], xe[rows])]
                if arm.nq != arm.nt:  # square J: ORIGINAL is J^-1, checked in test_random_cases_vs_reference
                    cases.append(("original", J, S @ xe))
                for formulation, B, z in cases:
                    c = np.linalg.cond(B)
                    if c > 1e7:  # the SVD path's (or nearly): test_near_singular
                        continue
                    conds.append(c)
                    want = exact_pinv_times(B, z)
                    check(
                        formulation,
                        lib.joint_error(q, S, xe, formulation),
                        want,
                        c * norm(np.linalg.pinv(B)) * norm(z),
                        1e3 * eps,
                    )
    assert len(conds) >= 10 and max(conds) >= 1e5, conds
