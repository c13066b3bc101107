"""Item 5's departures from the paper, run by the C controller (P_controller_step,
hybridgen.Controller) and linearized in continuous time by gen/analysis/contact.py, off by default:
exactly the paper's law when off; their linearization against central differences of the
nonlinear loop with their states (1e-6 |A|, as in test_contact_linearization.py); what each
changes on the paper's arm against a wall; and one MuJoCo run with all three (the fine plant,
100 substeps per 1 kHz period) against the sampled loop's rate ln(radius) / T with the same
remedies (tolerance: 5 % of the rate plus contact.rate_floor(), tests/test_sampled_mujoco.py).
The controller's own law is checked tick by tick in test_controller.py."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hybridgen import Controller  # noqa: E402
from hybridgen.analysis import contact, paper  # noqa: E402
from hybridgen.analysis.contact import Remedies, force_basis, linearization  # noqa: E402
from hybridgen.evidence.verify import check, norm  # noqa: E402

KF = np.array([1.0, 0.0])


def test_off_by_default_is_the_paper_law(compiled):
    _, lib = compiled("an_hollerbach_2r")
    rng = np.random.default_rng(3)
    q, qd = np.array([0.0, 1.0]), rng.normal(size=2)
    T, f, f_des = lib.fk(q + 0.01), rng.normal(size=2), np.array([10.0, 0.0])
    for formulation in ("original", "min_norm"):
        controller = Controller(
            lib,
            S=paper.SELECTION,
            kp=paper.KP,
            kv=paper.KV,
            kf=KF,
            formulation=formulation,
            **Remedies().settings(lib.nt),
        )
        for _ in range(3):
            assert np.array_equal(
                controller.step(q, qd, T, f, f_des),
                lib.hybrid_step(q, qd, T, paper.SELECTION, f, f_des, paper.KP, paper.KV, KF, formulation),
            )
        Ke = paper.wall(1e4)
        assert np.array_equal(
            linearization(lib, q, paper.SELECTION, paper.KP, paper.KV, KF, Ke, formulation, Remedies()),
            lib.closed_loop_contact(q, paper.SELECTION, paper.KP, paper.KV, KF, Ke, formulation),
        )


@pytest.mark.parametrize(
    "remedies",
    [
        Remedies(damping=50.0),
        Remedies(integral=5.0),
        Remedies(filter_s=0.01),
        Remedies(damping=50.0, integral=5.0, filter_s=0.01),
    ],
)
def test_linearization_is_the_derivative_of_the_nonlinear_loop(compiled, remedies):
    _, lib = compiled("an_hollerbach_2r")
    S, N, Ke = paper.SELECTION, force_basis(paper.SELECTION), paper.wall(1e4)
    f_des = np.array([10.0, 0.0])
    m = N.shape[1] if remedies.integral else 0
    for theta2 in np.deg2rad([60.0, 90.0, 120.0]):
        q0 = np.array([0.0, theta2])
        target = lib.fk(q0)
        for formulation in ("original", "min_norm"):

            def rate(x):
                q, qd, g = x[:2], x[2:4], x[4 + m :]
                zeta = x[4 : 4 + m] if m else np.zeros(N.shape[1])
                f = f_des - Ke @ lib.pose_error(q, target)
                f_law = f_des + g if remedies.filter_s else f
                JN = lib.jacobian(q).T @ N
                # the C law (zeta = N^T z): tau += J^T F (z - kd F J qd), dz/dt = ki F (f_des - fh)
                tau = (
                    lib.hybrid_step(q, qd, target, S, f_law, f_des, paper.KP, paper.KV, KF, formulation)
                    + JN @ (zeta - remedies.damping * (JN.T @ qd))
                    - lib.jacobian(q).T @ f
                )
                out = [qd, lib.forward_dynamics(q, qd, tau)]
                if m:
                    out.append(remedies.integral * (N.T @ (f_des - f_law)))
                if remedies.filter_s:
                    out.append((f - f_law) / remedies.filter_s)
                return np.concatenate(out)

            A = linearization(lib, q0, S, paper.KP, paper.KV, KF, Ke, formulation, remedies)
            x0, h = np.zeros(len(A)), 1e-6
            x0[:2] = q0
            numeric = np.column_stack(
                [(rate(x0 + h * e) - rate(x0 - h * e)) / (2 * h) for e in np.eye(len(A))]
            )
            check(f"remedies {remedies} [{formulation}]", A, numeric, norm(A), 1e-6)


def margin(lib, theta2, k, formulation, remedies):
    A = linearization(
        lib,
        np.array([0.0, np.deg2rad(theta2)]),
        paper.SELECTION,
        paper.KP,
        paper.KV,
        KF,
        paper.wall(k),
        formulation,
        remedies,
    )
    return np.max(np.linalg.eigvals(A).real)


def test_what_each_remedy_changes(compiled):
    """Against the wall: damping in the force direction damps the minimum-norm wall mode at
    90 deg and, strong enough, the original's at 60 deg; an integral or a filter alone adds
    phase lag to that undamped mode and makes it unstable."""
    _, lib = compiled("an_hollerbach_2r")
    for k in (1e4, 1e6):
        assert abs(margin(lib, 90, k, "min_norm", Remedies())) < 1e-9
        assert margin(lib, 90, k, "min_norm", Remedies(damping=100.0)) < -5
        assert margin(lib, 60, k, "original", Remedies()) > 20
        assert margin(lib, 60, k, "original", Remedies(damping=500.0)) < -5
        assert margin(lib, 90, k, "min_norm", Remedies(integral=5.0)) > 1
        assert margin(lib, 90, k, "min_norm", Remedies(filter_s=0.002)) > 1


def test_mujoco_agrees_with_the_remedies_linearization(compiled, tmp_path):
    arm, lib = compiled("an_hollerbach_2r")
    results = contact.run(
        arm, lib, "wall", tmp_path, remedies=Remedies(damping=100.0, integral=5.0, filter_s=0.002)
    )
    for run in results["runs"]:
        assert run["remedies"] == {"damping": 100.0, "integral": 5.0, "filter_s": 0.002}
        assert run["agrees"], run
        assert abs(run["measured_rate"] - run["predicted_rate"]) <= run["rate_tolerance"]
