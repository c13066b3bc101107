"""The paper's arm against a wall (gen/analysis/paper.py, "in contact"): the library's contact poles
against the numpy reference and against two closed forms.

1. Stiff-wall limit: as k -> infinity the wall mode is phi = M^-1 J_x^T and, by first-order
   perturbation of an undamped mode, its real part tends to -phi^T Kv T phi / (2 phi^T M phi),
   independent of k and kf (computed here from the numpy reference's M, J and T). The neglected
   terms are of relative order sigma = |Kp| / (k |J_x|^2) (the position loop's stiffness
   against the wall's, seen from the joints); the tolerance is sigma times the prediction.
2. theta2 = 90 deg: eqs. 20-21 give m12 = m22 when cos(theta2) = 0, and J_x = -L2 [1, 1], so
   phi moves only joint 2; T phi = 0 for the original (T = [[1, 0], [-1, 0]]) and phi^T Kv T phi
   = 0 for minimum-norm (T = diag(1, 0)): the wall mode is undamped for both, which is where the
   original's instability in contact ends.
"""

import numpy as np
import pytest

from hybridgen.analysis import paper
from hybridgen.evidence import reference as ref
from hybridgen.evidence import sampled

FORMULATIONS = {"original": ref.ORIGINAL, "min_norm": ref.MIN_NORM}


def wall_mode(lib, theta2, k, kf, formulation):
    re, im, _, _ = lib.poles_contact(
        np.array([0.0, theta2]),
        paper.SELECTION,
        paper.KP,
        paper.KV,
        np.array([kf, 0.0]),
        paper.wall(k),
        formulation,
    )
    return re[np.argmax(np.abs(im))]  # the fastest oscillation


@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_stiff_wall_limit(compiled, formulation):
    arm, lib = compiled("an_hollerbach_2r")
    for theta2 in np.deg2rad([20, 45, 60, 80, 100, 135, 160]):
        q = np.array([0.0, theta2])
        M, J = ref.inertia(arm, q), ref.jacobian(arm, q)
        T = ref.selected_map(arm, q, paper.SELECTION, FORMULATIONS[formulation], 1e-10)
        phi = np.linalg.solve(M, J[0])
        want = -(phi @ np.diag(paper.KV) @ T @ phi) / (2 * phi @ M @ phi)
        assert paper.wall_mode_rate(lib, theta2, formulation) == pytest.approx(want, rel=1e-12)
        for k, kf in ((1e7, 0.0), (1e7, 10.0)):
            sigma = np.max(paper.KP) / (k * (J[0] @ J[0]))
            assert abs(wall_mode(lib, theta2, k, kf, formulation) - want) <= sigma * abs(want)


def test_wall_mode_undamped_at_90_degrees(compiled):
    _, lib = compiled("an_hollerbach_2r")
    for formulation in FORMULATIONS:
        assert abs(paper.wall_mode_rate(lib, np.pi / 2, formulation)) < 1e-12
        for k in paper.WALL_STIFFNESS:
            assert abs(wall_mode(lib, np.pi / 2, k, 1.0, formulation)) < 1e-9  # vs |poles| ~ 30 to 1000 1/s


def test_contact_verdicts_match_the_reference(compiled):
    """Sign of the margin at angles on both sides of every boundary, library against numpy's
    eigenvalues of the reference closed_loop_contact."""
    arm, lib = compiled("an_hollerbach_2r")
    kf = np.array([1.0, 0.0])
    for k in paper.WALL_STIFFNESS:
        for theta2 in np.deg2rad([-120, -89, -60, 30, 60, 89, 91, 120, 170]):
            q = np.array([0.0, theta2])
            for formulation, code in FORMULATIONS.items():
                margin = lib.poles_contact(
                    q, paper.SELECTION, paper.KP, paper.KV, kf, paper.wall(k), formulation
                )[3]
                A = ref.closed_loop_contact(
                    arm, q, paper.SELECTION, paper.KP, paper.KV, kf, paper.wall(k), code, 1e-10
                )
                want = np.max(np.linalg.eigvals(A).real)
                assert abs(want) > 1e-3 and np.sign(margin) == np.sign(want)
                assert margin == pytest.approx(want, rel=1e-8)  # simple poles, kappa < 1e3: 1e-8 >> eps kappa


