"""The closed loop in contact with a linear spring environment: closed_loop_contact and
poles_contact against the numpy reference, against central differences of the nonlinear loop
built from the library's own hybrid_step and forward_dynamics, and reducing to the free-space
functions when Ke = 0. Whether f_des enters: it does not, when S f_des = 0 (the equilibrium
condition), shown by differencing the nonlinear loop at several f_des against one A.

Environment (header, "In contact"): f = f_des + Ke (x(q) - x(q_eq)) = f_des - Ke xe, xe the
library's pose_error(q, fk(q_eq)); the arm feels -J^T f and the controller reads f.

Tolerances as in test_stability.py, with cond(A_T) = gen/evidence/verify.py's map_cond (of S J or J on its
range; for DAMPED the smaller of that and |S J| / lambda): 1e-10 x cond(M) cond(A_T) |A| against
the reference (the same forward-error bound as closed_loop), the poles within
100 n eps |A_r|_F kappa_i cond(A_T),
and central differences with h = 1e-6 within 1e-6 |A| (truncation ~ h^2 |x'''| ~ 1e-12 |A|,
rounding ~ eps |qdd| / h ~ 1e-10 |A|).
"""

import numpy as np
import pytest
from test_eigvals import EPS, condition_numbers, pairing

from conftest import BUNDLED, sample_q
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, map_cond, norm, random_selection, random_stiffness

FORMULATIONS = (ref.ORIGINAL, ref.MIN_NORM, ref.DAMPED)
RTOL = 1e-10


def cases(arm, rng, n):
    for _ in range(n):
        yield (
            sample_q(arm, rng),
            random_selection(arm.nt, rng),
            rng.uniform(10, 1000, arm.nq),
            rng.uniform(1, 100, arm.nq),
            rng.uniform(0, 2, arm.nt),
            random_stiffness(arm.nt, rng),
        )


@pytest.mark.parametrize("name", BUNDLED)
def test_closed_loop_contact_is_the_reference(compiled, name):
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(31)
    for q, S, kp, kv, kf, Ke in cases(arm, rng, 200):
        M = ref.inertia(arm, q)
        for formulation in FORMULATIONS:
            want = ref.closed_loop_contact(arm, q, S, kp, kv, kf, Ke, formulation, rcond)
            cond = np.linalg.cond(M) * map_cond(arm, q, S, ref.jacobian(arm, q), formulation, rcond)
            check(
                f"closed_loop_contact[{formulation}]",
                lib.closed_loop_contact(q, S, kp, kv, kf, Ke, formulation),
                want,
                cond * norm(want),
                RTOL,
            )


@pytest.mark.parametrize("name", BUNDLED)
def test_poles_contact_are_the_reduced_system(compiled, name):
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(37)
    for q, S, kp, kv, kf, Ke in cases(arm, rng, 200):
        for formulation in FORMULATIONS:
            re, im, n_structural, margin = lib.poles_contact(q, S, kp, kv, kf, Ke, formulation)
            reduced, structural = ref.reduced_contact_system(arm, q, S, kp, kv, kf, Ke, formulation, rcond)
            assert n_structural == structural
            n = len(reduced)
            assert np.all(re[n:] == 0) and np.all(im[n:] == 0)  # structural zeros are exact
            if n == 0:
                assert margin == 0
                continue
            want, kappa = condition_numbers(reduced)
            got = re[:n] + 1j * im[:n]
            order = pairing(got, want)
            tol = (
                100
                * n
                * EPS
                * np.linalg.norm(reduced)
                * kappa[order]
                * map_cond(arm, q, S, ref.jacobian(arm, q), formulation, rcond)
            )
            assert np.all(np.abs(got - want[order]) <= tol)
            assert margin == np.max(re[:n])


