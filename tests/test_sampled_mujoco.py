"""MuJoCo as the plant of the sampled loop (issue 21, item 3's MuJoCo part): the paper's arm
(an_hollerbach_2r, S = diag(0, 1), the paper's Kp, Kv, kf = 1, f_des = 10 N) against the wall
normal to x at theta1 = 0, the C controller at 1 kHz holding its torque, MuJoCo integrated with
100 semi-implicit Euler substeps of 10 us per period (gen/analysis/contact.py).

The prediction is the C library's ``poles_sampled``: rate ln(radius) / T. The measurement is
MuJoCo's: the slope of log |w^H x_k| at the samples along the least stable pole's left
eigenvector of the loop in joint coordinates (evidence.sampled.full_loop, numpy and scipy), fitted
until that coordinate grew 30-fold or the run ended. Every case is >= 10 % in stiffness from the
stability boundary (checked here on poles_sampled), on both sides of it, both delays.

Tolerance: RATE_RTOL = 5 % of the predicted rate plus contact.rate_floor(): 0.02 1/s (the fit and
the nonlinearity of a start 0.013 mrad or less off the equilibrium: RK4 meets the prediction
within 0.001 1/s at 1e4 N/m) plus omega^2 h / 2, about twice semi-implicit Euler's own error in
the wall mode's rate, which is first order in the timestep h (measured against RK4: 0.15-0.27
omega^2 h, i.e. 0.011 1/s at 1e4 N/m, 0.06-0.11 at 1e5, 0.83 at 1e6;
test_euler_error_is_within_the_floor checks it on one case). The measured rates are within
1.8 % of the predicted ones. One semi-implicit Euler step per period reproduces the continuous loop's rate
instead: test_one_step_per_period_is_the_continuous_loop.
"""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from hybridgen.analysis import contact, paper  # noqa: E402
from hybridgen.evidence import sampled  # noqa: E402

R = contact.Remedies
# (theta2 deg, k N/m, delay, duration s, remedies): predicted ln(radius)/T at 1 kHz in the comment
CASES = [
    (60.0, 1e4, 0, 0.5, R()),  # -2.13 (boundary 3.0e4 N/m)
    (60.0, 1e5, 0, 0.6, R()),  # +7.21
    (120.0, 1e5, 0, 0.5, R()),  # -7.39 (boundary 1.70e5 N/m)
    (120.0, 1e6, 0, 0.1, R()),  # +77.5
    (120.0, 3e4, 1, 0.5, R()),  # -8.98 (boundary 5.69e4 N/m)
    (120.0, 1e5, 1, 0.4, R()),  # +13.5
    # the remedies' discrete states: filter fh_(k-1), integral z_k and the held torque
    (60.0, 1e4, 1, 0.5, R(damping=100.0, integral=5.0, filter_s=0.002)),  # -2.54 (the integral's mode)
    (120.0, 1e5, 1, 0.4, R(damping=100.0, filter_s=0.002)),  # +10.6 (the wall mode)
]


def setup_of(lib, theta2, k, delay, duration, remedies, substeps=100, integrator="euler", kf=1.0):
    setup = contact.wall_setup(lib, theta2, "min_norm", k, kf, duration)
    return replace(setup, loop=contact.Loop(1000.0, delay, substeps, integrator), remedies=remedies)


def log_radius(lib, setup, k):
    return np.log(contact.sampled_prediction(lib, replace(setup, stiffness=k))[0])


@pytest.mark.parametrize(
    "theta2, k, delay, duration, remedies",
    CASES,
    ids=[f"{c[0]:g}deg-{c[1]:g}-d{c[2]}-{c[4].any()}" for c in CASES],
)
def test_mujoco_confirms_the_sampled_rate(compiled, theta2, k, delay, duration, remedies):
    arm, lib = compiled("an_hollerbach_2r")
    setup = setup_of(lib, theta2, k, delay, duration, remedies)
    # >= 10 % from the boundary in stiffness: the same side over [k / 1.1, 1.1 k]
    side = np.sign(log_radius(lib, setup, k))
    assert all(np.sign(log_radius(lib, setup, k * 1.1**e)) == side for e in np.linspace(-1, 1, 9))
    trace = contact.simulate(arm, lib, setup)
    run = contact.metrics(setup, trace, lib, arm)
    assert run["reference"].startswith("sampled")
    predicted, measured = run["predicted_rate"], run["measured_rate"]
    assert predicted == np.log(run["radius"]) / 1e-3  # the same double: 1 / 1000.0 == 1e-3
    tolerance = contact.RATE_RTOL * abs(predicted) + contact.rate_floor(lib, setup)
    assert run["rate_tolerance"] == tolerance
    assert abs(measured - predicted) <= tolerance, run
    # grows above radius 1, decays below; the fit saw at least 40 samples, all in contact
    assert np.sign(measured) == np.sign(run["radius"] - 1) == side, run
    assert run["contact_kept"] and run["fitted_s"] >= 0.04, run
    assert run["agrees"]


