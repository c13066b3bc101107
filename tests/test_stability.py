"""Closed-loop linearization, poles and the sufficient condition against numpy's eq. 19.

Tolerances: A's lower blocks are M^-1 K T with T = (SJ)^+ SJ or J^-1 S J, so their forward
error is bounded by eps cond(M) cond(A_T) |A| (A_T = SJ or J on its range); we allow 1e-10
times that product, as for the projections. Poles: each reduced-system eigenvalue is
compared with numpy's within 100 n eps |A_r|_F kappa_i (see test_eigvals.py) times
cond(A_T), since the reduced matrix is built from T, which carries that error; kappa_i from
numpy's eigenvectors of the reduced system.
"""

import numpy as np
import pytest
from test_eigvals import EPS, condition_numbers, pairing

from conftest import BUNDLED, sample_q
from hybridgen.evidence import reference as ref
from hybridgen.evidence.verify import check, map_cond, norm, random_selection

FORMULATIONS = (ref.ORIGINAL, ref.MIN_NORM, ref.DAMPED)
RTOL = 1e-10  # double; see gen/evidence/verify.py


def gains(arm, rng):
    return rng.uniform(10, 1000, arm.nq), rng.uniform(1, 100, arm.nq)


def cases(arm, rng, n):
    for _ in range(n):
        q = sample_q(arm, rng)
        yield q, random_selection(arm.nt, rng), *gains(arm, rng)


@pytest.mark.parametrize("name", BUNDLED)
def test_closed_loop_is_eq19(compiled, name):
    """CasADi's Jacobian of the closed-loop dynamics equals eq. 19 written out."""
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(19)
    for q, S, kp, kv in cases(arm, rng, 200):
        J, M = ref.jacobian(arm, q), ref.inertia(arm, q)
        for formulation in FORMULATIONS:
            want = ref.closed_loop(arm, q, S, kp, kv, formulation, rcond)
            cond = np.linalg.cond(M) * map_cond(arm, q, S, J, formulation, rcond)
            check(
                f"closed_loop[{formulation}]",
                lib.closed_loop(q, S, kp, kv, formulation),
                want,
                cond * norm(want),
                RTOL,
            )


@pytest.mark.parametrize("name", BUNDLED)
def test_poles_are_the_reduced_system(compiled, name):
    arm, lib = compiled(name)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    rng = np.random.default_rng(5)
    for q, S, kp, kv in cases(arm, rng, 200):
        for formulation in FORMULATIONS:
            re, im, n_structural, margin = lib.poles(q, S, kp, kv, formulation)
            reduced, structural = ref.reduced_system(arm, q, S, kp, kv, formulation, rcond)
            assert n_structural == structural
            n = len(reduced)
            assert np.all(re[n:] == 0) and np.all(im[n:] == 0)  # structural zeros are exact
            if n == 0:
                assert margin == 0
                continue
            want, kappa = condition_numbers(reduced)
            got = re[:n] + 1j * im[:n]
            order = pairing(got, want)
            J = ref.jacobian(arm, q)
            cond = map_cond(arm, q, S, J, formulation, rcond)
            tol = 100 * n * EPS * np.linalg.norm(reduced) * kappa[order] * cond
            assert np.all(np.abs(got - want[order]) <= tol)
            assert margin == np.max(re[:n])
            assert abs(margin - np.max(want.real)) <= np.max(tol)


@pytest.mark.parametrize("name", BUNDLED)
def test_sufficient_condition(compiled, name):
    arm, lib = compiled(name)
    numerics = lib.manifest["numerics"]
    rng = np.random.default_rng(13)
    for q, S, _, _ in cases(arm, rng, 300):
        J = ref.jacobian(arm, q)
        for formulation in FORMULATIONS:
            lo, hi = lib.sufficient_condition(q, S, formulation)
            want = ref.sufficient_bounds(arm, q, S, formulation, numerics["rank_rtol"])
            T = ref.selected_map(arm, q, S, formulation, numerics["rank_rtol"])
            cond = map_cond(arm, q, S, J, formulation, numerics["rank_rtol"])
            check(f"sufficient_condition[{formulation}]", [lo, hi], want, cond * max(1.0, norm(T)), RTOL)
            if formulation != ref.ORIGINAL:  # eqs. 15-16 (and T's eigenvalues in [0, 1] for DAMPED)
                assert lo >= -numerics["condition_tol"] and hi <= 1 + numerics["condition_tol"]


@pytest.mark.parametrize("name", BUNDLED)
def test_batches_equal_single_calls(compiled, name):
    arm, lib = compiled(name)
    rng = np.random.default_rng(2)
    qs = np.array([sample_q(arm, rng) for _ in range(50)])
    S, (kp, kv) = random_selection(arm.nt, rng), gains(arm, rng)
    for formulation in FORMULATIONS:
        re, im, n_structural, margin, status = lib.poles_batch(qs, S, kp, kv, formulation)
        lo, hi, status2 = lib.sufficient_condition_batch(qs, S, formulation)
        for i, q in enumerate(qs):
            assert status[i] == status2[i] == 0
            single = lib.poles(q, S, kp, kv, formulation)
            assert np.array_equal(re[i], single[0]) and np.array_equal(im[i], single[1])
            assert n_structural[i] == single[2] and margin[i] == single[3]
            assert (lo[i], hi[i]) == lib.sufficient_condition(q, S, formulation)


def test_batch_reports_failures_per_entry(compiled):
    arm, lib = compiled("an_hollerbach_2r")
    qs = np.array([[0.0, 1.0], [0.0, 0.0], [np.nan, 1.0]])  # fine, singular J, non-finite
    kp, kv = np.array([2500.0, 400.0]), np.array([300.0, 30.0])
    re, im, n_structural, margin, status = lib.poles_batch(qs, np.diag([0.0, 1.0]), kp, kv, "original")
    assert [lib.error_name(s) for s in status] == ["OK", "ERR_SINGULAR", "ERR_NONFINITE"]
    assert np.all(re[1:] == 0) and np.all(margin[1:] == 0)


@pytest.mark.parametrize("name", BUNDLED)
def test_closed_loop_is_the_derivative_of_the_nonlinear_loop(compiled, name):
    """Central differences (step h = 1e-6) of qdd = forward_dynamics(q, qd, hybrid_step(...)),
    f = f_des = 0, kf = 0, T_des = fk(q_eq). Truncation error O(h^2 |f'''|) ~ 1e-12, rounding
    ~ eps |qdd| / h ~ 1e-10 |A|: we allow 1e-6 |A|."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(23)
    zeros_t = np.zeros(arm.nt)
    for q0, S, kp, kv in cases(arm, rng, 10):
        target = lib.fk(q0)
        for formulation in FORMULATIONS:

            def rate(x):
                q, qd = x[: arm.nq], x[arm.nq :]
                tau = lib.hybrid_step(q, qd, target, S, zeros_t, zeros_t, kp, kv, zeros_t, formulation)
                return np.concatenate([qd, lib.forward_dynamics(q, qd, tau)])

            x0, h = np.concatenate([q0, np.zeros(arm.nq)]), 1e-6
            numeric = np.column_stack(
                [(rate(x0 + h * e) - rate(x0 - h * e)) / (2 * h) for e in np.eye(2 * arm.nq)]
            )
            A = lib.closed_loop(q0, S, kp, kv, formulation)
            check(f"closed_loop vs differences [{formulation}]", A, numeric, norm(A), 1e-6)