@pytest.mark.parametrize("name", BUNDLED)
def test_without_a_spring_contact_is_free_space(compiled, name):
    """Ke = 0: the same A bit for bit (Kc is exactly zero), the same structural zeros and poles."""
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(41)
    zero = np.zeros((arm.nt, arm.nt))
    for q, S, kp, kv, kf, _ in cases(arm, rng, 100):
        for formulation in FORMULATIONS:
            free = lib.closed_loop(q, S, kp, kv, formulation)
            assert np.array_equal(lib.closed_loop_contact(q, S, kp, kv, kf, zero, formulation), free)
            re, im, n_structural, margin = lib.poles_contact(q, S, kp, kv, kf, zero, formulation)
            re0, im0, n0, margin0 = lib.poles(q, S, kp, kv, formulation)
            assert n_structural == n0
            n = 2 * arm.nq - n0
            if n == 0:
                continue
            reduced, _ = ref.reduced_system(arm, q, S, kp, kv, formulation, rcond)
            want, kappa = condition_numbers(reduced)
            order = pairing(re[:n] + 1j * im[:n], re0[:n] + 1j * im0[:n])
            tol = (
                2
                * 100
                * n
                * EPS
                * np.linalg.norm(reduced)
                * np.max(kappa)
                * map_cond(arm, q, S, ref.jacobian(arm, q), formulation, rcond)
            )
            assert np.all(np.abs(re[:n] + 1j * im[:n] - (re0[:n] + 1j * im0[:n])[order]) <= tol)


def nonlinear_rate(lib, arm, target, S, f_des, kp, kv, kf, Ke, formulation):
    """d/dt [q; qd] of the arm in contact: tau from hybrid_step with the measured f, the spring's
    -J^T f added, qdd from forward_dynamics."""

    def rate(x):
        q, qd = x[: arm.nq], x[arm.nq :]
        f = f_des - Ke @ lib.pose_error(q, target)
        tau = lib.hybrid_step(q, qd, target, S, f, f_des, kp, kv, kf, formulation) - lib.jacobian(q).T @ f
        return np.concatenate([qd, lib.forward_dynamics(q, qd, tau)])

    return rate


@pytest.mark.parametrize("name", BUNDLED)
def test_closed_loop_contact_is_the_derivative_of_the_nonlinear_loop(compiled, name):
    """At f_des = 0 and at two f_des in the range of I - S (the equilibrium condition): the
    same A, which has no f_des argument, so f_des does not enter the linearization."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(43)
    for q0, S, kp, kv, kf, Ke in cases(arm, rng, 8):
        target = lib.fk(q0)
        free = np.eye(arm.nt) - S
        for formulation in FORMULATIONS:
            A = lib.closed_loop_contact(q0, S, kp, kv, kf, Ke, formulation)
            for f_des in (
                np.zeros(arm.nt),
                free @ rng.normal(0, 10, arm.nt),
                free @ rng.normal(0, 100, arm.nt),
            ):
                rate = nonlinear_rate(lib, arm, target, S, f_des, kp, kv, kf, Ke, formulation)
                x0, h = np.concatenate([q0, np.zeros(arm.nq)]), 1e-6
                assert norm(rate(x0)) <= 1e-9 * max(1.0, norm(f_des)) * norm(A)  # at rest: an equilibrium
                numeric = np.column_stack(
                    [(rate(x0 + h * e) - rate(x0 - h * e)) / (2 * h) for e in np.eye(2 * arm.nq)]
                )
                check(f"closed_loop_contact vs differences [{formulation}]", A, numeric, norm(A), 1e-6)


def test_f_des_outside_the_force_rows_is_no_equilibrium(compiled):
    """Why S f_des = 0 is required: a component of f_des in the position rows is not balanced by
    the controller (it applies only (I - S) f_des), so q_eq accelerates: qdd = -M^-1 J^T S f_des."""
    arm, lib = compiled("an_hollerbach_2r")
    q0, S = np.array([0.0, 1.0]), np.diag([0.0, 1.0])
    f_des = np.array([0.0, 5.0])  # along y, a position row
    kp, kv, kf, Ke = np.array([2500.0, 400.0]), np.array([300.0, 30.0]), np.ones(2), np.diag([1e4, 0.0])
    rate = nonlinear_rate(lib, arm, lib.fk(q0), S, f_des, kp, kv, kf, Ke, "min_norm")
    qdd = rate(np.concatenate([q0, np.zeros(2)]))[2:]
    want = -np.linalg.solve(ref.inertia(arm, q0), ref.jacobian(arm, q0).T @ S @ f_des)
    check("qdd at q_eq", qdd, want, norm(want), 1e-10)
    assert norm(want) > 1.0
