"""The sampled controller (P_controller_*, hybridgen.Controller; the law: /work/notes ->
docs/controller.md and the header's "The controller").

- Remedies off and xd_des = 0: tau is hybrid_step's bit for bit (the IEEE bits compared), on
  every bundled arm, double and float, random inputs with 0/1 diagonal and general projector S,
  every formulation, over several ticks of one controller.
- Each remedy against a numpy implementation of the law written here from the spec: the filter
  recursion, the integral with its clamp, the damping, the desired velocity, rate limit then
  saturation, and the seeding after init, reset and an error. The position part of that
  reference is the library's hybrid_step, given the filtered force (checked against numpy
  elsewhere), plus kv.theta(xd_des) from joint_error (the map is linear in its column). The
  tolerance is relative, 1e-10 of the torque's scale in double: the two sides sum the same
  terms in another order (a few ulp per tick), the filter contracts errors (a < 1), the
  integral adds them over at most 40 ticks, the clamps pass them through; random data never
  put a clamp within 1e-10 of its threshold.
- Bad configurations refused with the documented codes; a non-finite sample: the error,
  tau = 0, the state unseeded.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest

from conftest import BUNDLED
from hybridgen import Controller, HybridgenError, load
from hybridgen.evidence import reference, verify
from hybridgen.kit import contract

FORMULATIONS = contract.LABELS
CODES = {name: value for name, value, _ in contract.ERROR_CODES}
RTOL = 1e-10  # double; see gen/evidence/verify.py


def bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x).view(np.uint64 if x.dtype == np.float64 else np.uint32)


def general_projector(nt: int, rng) -> np.ndarray:
    """R^T diag(s) R with a random orthogonal R and s with both 0 and 1 (if nt > 1)."""
    s = np.zeros(nt)
    s[: max(1, nt // 2)] = 1
    R, _ = np.linalg.qr(rng.normal(size=(nt, nt)))
    return R.T @ np.diag(s) @ R


def equal_to_hybrid_step(arm, lib, n_configs: int, seed: int) -> int:
    rng, dtype, compared = np.random.default_rng(seed), lib.dtype, 0
    for k in range(n_configs):
        case = verify.random_case(arm, rng, dtype)
        if k % 3 == 0:
            S = np.diag(rng.integers(0, 2, arm.nt).astype(float))
        elif k % 3 == 1:
            S = np.diag(np.arange(arm.nt) % 2 == 0).astype(float)
        else:
            S = np.asarray(general_projector(arm.nt, rng), dtype=dtype).astype(float)
        for formulation in FORMULATIONS:
            ctl = Controller(lib, S=S, kp=case["kp"], kv=case["kv"], kf=case["kf"], formulation=formulation)
            for _ in range(3):  # the state must not matter with the remedies off
                q = np.asarray(sample := verify.sample_q(arm, rng), dtype=dtype)
                qd = np.asarray(rng.normal(size=arm.nq), dtype=dtype)
                f = np.asarray(rng.normal(size=arm.nt), dtype=dtype)
                args = (q, qd, case["T_des"])
                try:
                    expected = lib.hybrid_step(
                        *args, S, f, case["f_des"], case["kp"], case["kv"], case["kf"], formulation
                    )
                except HybridgenError as exc:
                    with pytest.raises(HybridgenError) as got:
                        ctl.step(*args, f, case["f_des"])
                    assert got.value.code == exc.code
                    continue
                tau = ctl.step(*args, f, case["f_des"], np.zeros(arm.nt))
                assert np.array_equal(bits(tau), bits(expected)), (
                    arm.name,
                    formulation,
                    sample,
                    tau,
                    expected,
                )
                compared += 1
    return compared


@pytest.mark.parametrize("name", BUNDLED)
def test_remedies_off_is_hybrid_step_bit_for_bit(compiled, name):
    arm, lib = compiled(name)
    assert equal_to_hybrid_step(arm, lib, 12, seed=5) > 80


@pytest.mark.parametrize("name", BUNDLED)
def test_remedies_off_is_hybrid_step_bit_for_bit_in_float(compiled, float_folders, name):
    arm, _ = compiled(name)
    lib = load(float_folders[name])
    assert lib.dtype == np.float32
    assert equal_to_hybrid_step(arm, lib, 6, seed=6) > 40


class Reference:
    """The law of the spec in numpy, tick by tick (its own state)."""

    def __init__(self, lib, S, kp, kv, kf, formulation, period, kd, ki, z_max, tau_f, dtau_max, saturate):
        self.lib, self.S, self.kp, self.kv, self.kf = lib, S, kp, kv, kf
        self.formulation, self.T, self.kd, self.ki, self.z_max = formulation, period, kd, ki, z_max
        self.tau_f, self.dtau_max, self.saturate = tau_f, dtau_max, saturate
        self.F = np.eye(lib.nt) - S
        effort = [j["effort"] or 0.0 for j in lib.manifest["joints"]]
        self.effort = np.array(effort)
        self.reset()

    def reset(self):
        self.z, self.fh, self.tau_prev, self.seeded = np.zeros(self.lib.nt), None, None, False

    def step(self, q, qd, T_des, f, f_des, xd_des):
        lib, F = self.lib, self.F
        if not self.seeded or self.tau_f == 0:
            fh = f.copy()
        else:
            a = np.exp(-self.T / self.tau_f)
            fh = a * self.fh + (1 - a) * f
        J = lib.jacobian(q)
        tau = lib.hybrid_step(q, qd, T_des, self.S, fh, f_des, self.kp, self.kv, self.kf, self.formulation)
        tau = tau + self.kv * lib.joint_error(q, self.S, xd_des, self.formulation)
        tau = tau + J.T @ F @ (self.z - self.kd * (F @ J @ qd))
        self.z = np.clip(self.z + self.T * self.ki * (F @ (f_des - fh)), -self.z_max, self.z_max)
        if self.seeded:
            limited = self.dtau_max > 0
            change = np.clip(tau - self.tau_prev, -self.T * self.dtau_max, self.T * self.dtau_max)
            tau = np.where(limited, self.tau_prev + change, tau)
        if self.saturate:
            limited = self.effort > 0
            tau = np.where(limited, np.clip(tau, -self.effort, self.effort), tau)
        self.fh, self.tau_prev, self.seeded = fh, tau, True
        return tau


def remedies(lib, rng):
    nq, nt = lib.nq, lib.nt
    return {
        "kd": rng.uniform(5, 50, nt),
        "ki": rng.uniform(1, 20, nt),
        "z_max": rng.uniform(0.05, 0.5, nt),  # small: the clamp acts within the run
        "tau_f": 0.004,
        "dtau_max": np.where(np.arange(nq) % 2 == 0, 2000.0, 0.0),  # 2 N m per 1 ms tick
        "saturate": True,
    }


def check_against_reference(lib, arm, S, formulation, extras, ticks, rng):
    """40 ticks of the controller and the reference from a random case; how often the integral's
    clamp, the saturation and the rate limit acted."""
    case = verify.random_case(arm, rng)
    settings = dict(
        S=S, kp=case["kp"], kv=case["kv"], kf=case["kf"], formulation=formulation, period=1e-3, **extras
    )
    ctl, ref = Controller(lib, **settings), Reference(lib, **settings)
    q0, T_des = verify.sample_q(arm, rng), case["T_des"]
    seen, prev = {"rate": 0, "clamp": 0, "saturated": 0}, None
    for k in range(ticks):
        q = q0 + 0.01 * np.sin(0.3 * k + np.arange(arm.nq))
        qd = rng.normal(size=arm.nq)
        f = 5 * rng.normal(size=arm.nt)
        f_des, xd_des = case["f_des"], 0.1 * rng.normal(size=arm.nt)
        tau, expected = ctl.step(q, qd, T_des, f, f_des, xd_des), ref.step(q, qd, T_des, f, f_des, xd_des)
        scale = 1 + np.max(np.abs(expected))
        assert np.max(np.abs(tau - expected)) <= 1e-10 * scale, (k, tau, expected)
        assert np.max(np.abs(ctl.z - ref.z)) <= 1e-10 * (1 + np.max(np.abs(ref.z)))
        assert np.max(np.abs(ctl.fh - ref.fh)) <= 1e-10 * (1 + np.max(np.abs(ref.fh)))
        seen["clamp"] += int(np.any(np.isclose(np.abs(ref.z), extras["z_max"]) & (extras["ki"] > 0)))
        seen["saturated"] += int(np.any((ref.effort > 0) & np.isclose(np.abs(tau), ref.effort)))
        limited = extras["dtau_max"] > 0
        if prev is not None:
            seen["rate"] += int(np.any(np.isclose(np.abs(tau - prev), 1e-3 * extras["dtau_max"]) & limited))
        prev = tau
    return seen


@pytest.mark.parametrize("name", ["an_hollerbach_2r", "panda"])
def test_each_remedy_against_the_numpy_law(compiled, name):
    arm, lib = compiled(name)
    rng = np.random.default_rng(11)
    full = remedies(lib, rng)
    nq, nt = lib.nq, lib.nt
    off = {
        "kd": np.zeros(nt),
        "ki": np.zeros(nt),
        "z_max": np.zeros(nt),
        "tau_f": 0.0,
        "dtau_max": np.zeros(nq),
        "saturate": False,
    }
    singles = [
        {"kd": full["kd"]},
        {"ki": full["ki"], "z_max": full["z_max"]},
        {"tau_f": full["tau_f"]},
        {"dtau_max": full["dtau_max"]},
        {"saturate": True},
        full,
    ]
    S_diagonal = np.diag((np.arange(nt) % 2 == 1).astype(float))
    for single in singles:
        extras = {**off, **single}
        seen = {"rate": 0, "clamp": 0, "saturated": 0}
        for S in (S_diagonal, general_projector(nt, rng)):
            for formulation in FORMULATIONS:
                counts = check_against_reference(lib, arm, S, formulation, extras, 40, rng)
                seen = {k: seen[k] + counts[k] for k in seen}
        if extras["ki"].any():
            assert seen["clamp"], "the integral's clamp never acted"
        if extras["dtau_max"].any():
            assert seen["rate"], "the rate limit never acted"


def test_saturation_after_the_rate_limit(compiled):
    """The Panda (effort limits 87 and 12 N m) with a large torque: the output never exceeds the
    limits even where the rate limit would allow more, and it is the reference's."""
    arm, lib = compiled("panda")
    rng = np.random.default_rng(12)
    extras = {**remedies(lib, rng), "dtau_max": np.full(lib.nq, 1e6)}
    case = verify.random_case(arm, rng)
    settings = dict(
        S=np.eye(6), kp=100 * case["kp"], kv=case["kv"], kf=case["kf"], formulation="damped", period=1e-3
    )
    ctl, ref = Controller(lib, **settings, **extras), Reference(lib, **settings, **extras)
    effort = ref.effort
    clamped = 0
    for k in range(10):
        q = verify.sample_q(arm, rng)
        args = (q, rng.normal(size=7), case["T_des"], rng.normal(size=6), case["f_des"], np.zeros(6))
        tau, expected = ctl.step(*args), ref.step(*args)
        assert np.all(np.abs(tau) <= effort)
        assert np.max(np.abs(tau - expected)) <= 1e-10 * (1 + np.max(np.abs(expected)))
        clamped += int(np.sum(np.abs(tau) == effort))
    assert clamped > 0


