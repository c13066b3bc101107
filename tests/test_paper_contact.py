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