def test_full_loop_is_the_c_loop_for_the_paper_arm(compiled):
    """The measurement's eigenvector comes from the loop in joint coordinates with nothing
    removed; for the paper's arm against the wall its uncontrolled subspace is empty (rank NQ),
    so its eigenvalues are the C's poles and structural poles (the integral's unexcited y row,
    exactly 1). Tolerance: 1e-9, the C's and numpy's eigenvalues of a 9 x 9 matrix of norm ~1
    differ by a few ulp times its conditioning (simple eigenvalues)."""
    arm, lib = compiled("an_hollerbach_2r")
    for case in (CASES[5], CASES[6]):
        setup = setup_of(lib, *case)
        r = setup.remedies.settings(2)
        reduced = sampled.sampled_loop(
            arm, setup.q0, setup.S, setup.kp, setup.kv, setup.kf, contact.wall_stiffness(lib, setup),
            "min_norm", 1e-3, setup.loop.delay, 1e-10, r["kd"], r["ki"], r["tau_f"], setup.f_des,
        )  # fmt: skip
        assert reduced["rank"] == arm.nq
        re, im, n_poles, n_structural, _ = lib.poles_sampled(
            setup.q0, setup.S, setup.kp, setup.kv, setup.kf, contact.wall_stiffness(lib, setup), "min_norm",
            1e-3, setup.loop.delay, kd=r["kd"], ki=r["ki"], tau_f=r["tau_f"], f_des=setup.f_des,
        )  # fmt: skip
        full = np.sort_complex(np.linalg.eigvals(contact.sampled_loop_matrix(arm, setup)))
        c = np.sort_complex(re[: n_poles + n_structural] + 1j * im[: n_poles + n_structural])
        assert len(full) == len(c) and np.max(np.abs(full - c)) <= 1e-9


def test_euler_error_is_within_the_floor(compiled):
    """The floor's justification on one case (theta2 = 120 deg, 1e5 N/m): 100 semi-implicit
    Euler substeps against RK4 with 100, the rates measured differ by less than omega^2 h / 2."""
    arm, lib = compiled("an_hollerbach_2r")
    rates = {}
    for integrator in contact.INTEGRATORS:
        setup = setup_of(lib, *CASES[2], integrator=integrator)
        rates[integrator] = contact.metrics(setup, contact.simulate(arm, lib, setup), lib, arm)[
            "measured_rate"
        ]
    half = contact.rate_floor(lib, setup) - contact.RATE_FLOOR
    assert 0 < abs(rates["euler"] - rates["rk4"]) <= half, (rates, half)


def test_one_step_per_period_is_the_continuous_loop(compiled):
    """One semi-implicit Euler step per period (the old scenario) reproduces the continuous loop's
    rate (poles_contact's margin, -3.16 1/s at 60 deg, 1e4 N/m), not the sampled loop's (-2.13):
    within 5 % of the first, more than 30 % off the second."""
    arm, lib = compiled("an_hollerbach_2r")
    setup = setup_of(lib, *CASES[0], substeps=1)
    run = contact.metrics(setup, contact.simulate(arm, lib, setup), lib, arm)
    margin = lib.poles_contact(
        setup.q0,
        paper.SELECTION,
        paper.KP,
        paper.KV,
        setup.kf,
        contact.wall_stiffness(lib, setup),
        "min_norm",
    )[3]
    assert run["reference"].startswith("continuous") and run["predicted_rate"] == margin
    assert abs(run["measured_rate"] - margin) <= 0.05 * abs(margin), run
    assert abs(run["measured_rate"] - run["sampled_rate"]) >= 0.3 * abs(run["sampled_rate"]), run