def raw_step(lib, state, q, qd, T_des, xd_des, f, f_des):
    """controller_step through ctypes without the wrapper's raise: (status, tau)."""
    symbol = getattr(lib._dll, f"{lib.name}_controller_step")
    tau = np.full(lib.nq, np.nan, dtype=lib.dtype)
    arrays = [np.ascontiguousarray(x, dtype=lib.dtype) for x in (q, qd, T_des, xd_des, f, f_des)]
    status = symbol(ctypes.byref(state), *arrays, tau)
    return status, tau


def test_seeding_after_init_reset_and_error(compiled):
    arm, lib = compiled("an_hollerbach_2r")
    rng = np.random.default_rng(13)
    extras = remedies(lib, rng)
    case = verify.random_case(arm, rng)
    settings = dict(
        S=np.diag([0.0, 1.0]),
        kp=case["kp"],
        kv=case["kv"],
        kf=case["kf"],
        formulation="min_norm",
        period=1e-3,
    )
    ctl = Controller(lib, **settings, **extras)
    q, T_des, f_des = np.array([0.1, 1.2]), case["T_des"], case["f_des"]

    def sample():
        return q + 0.01 * rng.normal(size=2), rng.normal(size=2), 5 * rng.normal(size=2)

    def first_tick():
        qk, qd, f = sample()
        tau = ctl.step(qk, qd, T_des, f, f_des)
        # seeded with the sample: fh = f exactly, z was 0 (so no integral term), no rate limit:
        # the law with the filter off, its damping, then only the saturation
        expected = Controller(lib, **settings, kd=extras["kd"], saturate=True).step(qk, qd, T_des, f, f_des)
        assert np.array_equal(ctl.fh, f) and np.array_equal(tau, expected)
        assert ctl.seeded and ctl.z.any()  # the integral was updated after tau
        return tau

    assert not ctl.seeded and not ctl.z.any()
    first_tick()
    for _ in range(5):
        ctl.step(*sample()[:2], T_des, sample()[2], f_des)
    ctl.reset()
    assert not ctl.seeded and not ctl.z.any()
    first_tick()
    ctl.step(*sample()[:2], T_des, sample()[2], f_des)
    # a non-finite sample: the error, tau = 0, the state unseeded
    status, tau = raw_step(
        lib, ctl.state, np.array([np.nan, 0.0]), np.zeros(2), T_des, np.zeros(2), np.zeros(2), f_des
    )
    assert status == CODES["ERR_NONFINITE"] and np.all(tau == 0)
    assert not ctl.seeded and not ctl.z.any()
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        ctl.step(np.zeros(2), np.zeros(2), T_des, np.array([np.inf, 0.0]), f_des)
    first_tick()