# ------------------------------------------------------------------ the sampled loop (issue 21)
# (theta2 deg, formulation, delay, kf): boundaries from the sweep's table, the kf table's reverse
# case (original, delay 1, kf = 0: stable only against a stiff wall, where the continuous loop is not).
SAMPLED_POINTS = [
    (60.0, "min_norm", 0, 1.0),
    (60.0, "min_norm", 1, 1.0),
    (120.0, "original", 0, 1.0),
    (150.0, "min_norm", 1, 1.0),
    (60.0, "original", 1, 0.0),
]
UNDECIDED = 1e-7  # C and reference radii agree to ~1e-9 (test_sampled.py); a check point must be farther


def reference_radius(arm, theta2_deg, k, kf, formulation, delay, **remedies):
    q = np.array([paper.THETA1, np.deg2rad(theta2_deg)])
    return sampled.sampled_loop(
        arm,
        q,
        paper.SELECTION,
        paper.KP,
        paper.KV,
        np.array([kf, 0.0]),
        paper.wall(k),
        formulation,
        paper.PERIOD,
        delay,
        1e-10,  # the library's rank_rtol
        f_des=paper.F_DES,
        **remedies,
    )["radius"]


@pytest.mark.parametrize("theta2, formulation, delay, kf", SAMPLED_POINTS)
def test_sampled_intervals_against_the_reference(compiled, theta2, formulation, delay, kf):
    """Each reported boundary of the stable stiffness intervals (paper.intervals on the library's
    radius) is one: the numpy/scipy reference's radius is < 1 just on its stable side and > 1 just
    on the other, at one bisection width (K_REL_WIDTH) beyond the final bracket, so that the
    check points are decided (|radius - 1| > UNDECIDED) and no closer to the boundary than the
    reported precision. The interval ends are the brackets' stable ends."""
    arm, lib = compiled("an_hollerbach_2r")
    stable_at = paper.sampled_predicate(lib, [theta2], kf, formulation, delay)
    found = paper.intervals(stable_at, 1)[0]
    edges = paper.brackets(stable_at, 0)
    assert edges, "every chosen point has a boundary in [1e2, 1e7]"
    ends = {e for lo, hi in found for e in (lo, hi)} - {paper.K_GRID[0], paper.K_GRID[-1]}
    assert len(ends) == len(edges)
    w = 1.0 + paper.K_REL_WIDTH
    for lo, hi in edges:
        assert hi / lo - 1 <= paper.K_REL_WIDTH
        below = reference_radius(arm, theta2, lo / w, kf, formulation, delay)
        above = reference_radius(arm, theta2, hi * w, kf, formulation, delay)
        assert min(abs(below - 1), abs(above - 1)) > UNDECIDED, (lo, hi, below, above)
        assert (below < 1) != (above < 1), (lo, hi, below, above)
        stable_end = lo if below < 1 else hi
        assert stable_end in ends


def test_sampled_loop_at_90_degrees_is_unstable_not_marginal(compiled):
    """At theta2 = 90 deg the continuous wall mode is undamped (margin 0); sampled at 1 kHz it
    grows (reference radius > 1 + 1e-6, far above rounding), so the table's 'none' is right."""
    arm, lib = compiled("an_hollerbach_2r")
    for formulation in ("original", "min_norm"):
        for delay in paper.DELAYS:
            assert not paper.sampled_predicate(lib, [90.0], 1.0, formulation, delay)(1e2, np.array([0]))[0]
            for k in (1e2, 1e4, 1e6):
                assert reference_radius(arm, 90.0, k, 1.0, formulation, delay) > 1 + 1e-6


def test_remedy_verdicts_against_the_reference(compiled):
    """Two settings of the remedy table against the reference's radius (0.13 s a call, so every
    fourth angle of the library's 2.5 deg grid): kf = 0.1, kd = 500 N s/m, no filter is stable
    against 1e5 and 1e6 N/m; kf = 1 with the same kd is not against 1e6 N/m (at the library's
    worst angle, which the reference confirms)."""
    arm, lib = compiled("an_hollerbach_2r")
    kd = np.array([500.0, 0.0])
    for k in paper.REMEDY_STIFFNESS:
        for t in paper.REMEDY_THETA2[::4]:
            assert reference_radius(arm, t, k, 0.1, "min_norm", paper.REMEDY_DELAY, kd=kd) < 1 - UNDECIDED
    radius = paper.sampled_radius(lib, paper.REMEDY_THETA2, 1e6, 1.0, "min_norm", paper.REMEDY_DELAY, kd=kd)
    t = paper.REMEDY_THETA2[int(np.argmax(radius))]
    assert reference_radius(arm, t, 1e6, 1.0, "min_norm", paper.REMEDY_DELAY, kd=kd) > 1 + UNDECIDED
