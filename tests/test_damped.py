"""P_DAMPED keeps the paper's guarantee: its map T = B^T (B B^T + lambda^2 I)^-1 B is symmetric
with eigenvalues sigma_i^2 / (sigma_i^2 + lambda^2) in [0, 1], so eq. 13 holds at every
configuration, random, near-singular or singular; |theta_es| <= |xe| / (2 lambda) wherever
lambda > 0; theta_es is continuous across the threshold and is MIN_NORM's above it.

The reference is gen/evidence/reference.py's damped map, from LAPACK's SVD (sum of sigma_i / (sigma_i^2 +
lambda^2) v_i u_i^T); tolerances as in gen/evidence/verify.py (1e-10 scaled by the map's conditioning)."""

import dataclasses
import subprocess

import numpy as np
import pytest
from test_singular_configurations import SINGULAR

from conftest import BUNDLED, ROOT, copy_sources, sample_q
from hybridgen import load
from hybridgen.analysis import paper, stability
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, map_cond, norm, random_selection

RTOL = 1e-10  # double; see gen/evidence/verify.py


def configurations(arm, rng):
    """Random ones, the exactly singular ones of test_singular_configurations, and 1e-9 to 1e-2
    rad from them."""
    yield from (sample_q(arm, rng) for _ in range(40))
    for q0 in map(np.array, SINGULAR[arm.name]):
        yield q0
        for distance in (1e-9, 1e-6, 1e-3, 1e-2):
            yield q0 + distance * rng.choice([-1.0, 1.0], size=arm.nq)


def selections(nt, rng):
    yield np.eye(nt)
    yield np.zeros((nt, nt))
    for _ in range(3):
        yield random_selection(nt, rng)


@pytest.mark.parametrize("name", BUNDLED)
def test_sufficient_condition_within_unit_interval(compiled, name):
    """lo >= -CONDITION_TOL and hi <= 1 + CONDITION_TOL everywhere (eq. 13), equal to the
    reference's extreme eigenvalues, and, wherever lambda > 0, hi equal to the closed form
    sigma_max^2 / (sigma_max^2 + lambda^2) < 1 within CONDITION_TOL."""
    arm, lib = compiled(name)
    numerics = lib.manifest["numerics"]
    tol, rcond = numerics["condition_tol"], numerics["rank_rtol"]
    rng = np.random.default_rng(13)
    damped = 0
    for q in configurations(arm, rng):
        J = ref.jacobian(arm, q)
        for S in selections(arm.nt, rng):
            lo, hi = lib.sufficient_condition(q, S, "damped")
            assert -tol <= lo and hi <= 1 + tol, (q, S, lo, hi)
            want = ref.sufficient_bounds(arm, q, S, ref.DAMPED, rcond)
            check(
                "sufficient_condition[damped]",
                (lo, hi),
                want,
                map_cond(arm, q, S, J, ref.DAMPED, rcond),
                RTOL,
            )
            _, lam = ref.damping(arm, q, S)
            if lam > 0:  # the closed form: hi = sigma_max^2 / (sigma_max^2 + lambda^2) < 1
                damped += 1
                s = np.linalg.svd(ref.selection_basis(S).T @ J, compute_uv=False)
                assert hi == pytest.approx(np.max(s**2 / (s**2 + lam**2)), abs=tol) and hi < 1
    assert damped > 0  # the damped branch was exercised