def bad_configurations(nq: int, nt: int):
    """(settings changed, expected status)."""
    neg_nq, neg_nt = -np.ones(nq), -np.ones(nt)
    ki = np.ones(nt)
    return [
        ({"period": 0.0}, "ERR_BAD_CONFIG"),
        ({"period": -1e-3}, "ERR_BAD_CONFIG"),
        ({"period": np.nan}, "ERR_NONFINITE"),
        ({"period": np.inf}, "ERR_NONFINITE"),
        ({"kp": neg_nq}, "ERR_BAD_CONFIG"),
        ({"kv": neg_nq}, "ERR_BAD_CONFIG"),
        ({"kf": neg_nt}, "ERR_BAD_CONFIG"),
        ({"kd": neg_nt}, "ERR_BAD_CONFIG"),
        ({"ki": neg_nt}, "ERR_BAD_CONFIG"),
        ({"z_max": neg_nt}, "ERR_BAD_CONFIG"),
        ({"dtau_max": neg_nq}, "ERR_BAD_CONFIG"),
        ({"tau_f": -0.01}, "ERR_BAD_CONFIG"),
        ({"tau_f": np.nan}, "ERR_NONFINITE"),
        ({"ki": ki}, "ERR_BAD_CONFIG"),  # ki > 0 with z_max = 0
        ({"ki": ki, "z_max": np.zeros(nt)}, "ERR_BAD_CONFIG"),
        ({"kp": np.full(nq, np.nan)}, "ERR_NONFINITE"),
        ({"S": 0.5 * np.eye(nt)}, "ERR_BAD_SELECTION"),  # symmetric, not idempotent
        ({"formulation": 7}, "ERR_BAD_FORMULATION"),
        ({"formulation": -1}, "ERR_BAD_FORMULATION"),
    ]