@pytest.mark.parametrize("kf, grows", [(0.1, False), (1.0, True)])
def test_mujoco_confirms_the_remedy_study(compiled, kf, grows):
    """The remedy study's answer (make paper's report, docs/contact.md "At the control rate"):
    against 1e6 N/m at 1 kHz with one period of delay, kd = 500 N s/m makes min_norm stable with
    kf = 0.1 and does not with kf = 1. MuJoCo (RK4, 20 substeps of 50 us, omega h <= 0.04 for the
    ~750 rad/s wall mode; Euler's ~0.8 1/s error at 1e6 N/m would be of the order of the stable
    rates, -6 and -12 1/s) agrees at theta2 = 60 and 120 deg within the tolerance above
    (measured: within 0.07 1/s)."""
    arm, lib = compiled("an_hollerbach_2r")
    for theta2 in (60.0, 120.0):
        setup = setup_of(lib, theta2, 1e6, 1, 0.25, R(damping=500.0), 20, "rk4", kf)
        run = contact.metrics(setup, contact.simulate(arm, lib, setup), lib, arm)
        assert (run["radius"] > 1) == grows and (run["measured_rate"] > 0) == grows, run
        tolerance = contact.RATE_RTOL * abs(run["predicted_rate"]) + contact.rate_floor(lib, setup)
        assert abs(run["measured_rate"] - run["predicted_rate"]) <= tolerance, run
        assert run["contact_kept"], run


TUNED = Path(__file__).parents[1] / "docs" / "tune" / "an_hollerbach_2r_wall.yaml"


def test_mujoco_confirms_the_tuned_and_the_paper_gains(compiled):
    """Issue 22 (docs/tune.md, "Measured"): the gains `hybridgen tune an_hollerbach_2r
    --stiffness 1e3:1e6 --selection y:x --box q2=15deg:165deg --at q1=0` wrote (min_norm, 1 kHz,
    delay 1; docs/tune/an_hollerbach_2r_wall.yaml, read by the --gains reader) and the paper's,
    against the interval's stiffest wall, 1e6 N/m, at theta2 = 60 deg, min_norm, 1 kHz, delay 1,
    the default fine plant (100 semi-implicit Euler substeps). The expectation is the sampled
    analysis (poles_sampled, the C library; not MuJoCo): the paper's gains have radius > 1 and the
    force bounces off the wall (contact lost within the run: growing at ~180 1/s from a start
    1 % of the static penetration off, the mode reaches the whole 10 N in ~0.03 s); the tuned
    gains have radius < 1, contact is kept over the whole run and the force is held: its error
    over the run's last fifth is below 1 % of the 10 N pressed (the start's own deviation), while
    the least stable mode decays as predicted. Rates: the tolerance of the other cases here,
    5 % of the prediction plus rate_floor (2.1 1/s at 1e6 N/m with 10 us substeps);
    measured within 0.11 1/s (paper: +182.8, tuned: -62.6)."""
    from types import SimpleNamespace

    from hybridgen.cli.options import gains_file

    arm, lib = compiled("an_hollerbach_2r")
    tuned = gains_file(SimpleNamespace(gains=TUNED), arm, {})
    assert tuned.status == "feasible" and tuned.tuned_for == (1000.0, 1)
    for name, duration, kp, kv, kf, kd in (
        ("paper", 0.05, paper.KP, paper.KV, np.array([1.0, 0.0]), 0.0),
        ("tuned", 0.25, tuned.kp, tuned.kv, tuned.kf, tuple(tuned.force_damping)),
    ):
        setup = replace(setup_of(lib, 60.0, 1e6, 1, duration, R(damping=kd)), kp=kp, kv=kv, kf=kf)
        run = contact.metrics(setup, contact.simulate(arm, lib, setup), lib, arm)
        stable = name == "tuned"
        assert (run["radius"] < 1) == stable and (run["measured_rate"] < 0) == stable, (name, run)
        tolerance = contact.RATE_RTOL * abs(run["predicted_rate"]) + contact.rate_floor(lib, setup)
        assert abs(run["measured_rate"] - run["predicted_rate"]) <= tolerance, (name, run)
        assert run["contact_kept"] and not run["diverged"], (name, run)
        assert run["contact_lost"] != stable, (name, run)
        if stable:
            assert run["force_error_steady_N"] < 0.01 * contact.FORCE, run