@pytest.mark.parametrize("name", BUNDLED)
def test_joint_error_bounded_by_two_lambda(compiled, name):
    """|theta_es| <= |xe| / (2 lambda) wherever lambda > 0 (sigma / (sigma^2 + lambda^2) <= 1 /
    (2 lambda)), for random xe and for xe = W u_i along each singular direction of B, where the
    gain is exactly sigma_i / (sigma_i^2 + lambda^2) (compared with the reference)."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(17)
    seen = 0
    for q in configurations(arm, rng):
        for S in selections(arm.nt, rng):
            sigma, lam = ref.damping(arm, q, S)
            if lam == 0:
                continue
            seen += 1
            W = ref.selection_basis(S)
            U, s, _ = np.linalg.svd(W.T @ ref.jacobian(arm, q), full_matrices=False)
            directions = [rng.normal(size=arm.nt) for _ in range(4)] + list((W @ U).T)
            for xe in directions:
                theta = lib.joint_error(q, S, xe, "damped")
                assert np.linalg.norm(theta) <= np.linalg.norm(xe) / (2 * lam) * (1 + 1e-9)
            for u, si in zip((W @ U).T, s):
                gain = np.linalg.norm(lib.joint_error(q, S, u, "damped"))
                assert gain == pytest.approx(si / (si**2 + lam**2), rel=1e-9, abs=1e-12 / lam)
    assert seen > 0


@pytest.mark.parametrize("name", BUNDLED)
def test_equal_to_min_norm_above_threshold(compiled, name):
    """Where sigma >= DAMPING_THRESHOLD (lambda = 0) every function gives MIN_NORM's result,
    bit for bit: the same code runs."""
    arm, lib = compiled(name)
    threshold = lib.manifest["damping"]["threshold"]
    rng = np.random.default_rng(23)
    compared = 0
    while compared < 30:
        q, S = sample_q(arm, rng), random_selection(arm.nt, rng)
        sigma, _ = ref.damping(arm, q, S)
        if not sigma >= threshold * (1 + 1e-6):  # clear of the threshold (and S = 0: nan)
            continue
        compared += 1
        xe, qd = rng.normal(size=arm.nt), rng.normal(size=arm.nq)
        kp, kv = rng.uniform(10, 1000, arm.nq), rng.uniform(1, 100, arm.nq)
        T_des, f, kf = ref.fk(arm, sample_q(arm, rng)), rng.normal(size=arm.nt), rng.uniform(0, 2, arm.nt)
        calls = [
            ("joint_error", (q, S, xe)),
            ("hybrid_step", (q, qd, T_des, S, f, f, kp, kv, kf)),
            ("closed_loop", (q, S, kp, kv)),
            ("sufficient_condition", (q, S)),
            ("poles", (q, S, kp, kv)),
        ]
        for function, args in calls:
            a, b = getattr(lib, function)(*args, "damped"), getattr(lib, function)(*args, "min_norm")
            for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
                assert np.array_equal(x, y), function


def crossing(arm, q0, direction, S):
    """s where sigma(q0 + s direction) = threshold, bisected to 1e-15 from a bracket in [0, 1]."""
    threshold = arm.damping.threshold
    grid = np.linspace(0.0, 1.0, 201)
    above = [ref.damping(arm, q0 + s * direction, S)[0] >= threshold for s in grid]
    i = next(i for i in range(200) if above[i] != above[i + 1])
    a, b = grid[i], grid[i + 1]
    while b - a > 1e-15:
        mid = 0.5 * (a + b)
        if (ref.damping(arm, q0 + mid * direction, S)[0] >= threshold) == above[i]:
            a = mid
        else:
            b = mid
    return 0.5 * (a + b)


@pytest.mark.parametrize(
    "name, q0, direction",
    [
        ("an_hollerbach_2r", [0.3, 0.0], [0.0, 0.5]),  # elbow: stretched, then bent
        ("puma560", [0.1, 0.5, -0.3, 0.2, 0.0, 0.4], [0.0, 0.0, 0.0, 0.0, 0.3, 0.0]),  # wrist: q5 from 0
    ],
)
def test_continuous_across_threshold(compiled, name, q0, direction):
    """theta_es at +-delta from the configuration where sigma crosses the threshold differs by
    O(delta): the schedule lambda^2 = lambda_max^2 (1 - (sigma / threshold)^2) is 0 at the
    threshold, so the map is continuous there. A schedule that jumped (e.g. lambda = lambda_max
    below the threshold) would change theta_es by a fraction lambda_max^2 / threshold^2 = 1."""
    arm, lib = compiled(name)
    q0, direction, S = np.array(q0), np.array(direction), np.eye(arm.nt)
    s = crossing(arm, q0, direction, S)
    xe = np.random.default_rng(3).normal(size=arm.nt)

    def theta(offset):
        return lib.joint_error(q0 + (s + offset) * direction, S, xe, "damped")

    slope = norm(theta(1e-4) - theta(-1e-4)) / 2e-4  # the local Lipschitz constant, away from the switch
    for delta in (1e-6, 1e-8):
        sides = [ref.damping(arm, q0 + (s + d) * direction, S)[1] > 0 for d in (-delta, delta)]
        assert sides[0] != sides[1]  # one side damped, the other not
        jump = norm(theta(delta) - theta(-delta))
        assert jump <= 10 * slope * 2 * delta + 1e-9 * norm(theta(0.0))


def test_poles_stable_over_the_papers_sweep(compiled):
    """Section 6's sweep (S = diag(0, 1)): DAMPED has no right-half-plane pole; there the
    selected row never drops below the threshold, so DAMPED is MIN_NORM. With S = I and with
    S = diag(1, 0) the sweep passes the stretched and folded arm, where lambda > 0: still no
    right-half-plane pole (the weakened direction's slow pole tends to 0 from the left)."""
    _, lib = compiled("an_hollerbach_2r")
    theta2 = paper.sweep_angles()
    assert paper.damped_active(lib, theta2) == 0
    assert np.max(paper.poles(lib, theta2, "damped")[3]) < 0
    dense = np.deg2rad(np.arange(-180.0, 180.0 + 1e-9, 0.05))  # singular points included
    for S in (np.eye(2), np.diag([1.0, 0.0])):
        _, _, _, margin, status = lib.poles_batch(
            paper.configurations(dense), S, paper.KP, paper.KV, "damped"
        )
        assert np.all(status == 0) and np.all(margin < 0)


@pytest.mark.parametrize("name", BUNDLED)
def test_stability_sweep_includes_damped(compiled, name):
    """`hybridgen stability`'s verdicts for DAMPED: never unstable, never violating eq. 13,
    never failing, for every 0/1 diagonal S."""
    arm, lib = compiled(name)
    assert "damped" in stability.FORMULATIONS
    result = stability.run(
        arm, lib, 3000, np.full(arm.nq, 400.0), np.full(arm.nq, 40.0), seed=2, progress=None
    )
    for row in result["rows"]:
        assert row["damped_unstable"] == row["damped_violates"] == row["damped_failed"] == 0, row
    assert "damped: unstable" in stability.table(result)


def test_damping_overridden_with_D(tmp_path, compiled):
    """-DP_DAMPING_LAMBDA_MAX / -DP_DAMPING_THRESHOLD change the schedule: the library then
    matches the reference with the same values (and not with the arm file's)."""
    arm, default = compiled("an_hollerbach_2r")
    copy_sources(ROOT / "generated" / "an_hollerbach_2r", tmp_path)
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O2",
            "-fPIC",
            "-shared",
            "-DAN_HOLLERBACH_2R_DAMPING_THRESHOLD=0.2",
            "-DAN_HOLLERBACH_2R_DAMPING_LAMBDA_MAX=0.3",
            "-o",
            str(tmp_path / "liban_hollerbach_2r.so"),
            str(tmp_path / "an_hollerbach_2r.c"),
            "-lm",
        ],
        check=True,
    )
    lib = load(tmp_path)
    changed = dataclasses.replace(
        arm, damping=dataclasses.replace(arm.damping, lambda_max=0.3, threshold=0.2)
    )
    q, S, xe = (
        np.array([0.2, 0.3]),
        np.eye(2),
        np.array([0.01, -0.02]),
    )  # sigma_min ~ 0.06: damped only if 0.2
    assert ref.damping(arm, q, S)[1] == 0 and ref.damping(changed, q, S)[1] > 0
    want = ref.joint_error(changed, q, S, xe, ref.DAMPED, 1e-10)
    check(
        "override",
        lib.joint_error(q, S, xe, "damped"),
        want,
        map_cond(changed, q, S, ref.jacobian(arm, q), ref.DAMPED, 1e-10) * norm(want),
        RTOL,
    )
    assert norm(default.joint_error(q, S, xe, "damped") - want) > 1e-3 * norm(want)