@pytest.mark.parametrize("name", ["an_hollerbach_2r", "panda"])
def test_bad_configurations_are_refused(compiled, name):
    arm, lib = compiled(name)
    good = dict(S=np.eye(lib.nt), kp=np.ones(lib.nq), kv=np.ones(lib.nq), kf=np.ones(lib.nt))
    q, T_des = np.zeros(lib.nq), lib.fk(np.zeros(lib.nq))
    zeros = np.zeros(lib.nt)
    for change, code in bad_configurations(lib.nq, lib.nt):
        with pytest.raises(HybridgenError) as got:
            Controller(lib, **{**good, **change})
        assert got.value.name == code, (change, got.value)
        # configure refuses it too, and the controller runs on unchanged
        ctl = Controller(lib, **good)
        before = ctl.step(q, q, T_des, zeros, zeros)
        with pytest.raises(HybridgenError) as got:
            ctl.configure(**change)
        assert got.value.name == code, (change, got.value)
        assert np.array_equal(ctl.step(q, q, T_des, zeros, zeros), before)
    # saturate other than 0/1, through the struct
    config = lib.structs["controller_config"]()
    ctl = Controller(lib, **good)
    for field in ("S", "kp", "kv", "kf"):
        np.ctypeslib.as_array(getattr(config, field))[:] = np.ravel(good[field])
    config.period, config.formulation, config.saturate = 1e-3, 1, 2
    with pytest.raises(HybridgenError, match="ERR_BAD_CONFIG"):
        lib.controller_init(ctl.state, config)
    # a controller whose init failed (and a zeroed one) refuses every call but init
    for state in (ctl.state, lib.structs["controller"]()):
        status, tau = raw_step(lib, state, q, q, T_des, zeros, zeros, zeros)
        assert status == CODES["ERR_BAD_CONFIG"] and np.all(tau == 0)
        with pytest.raises(HybridgenError, match="ERR_BAD_CONFIG"):
            lib.controller_reset(state)
    symbol = getattr(lib._dll, f"{lib.name}_controller_reset")
    assert symbol(None) == CODES["ERR_NULL"]
    assert getattr(lib._dll, f"{lib.name}_controller_init")(None, ctypes.byref(config)) == CODES["ERR_NULL"]


def test_contact_transition_is_rate_limited(compiled):
    """The Panda switches z from position- to force-controlled and back between two steps: the
    output moves by at most T dtau_max per tick, and an integral row that becomes
    position-controlled is zeroed (the others keep their value)."""
    arm, lib = compiled("panda")
    free, touch = np.eye(6), np.diag([1.0, 1, 0, 1, 1, 1])
    q = np.array([0.0, 0.3, 0.0, -2.2, 0.0, 2.5, np.pi / 4])
    T_des = lib.fk(q + 0.02)
    dtau_max = np.full(7, 500.0)
    ctl = Controller(lib, S=free, kp=np.full(7, 400.0), kv=np.full(7, 2.5), kf=np.ones(6), dtau_max=dtau_max)
    f_des = np.array([0, 0, -10.0, 0, 0, 0])
    tau = ctl.step(q, np.zeros(7), T_des, np.zeros(6), f_des)
    for _ in range(3):
        tau = ctl.step(q, np.zeros(7), T_des, np.zeros(6), f_des)
    ctl.configure(S=touch, ki=np.full(6, 5.0), z_max=np.full(6, 3.0))
    jumped = False
    for _ in range(20):
        new = ctl.step(q, np.zeros(7), T_des, np.zeros(6), f_des)
        assert np.all(np.abs(new - tau) <= 1e-3 * dtau_max * (1 + 1e-12))
        jumped |= bool(np.any(np.abs(new - tau) >= 1e-3 * dtau_max * (1 - 1e-12)))
        tau = new
    assert jumped  # the law's own change is larger than one tick's limit
    z = ctl.z
    assert z[2] != 0 and not np.any(np.delete(z, 2))
    ctl.configure(S=np.diag([1.0, 1, 0, 1, 1, 0]))  # rz becomes force-controlled: z keeps its z row
    assert np.array_equal(ctl.z, z)
    ctl.configure(S=free)
    assert not ctl.z.any()


# controller_step_accel: the desired task acceleration fed forward, tau += M(q) thetadd_ff.


def pair(lib, settings):
    """Two controllers of one configuration: one stepped by controller_step, one by
    controller_step_accel."""
    return Controller(lib, **settings), Controller(lib, **settings)


def zero_acceleration_is_controller_step(arm, lib, n_configs: int, seed: int) -> int:
    """controller_step_accel with xdd_des = 0 against controller_step, the IEEE bits, with every
    remedy on (so the states must advance alike) and a random xd_des, over several ticks."""
    rng, dtype, compared = np.random.default_rng(seed), lib.dtype, 0
    for k in range(n_configs):
        case = verify.random_case(arm, rng, dtype)
        S = np.diag(rng.integers(0, 2, arm.nt).astype(float)) if k % 2 else general_projector(arm.nt, rng)
        S = np.asarray(S, dtype=dtype).astype(float)
        extras = remedies(lib, rng)
        for formulation in FORMULATIONS:
            settings = dict(S=S, kp=case["kp"], kv=case["kv"], kf=case["kf"], formulation=formulation)
            plain, accel = pair(lib, {**settings, **extras, "period": 1e-3})
            for _ in range(3):
                q = np.asarray(verify.sample_q(arm, rng), dtype=dtype)
                qd = np.asarray(rng.normal(size=arm.nq), dtype=dtype)
                f = np.asarray(5 * rng.normal(size=arm.nt), dtype=dtype)
                xd_des = np.asarray(0.1 * rng.normal(size=arm.nt), dtype=dtype)
                args = (q, qd, case["T_des"], f, case["f_des"], xd_des)
                try:
                    expected = plain.step(*args)
                except HybridgenError as exc:
                    with pytest.raises(HybridgenError) as got:
                        accel.step(*args, xdd_des=np.zeros(arm.nt))
                    assert got.value.code == exc.code
                    continue
                tau = accel.step(*args, xdd_des=np.zeros(arm.nt))
                assert np.array_equal(bits(tau), bits(expected)), (arm.name, formulation, tau, expected)
                for name in ("z", "fh", "tau_prev"):
                    assert np.array_equal(bits(getattr(accel, name)), bits(getattr(plain, name))), name
                compared += 1
    return compared


@pytest.mark.parametrize("name", BUNDLED)
def test_zero_acceleration_is_controller_step_bit_for_bit(compiled, float_folders, name):
    arm, lib = compiled(name)
    assert zero_acceleration_is_controller_step(arm, lib, 4, seed=21) > 25
    single = load(float_folders[name])
    assert single.dtype == np.float32
    assert zero_acceleration_is_controller_step(arm, single, 2, seed=22) > 12


def feed_forward_map(arm, J, S, formulation, rcond) -> np.ndarray:
    """xdd_des -> thetadd_ff in numpy from the kit's J: the formulation's map, as the position
    part's (J^-1 S or J^+ S, (S J)^+, or the damped map with lambda from the singular values
    of W^T J, S = W W^T, and the arm file's damping settings)."""
    if formulation == "original":
        return np.linalg.solve(J, S) if arm.nq == arm.nt else np.linalg.pinv(J, rcond=rcond) @ S
    if formulation == "damped":
        W = reference.selection_basis(S)
        U, s, Vt = np.linalg.svd(W.T @ J, full_matrices=False)
        threshold, lambda_max = arm.damping.threshold, arm.damping.lambda_max
        if s.size and s.min() < threshold:
            lam2 = lambda_max**2 * (1 - (s.min() / threshold) ** 2)
            return (Vt.T * (s / (s**2 + lam2))) @ U.T @ W.T
    return np.linalg.pinv(S @ J, rcond=rcond)


@pytest.mark.parametrize("name", ["an_hollerbach_2r", "planar_3r", "panda"])
def test_acceleration_feed_forward_against_numpy(compiled, name):
    """tau of controller_step_accel = controller_step's + M(q) P xdd_des, M and J the kit's, P the
    map in numpy (feed_forward_map), remedies off. Tolerance: RTOL = 1e-10 of the torque's
    scale (|tau| + |M| |P| |xdd_des|) times the map's condition number (verify.map_cond), as
    for hybrid_step against its reference: the map's error is ~ eps cond, and the sum adds a
    few ulp of |tau|. And xdd_des on the force-controlled rows alone (a 0/1 diagonal S) feeds
    nothing forward: the map contains S, so tau is controller_step's bit for bit."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(23)
    rcond = lib.manifest["numerics"]["rank_rtol"]
    compared = 0
    for k in range(8):
        case = verify.random_case(arm, rng)
        S = (
            np.diag((np.arange(arm.nt) + k) % 2 == 0).astype(float)
            if k % 2
            else general_projector(arm.nt, rng)
        )
        for formulation in FORMULATIONS:
            settings = dict(S=S, kp=case["kp"], kv=case["kv"], kf=case["kf"], formulation=formulation)
            plain, accel = pair(lib, settings)
            q, qd = verify.sample_q(arm, rng), rng.normal(size=arm.nq)
            xd_des, xdd_des = 0.1 * rng.normal(size=arm.nt), rng.normal(size=arm.nt)
            args = (q, qd, case["T_des"], case["f"], case["f_des"], xd_des)
            try:
                tau = plain.step(*args)
            except HybridgenError:
                continue  # a singular configuration (ORIGINAL): checked by the bit-for-bit test
            M, J = lib.inertia(q), lib.jacobian(q)
            P = feed_forward_map(arm, J, S, formulation, rcond)
            expected = tau + M @ (P @ xdd_des)
            cond = verify.map_cond(arm, q, S, J, contract.formulation(formulation).value, rcond)
            scale = verify.norm(tau) + verify.norm(M) * verify.norm(P) * verify.norm(xdd_des)
            got = accel.step(*args, xdd_des=xdd_des)
            verify.check(f"{name} {formulation}", got, expected, cond * scale, RTOL)
            assert verify.norm(got - tau) > 1e-6 * verify.norm(M) * verify.norm(P) * verify.norm(xdd_des)
            if k % 2:  # only the force-controlled rows: nothing is fed forward
                force_rows = np.where(np.diag(S) == 0, xdd_des, 0.0)
                plain.reset(), accel.reset()
                tau = plain.step(*args)
                assert np.array_equal(bits(accel.step(*args, xdd_des=force_rows)), bits(tau))
            compared += 1
    assert compared >= 18


def test_acceleration_step_errors(compiled):
    """A NULL xdd_des: ERR_NULL, tau = 0; a non-finite one: ERR_NONFINITE, tau = 0 and the
    state unseeded, as controller_step's inputs."""
    arm, lib = compiled("an_hollerbach_2r")
    ctl = Controller(lib, S=np.eye(2), kp=np.ones(2), kv=np.ones(2), kf=np.ones(2), tau_f=0.01)
    q, T_des, zeros = np.array([0.1, 1.2]), lib.fk(np.array([0.2, 1.0])), np.zeros(2)
    ctl.step(q, zeros, T_des, zeros, zeros)
    assert ctl.seeded
    symbol = getattr(ctypes.CDLL(lib._dll._name), f"{lib.name}_controller_step_accel")  # no argtypes
    tau = np.full(2, np.nan)
    q, qd, T_des, xd_des, f, f_des = (np.ascontiguousarray(x) for x in (q, zeros, T_des, zeros, zeros, zeros))
    inputs = [x.ctypes for x in (q, qd, T_des, xd_des)]
    status = symbol(ctypes.byref(ctl.state), *inputs, None, f.ctypes, f_des.ctypes, tau.ctypes)
    assert status == CODES["ERR_NULL"] and np.all(tau == 0) and not ctl.seeded
    ctl.step(q, zeros, T_des, zeros, zeros)
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        ctl.step(q, zeros, T_des, zeros, zeros, zeros, np.array([np.nan, 0.0]))
    assert not ctl.seeded
