"""`hybridgen contact`: the generated controller driving MuJoCo in contact.

MuJoCo (``mujoco`` from PyPI) simulates the arm's MJCF (gen/analysis/mjcf.py) as the plant,
integrated finer than the control period: the controller runs at its period T (``Loop.rate``,
default 1 kHz) and MuJoCo takes ``Loop.substeps`` steps of T / N per period (default N = 100,
semi-implicit Euler; or RK4). Per period the controller samples q, qd and f at kT (after
mj_forward), and the torque is held (MuJoCo's qfrc_applied) over the period: with delay 0 the
torque computed from the sample at kT acts over [kT, (k+1)T), with delay 1 over
[(k+1)T, (k+2)T), and over the first period [0, T) the torque computed from the first sample
(as if a sample identical to the first had preceded it). The torques are the generated
library's sampled controller, ``controller_step`` (hybrid_step's law with its state and the
remedies, the same shared library through ctypes: hybridgen.Controller), applied as joint
forces; the force f it is given is read from MuJoCo's force and torque sensors on the massless
tool body (the force the tool exerts on the environment, rotated to world axes: the library's
convention).

One semi-implicit Euler step per period (``substeps=1``) is not a sampled plant: MuJoCo
updates the velocity with the torque of the same step and the position with the new velocity,
which reproduces the *continuous* loop's rate, not the sampled loop's. That is the only case in
which the continuous linearization (``poles_contact``) is the reference; otherwise it is the
sampled loop's (``poles_sampled``).

The environment is MuJoCo's soft contact between the tool-tip sphere and a surface. A soft
contact row obeys f = (K I r + B v + a1) / R (MuJoCo's solver parameters: K, B from solref, I
the impedance from solimp, R the regularizer; r the penetration, a1 its acceleration): a spring
of stiffness K I / R, a damper B / R and an added mass 1 / R along the normal. Here the
impedance is constant (solimp d = 0.001, so the added mass is 0.1 % of the arm's along the
normal), B = 0, and K is calibrated from MuJoCo's own efc_KBIP and efc_R at the start, in the
model with the run's timestep and integrator, so that K I / R is the stiffness asked for: the
wall is then the linear spring of closed_loop_contact.

Scenarios:
- ``wall``: the paper's arm (an_hollerbach_2r, S = diag(0, 1), the paper's Kp, Kv, kf = 1 by
  default) pressing 10 N on a frictionless wall normal to x of stiffness k (default 1e4 N/m),
  from up to 0.1 mrad off the equilibrium (less against a stiff wall, so that the tip stays on
  it while the least stable mode grows 30-fold) at theta2 = 60 deg and 120 deg, both formulations; the
  rate of the least stable mode of the sampled loop, measured along its left eigenvector, is
  compared with ln(radius) / T of poles_sampled.
- ``table``: the Panda pressing 10 N down on a table (friction 0.2) while its tool traces a
  circle of 5 cm radius in x-y (period 4 s, reached after a 1 s speed ramp); S = diag(1, 1, 0, 1, 1, 1).
- ``tilted``: the same on a surface tilted by 20 deg about y, with the compliance frame
  rotated with it, S = R^T diag(1, 1, 0, 1, 1, 1) R, the circle in the surface plane.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from ..arm.armfile import Arm
from ..kit import contract
from ..library.controller import Controller
from ..library.loader import HybridgenError, Library
from . import mjcf

os.environ.setdefault("MUJOCO_GL", "osmesa")  # offscreen rendering (Debian's libosmesa6), before mujoco loads

BLOW_UP_SPEED = 1e3  # rad/s or m/s: a joint speed beyond it ends a run as diverged (a blow-up)
FORMULATIONS = (contract.ORIGINAL.label, contract.MIN_NORM.label)
IMPEDANCE = 1e-3  # MuJoCo's solimp d: the soft contact's added mass is d / (1 - d) of the arm's
TIMESTEP = 1e-3  # s: the timestep of the pictures' models (render(): kinematics only)
FORCE = 10.0  # N pressed on every surface
WALL_STIFFNESS = 1e4  # N/m: the wall's default
START_FRACTION = 0.01  # the wall's start off the equilibrium along the normal / static penetration
# The wall scenario's agreement of the measured rate with the prediction (metrics()):
# RATE_RTOL |predicted| + rate_floor(), the floor RATE_FLOOR + omega^2 h / 2 (1/s).
RATE_RTOL = 0.05
RATE_FLOOR = 0.02  # 1/s: the fit and the nonlinearity (RK4 meets the prediction to 0.001 at 1e4 N/m)
INTEGRATORS = ("euler", "rk4")  # MuJoCo's mjINT_EULER (semi-implicit) and mjINT_RK4
# The integral's anti-windup clamp in the scenarios (N, N m): far beyond any force they reach
# (10 N), so that it never acts and the linearization (which has no clamp) applies.
Z_MAX = 1e6


@dataclass(frozen=True)
class Remedies:
    """The departures from the paper's law in the force-controlled rows, all off by default (the
    C controller's kd, ki and tau_f; header: "The controller"): ``damping`` = kd (N s/m; N m s/rad
    in moment rows; one value for every row, or a tuple of one per row: a --gains file's),
    ``integral`` = ki (1/s; clamp Z_MAX), ``filter_s`` = tau_f (s)."""

    damping: float | tuple[float, ...] = 0.0
    integral: float = 0.0
    filter_s: float = 0.0

    def any(self) -> bool:
        return self != Remedies()

    def as_dict(self) -> dict:
        return asdict(self)

    def settings(self, nt: int) -> dict:
        """The Controller's keyword arguments."""
        return {
            "kd": np.broadcast_to(np.asarray(self.damping, float), (nt,)).copy(),
            "ki": np.full(nt, float(self.integral)),
            "z_max": np.full(nt, Z_MAX if self.integral else 0.0),
            "tau_f": float(self.filter_s),
        }


class ScenarioError(ValueError):
    """A scenario that does not exist or does not fit the arm."""


@dataclass(frozen=True)
class Loop:
    """How the controller and the plant run: the control ``rate`` (Hz; period T = 1 / rate), the
    computation ``delay`` (0 or 1 periods), MuJoCo's ``substeps`` per period (timestep T / N)
    and its ``integrator`` ("euler": semi-implicit Euler, "rk4")."""

    rate: float = 1000.0
    delay: int = 0
    substeps: int = 100
    integrator: str = "euler"

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    @property
    def timestep(self) -> float:
        return self.period / self.substeps

    def continuous(self) -> bool:
        """One semi-implicit Euler step per period, no delay: the plant that reproduces the
        continuous loop's rate (the only one the continuous linearization predicts)."""
        return self.substeps == 1 and self.integrator == "euler" and self.delay == 0

    def check(self) -> None:
        """ScenarioError on a value no run can use."""
        if not (np.isfinite(self.rate) and self.rate > 0):
            raise ScenarioError(f"the control rate must be a finite number > 0 Hz, got {self.rate!r}")
        if self.delay not in (0, 1):
            raise ScenarioError(f"the delay must be 0 or 1 period, got {self.delay!r}")
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise ScenarioError(f"substeps must be a whole number >= 1, got {self.substeps!r}")
        if self.integrator not in INTEGRATORS:
            raise ScenarioError(
                f"integrator must be one of {', '.join(INTEGRATORS)}, got {self.integrator!r}"
            )

    def as_dict(self) -> dict:
        return {**asdict(self), "period_s": self.period, "timestep_s": self.timestep}


@dataclass
class Setup:
    """One simulated run: the arm's controller, the surface and what is asked of it."""

    label: str
    formulation: str
    q0: np.ndarray  # initial configuration (the equilibrium for the wall)
    S: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    kf: np.ndarray
    f_des: np.ndarray
    normal: np.ndarray  # unit normal of the surface, pointing out of it (world)
    surface: str  # MJCF geom named "surface"
    friction: float
    stiffness: float  # N/m along the normal
    target: Callable[[float], np.ndarray]  # t (s) -> T_des (4x4)
    duration: float
    start: np.ndarray = field(default_factory=lambda: np.zeros(0))  # initial q (default q0)
    remedies: Remedies = Remedies()  # departures from the paper's law, off by default
    # t (s) -> the target's task velocity xd_des and acceleration xdd_des (task rows, world
    # frame), fed to the controller as feed_forward says; None: a fixed target.
    velocity: Callable[[float], np.ndarray] | None = None
    acceleration: Callable[[float], np.ndarray] | None = None
    feed_forward: str = "acceleration"  # one of FEED_FORWARD
    loop: Loop = Loop()  # the control period, delay and the plant's integration


def _box(name: str, size, pos, normal_angle_y: float = 0.0, rgba="0.6 0.6 0.7 0.6") -> str:
    return (
        f'    <geom name="{name}" type="box" size="{mjcf._numbers(size)}" pos="{mjcf._numbers(pos)}" '
        f'euler="0 {float(normal_angle_y)!r} 0" contype="0" conaffinity="0" rgba="{rgba}"/>\n'
    )


def _pair(condim: int, friction: float, stiffness_parameter: float) -> str:
    d = IMPEDANCE
    return (
        f'  <contact><pair name="surface" geom1="tool_tip" geom2="surface" condim="{condim}" '
        f'friction="{friction!r} {friction!r} 0.005 0.0001 0.0001" solref="{-stiffness_parameter!r} -0" '
        f'solimp="{d!r} {d!r} 0.001 0.5 2"/></contact>\n'
        '  <sensor><torque name="tool_torque" site="tool"/></sensor>\n'
    )


def _check_stiffness(stiffness: float) -> None:
    if not (np.isfinite(stiffness) and stiffness > 0):
        raise ScenarioError(f"the surface's stiffness must be a finite number > 0 N/m, got {stiffness!r}")


def wall_setup(
    lib: Library,
    theta2: float,
    formulation: str,
    stiffness: float = WALL_STIFFNESS,
    kf: float = 1.0,
    duration: float | None = None,
) -> Setup:
    """The paper's arm at theta1 = 0, theta2 (deg) pressing FORCE on a wall normal to x of
    ``stiffness`` (N/m), kf on the x row, starting 0.1 mrad off the equilibrium on both joints,
    or less against a stiff wall (START_FRACTION)."""
    from . import paper

    _check_stiffness(stiffness)
    if not (np.isfinite(kf) and kf >= 0):
        raise ScenarioError(f"kf must be a finite number >= 0, got {kf!r}")
    q0 = np.deg2rad([0.0, theta2])
    T0 = lib.fk(q0)
    # the wall's face where the tip penetrates by FORCE / k at the equilibrium
    face = T0[0, 3] + mjcf.TIP_RADIUS - FORCE / stiffness
    # The start: 0.1 mrad off on both joints, less against a stiff wall, so that the tip starts
    # at most START_FRACTION of the static penetration off along the normal (a mode that grows
    # 30-fold in the fit must not lift the tip off the wall).
    normal_shift = abs(lib.jacobian(q0)[0] @ np.ones(2))
    offset = min(1e-4, START_FRACTION * FORCE / stiffness / max(normal_shift, 1e-12))
    return Setup(
        f"theta2={theta2:g}deg",
        formulation,
        q0,
        paper.SELECTION,
        paper.KP,
        paper.KV,
        np.array([float(kf), 0.0]),
        np.array([FORCE, 0.0]),
        np.array([-1.0, 0.0, 0.0]),
        _box("surface", (0.05, 1.0, 0.3), (face + 0.05, 0.0, 0.0)),
        0.0,
        float(stiffness),
        lambda t, T0=T0: T0,
        duration or (0.25 if theta2 < 90 else 1.0),
        q0 + offset,
    )


def wall_setups(
    lib: Library, duration: float | None = None, stiffness: float = WALL_STIFFNESS, kf: float = 1.0
) -> list[Setup]:
    return [
        wall_setup(lib, theta2, formulation, stiffness, kf, duration)
        for theta2 in (60.0, 120.0)
        for formulation in FORMULATIONS
    ]


# s: the circle's speed ramp. A target that starts at full speed (a velocity step) excites the
# lightly damped heavy joints, and their ringing, not the tracking, would be the position error.
RAMP = 1.0
PANDA_READY = np.array([0.0, 0.3, 0.0, -2.2, 0.0, 2.5, np.pi / 4])  # tool pointing down, 0.5 m out


def surface_setups(
    lib: Library, tilt_deg: float, duration: float | None = None, stiffness: float = WALL_STIFFNESS
) -> list[Setup]:
    """The Panda's table (tilt 0) or tilted surface of ``stiffness`` (N/m) along its normal: rows
    x y z rx ry rz, one force row, the normal."""
    if lib.nt != 6:
        raise ScenarioError("the table scenarios need an arm with the six task rows x y z rx ry rz")
    _check_stiffness(stiffness)
    q0 = PANDA_READY
    T0 = lib.fk(q0)
    tilt = np.deg2rad(tilt_deg)
    R = np.array(
        [[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]]
    )  # surface axes
    normal, centre, k = R[:, 2], T0[:3, 3], float(stiffness)
    R6 = np.kron(np.eye(2), R.T)  # world rows -> surface rows, force and moment
    S = R6.T @ np.diag([1.0, 1, 0, 1, 1, 1]) @ R6
    thickness = 0.05
    # the surface through the tool tip's lowest point, lowered by the static penetration
    pos = centre - normal * (mjcf.TIP_RADIUS - FORCE / k + thickness)
    surface = _box("surface", (0.4, 0.4, thickness), pos, tilt)

    radius, period = 0.05, 4.0
    rate = 2 * np.pi / period  # rad/s of the circle's phase once at speed

    def phase(t):
        """The circle's phase, its rate and the rate's derivative: the speed rises from 0 over the
        first RAMP seconds as 10u^3 - 15u^4 + 6u^5 (u = t / RAMP: velocity and acceleration
        continuous), then stays."""
        if t >= RAMP:
            return rate * (t - RAMP / 2), rate, 0.0
        u = t / RAMP
        return (
            rate * RAMP * (2.5 * u**4 - 3 * u**5 + u**6),
            rate * (10 * u**3 - 15 * u**4 + 6 * u**5),
            rate / RAMP * (30 * u**2 - 60 * u**3 + 30 * u**4),
        )

    def target(t):
        angle, _, _ = phase(t)
        T = T0.copy()
        T[:3, 3] = centre + radius * (R[:, 0] * (np.cos(angle) - 1) + R[:, 1] * np.sin(angle))
        return T

    def task_rows(linear):  # the orientation is fixed: no angular velocity or acceleration
        return np.concatenate([linear, np.zeros(3)])[list(lib.manifest["task_indices"])]

    def velocity(t):  # d/dt of target's position
        angle, speed, _ = phase(t)
        return task_rows(radius * speed * (-R[:, 0] * np.sin(angle) + R[:, 1] * np.cos(angle)))

    def acceleration(t):  # d/dt of velocity: the ramp's tangential part and the centripetal r w^2
        angle, speed, speedup = phase(t)
        tangent = -R[:, 0] * np.sin(angle) + R[:, 1] * np.cos(angle)
        inward = -(R[:, 0] * np.cos(angle) + R[:, 1] * np.sin(angle))
        return task_rows(radius * (speedup * tangent + speed**2 * inward))

    # Uniform gains: Kv T and Kp T are then symmetric for MIN_NORM, so the loop in contact is
    # dissipative; kv is limited by the 1 kHz rate (kv dt / M_77 = 0.5 for the Panda's last joint,
    # 0.005 kg m^2), which leaves the heavy joints lightly damped (margin ~ -0.6 1/s).
    kp, kv = np.full(lib.nq, 400.0), np.full(lib.nq, 2.5)
    f_des = np.concatenate([-FORCE * normal, np.zeros(3)])
    label = "table" if tilt_deg == 0 else f"tilted {tilt_deg:g} deg"
    return [
        Setup(
            label,
            formulation,
            q0,
            S,
            kp,
            kv,
            np.full(6, 1.0),
            f_des,
            normal,
            surface,
            0.2,
            k,
            target,
            duration or 6.0,
            velocity=velocity,
            acceleration=acceleration,
        )
        for formulation in FORMULATIONS
    ]


SCENARIOS = {
    "wall": ("an_hollerbach_2r", lambda lib, duration, k, kf: wall_setups(lib, duration, k, kf)),
    "table": ("panda", lambda lib, duration, k, kf: surface_setups(lib, 0.0, duration, k)),
    "tilted": ("panda", lambda lib, duration, k, kf: surface_setups(lib, 20.0, duration, k)),
}
# Every scenario takes the surface's stiffness; kf is a parameter of these (the Panda's
# scenarios are written for theirs, kf = 1 on every row).
KF_PARAMETRIZED = ("wall",)
SHORTEST_RUN = {"wall": 0.25, "table": 6.0, "tilted": 6.0}  # s: each scenario's shortest default run


def check_periods(scenario: str, duration: float | None, loop: Loop) -> None:
    """ScenarioError when a run of ``scenario`` would be shorter than two control periods."""
    shortest = SHORTEST_RUN[scenario] if duration is None else duration
    if int(round(shortest / loop.period)) < 2:
        raise ScenarioError(
            f"a run of {shortest:g} s is shorter than two control periods of {loop.period:g} s: nothing "
            "to measure (raise --rate or --duration)"
        )


def scene(arm: Arm, setup: Setup, stiffness_parameter: float) -> str:
    condim = 1 if setup.friction == 0 else 3
    return mjcf.model_xml(
        arm, setup.surface, setup.loop.timestep, _pair(condim, setup.friction, stiffness_parameter)
    )


def calibrated_model(arm: Arm, setup: Setup):
    """The scene with the run's timestep T / N and integrator, and the contact's solref
    stiffness chosen so that K I / R = setup.stiffness at the start (MuJoCo's efc_KBIP and
    efc_R after mj_forward with the tip in contact, in that model).
    K enters linearly, so one rescaling from a first guess is exact."""
    import mujoco

    guess = 1e6
    model = mujoco.MjModel.from_xml_string(scene(arm, setup, guess))
    model.opt.integrator = (
        mujoco.mjtIntegrator.mjINT_RK4 if setup.loop.integrator == "rk4" else mujoco.mjtIntegrator.mjINT_EULER
    )
    data = mujoco.MjData(model)
    data.qpos[:] = setup.q0
    mujoco.mj_forward(model, data)
    if data.nefc == 0:
        raise ScenarioError(f"{setup.label}: the tool tip does not touch the surface at the start")
    # static normal force = sum over the contact's rows (one frictionless, 2 (condim - 1) for a
    # pyramidal friction cone, each with a unit normal component) of K I r / R
    first, count = data.contact[0].efc_address, (1 if setup.friction == 0 else 2 * (data.contact[0].dim - 1))
    effective = sum(
        data.efc_KBIP[i, 0] * data.efc_KBIP[i, 2] / data.efc_R[i] for i in range(first, first + count)
    )
    model.pair_solref[0, 0] = -guess * setup.stiffness / effective
    return model


@dataclass
class Trace:
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    f: np.ndarray  # measured, world, task rows
    pressing: np.ndarray  # N, the measured force along the inward normal
    position_error: np.ndarray  # norm of the position-controlled translational error (m)
    penetration: np.ndarray  # m, 0 when not in contact
    in_contact: np.ndarray
    stopped: str
    extra: np.ndarray  # the remedies' states as in linearization() (remedy_state), one row per sample
    # the state of the sampled loop at each sample, in the coordinates of
    # evidence.sampled.full_loop without dq, dqd (controller_state, then the delay's):
    # [fh_(k-1) - f_des (filter); z_k (integral); tau_(k-1) - tau_eq (delay 1)]
    sampled: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))


def equilibrium_torque(lib: Library, setup: Setup) -> np.ndarray:
    """The torque the law commands at rest at q0 with f = f_des (g(q0) + J^T f_des for the wall):
    what the held torque deviates from in the delay-1 state."""
    zeros = np.zeros(lib.nt)
    return lib.hybrid_step(
        setup.q0,
        np.zeros(lib.nq),
        lib.fk(setup.q0),
        setup.S,
        setup.f_des,
        setup.f_des,
        setup.kp,
        setup.kv,
        zeros,
        setup.formulation,
    )


# What the controller is given of a moving target: nothing (the paper's law, which sees only the
# pose), its velocity xd_des, or its velocity and acceleration xdd_des (controller_step_accel).
FEED_FORWARD = ("none", "velocity", "acceleration")


def feed_forward(setup: Setup, t: float) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(xd_des, xdd_des) at t as setup.feed_forward gives them; None: not fed forward."""
    velocity = setup.velocity if setup.feed_forward != "none" else None
    acceleration = setup.acceleration if setup.feed_forward == "acceleration" else None
    return (
        None if velocity is None else velocity(t),
        None if acceleration is None else acceleration(t),
    )


def simulate(arm: Arm, lib: Library, setup: Setup, progress=None) -> Trace:
    """Run ``setup``: per period T the controller samples q, qd and f at kT (mj_forward first),
    then MuJoCo takes N = substeps steps of T / N with the torque held in qfrc_applied (with
    delay 1, the torque computed one period earlier; over the first period, the first sample's)."""
    import mujoco

    loop = setup.loop
    loop.check()
    model = calibrated_model(arm, setup)
    data = mujoco.MjData(model)
    data.qpos[:] = setup.start if setup.start.size else setup.q0
    force_adr = model.sensor("tool_force").adr[0]
    torque_adr = model.sensor("tool_torque").adr[0]
    site = model.site("tool").id
    period = loop.period
    steps = int(round(setup.duration / period))
    if steps < 2:
        raise ScenarioError(
            f"a run of {setup.duration:g} s is shorter than two control periods of {period:g} s: "
            "nothing to measure"
        )
    rows = list(arm.task_indices)
    translational = [i for i, r in enumerate(rows) if r < 3]
    out = {k: [] for k in ("t", "q", "qd", "f", "press", "e", "pen", "contact", "extra", "sampled")}
    controller = Controller(
        lib,
        S=setup.S,
        kp=setup.kp,
        kv=setup.kv,
        kf=setup.kf,
        formulation=setup.formulation,
        period=period,
        **setup.remedies.settings(arm.nt),
    )
    basis = force_basis(setup.S)
    tau_eq = equilibrium_torque(lib, setup) if loop.delay else np.zeros(arm.nq)
    held = None  # delay 1: the torque computed at the previous sample
    stopped = ""
    for step in range(steps + 1):
        mujoco.mj_forward(model, data)
        t = step * period
        R = data.site_xmat[site].reshape(3, 3)
        wrench = np.concatenate(
            [R @ data.sensordata[force_adr : force_adr + 3], R @ data.sensordata[torque_adr : torque_adr + 3]]
        )
        f = wrench[rows]
        T_des = setup.target(t)
        q, qd = data.qpos.copy(), data.qvel.copy()
        xe = lib.pose_error(q, T_des) if np.all(np.isfinite(q)) else np.full(arm.nt, np.nan)
        selected = setup.S @ xe
        depth = max((-data.contact[i].dist for i in range(data.ncon)), default=0.0)
        for key, value in (
            ("t", t),
            ("q", q),
            ("qd", qd),
            ("f", f),
            ("press", -setup.normal @ wrench[:3]),
            ("e", np.linalg.norm(selected[translational])),
            ("pen", max(depth, 0.0)),
            ("contact", data.ncon > 0),
            ("extra", remedy_state(controller, setup, basis)),
        ):
            out[key].append(value)
        own = controller_state(controller, setup, f)  # before the tick changes it
        delayed = np.zeros(0)
        if loop.delay:  # tau_(k-1) - tau_eq; the first period's: the first sample's torque
            delayed = (tau_eq if held is None else held) - tau_eq
        out["sampled"].append(np.concatenate([own, delayed]))
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or np.max(np.abs(qd)) > BLOW_UP_SPEED:
            stopped = f"diverged at t = {t:.3f} s"
            break
        if step == steps:
            break
        xd_des, xdd_des = feed_forward(setup, t)
        try:
            tau = controller.step(q, qd, T_des, f, setup.f_des, xd_des, xdd_des)
        except HybridgenError as exc:
            stopped = f"controller_step failed at t = {t:.3f} s: {exc}"
            break
        if loop.delay:
            if held is None:
                held = tau
                out["sampled"][-1][len(own) :] = tau - tau_eq
            applied, held = held, tau
        else:
            applied = tau
        data.qfrc_applied[:] = applied
        mujoco.mj_step(model, data, nstep=loop.substeps)
        if progress is not None and steps >= 2000 and step % (steps // 20) == 0:
            progress(step / steps)
    if progress is not None and steps >= 2000:
        progress(1.0)
    return Trace(
        np.array(out["t"]),
        np.array(out["q"]),
        np.array(out["qd"]),
        np.array(out["f"]),
        np.array(out["press"]),
        np.array(out["e"]),
        np.array(out["pen"]),
        np.array(out["contact"], dtype=bool),
        stopped,
        np.array(out["extra"]),
        np.array(out["sampled"]),
    )


def force_basis(S: np.ndarray) -> np.ndarray:
    """Orthonormal basis N (NT x m) of the range of I - S (m = rank), so F = I - S = N N^T."""
    values, vectors = np.linalg.eigh(np.eye(len(S)) - S)
    return vectors[:, values > 0.5]


def controller_state(controller: Controller, setup: Setup, f: np.ndarray) -> np.ndarray:
    """The controller's states before a tick in the coordinates of evidence.sampled.full_loop:
    fh_(k-1) - f_des (NT, if the filter is on; before the first tick f_k - f_des, since the
    first tick seeds the filter with f_k: a fh + (1 - a) f_k = f_k), then z_k (NT, if the
    integral is on; C's z, updated after tau, is z_k before tick k)."""
    parts = []
    if setup.remedies.filter_s > 0:
        parts.append((controller.fh if controller.seeded else np.asarray(f, float)) - setup.f_des)
    if setup.remedies.integral:
        parts.append(controller.z)
    return np.concatenate(parts) if parts else np.zeros(0)


def remedy_state(controller: Controller, setup: Setup, N: np.ndarray) -> np.ndarray:
    """The controller's remedy states in the coordinates of linearization(): zeta = N^T z (if
    the integral is on), fh - f_des (if the filter is on; 0 before the first tick)."""
    parts = []
    if setup.remedies.integral:
        parts.append(N.T @ controller.z)
    if setup.remedies.filter_s > 0:
        parts.append(controller.fh - setup.f_des if controller.seeded else np.zeros(len(setup.f_des)))
    return np.concatenate(parts) if parts else np.zeros(0)


def linearization(lib: Library, q, S, kp, kv, kf, Ke, formulation: str, remedies: Remedies) -> np.ndarray:
    """State matrix of the loop in contact with the remedies in continuous time, state
    [q; qd; zeta; fh - f_des] (zeta = N^T z, F = N N^T, only with the integral; fh only with
    the filter): the C controller's law with its recursions taken to T -> 0, dz/dt =
    ki F (f_des - fh), tau_f dfh/dt = f - fh, tau += J^T F (z - kd F J qd).
    f - f_des = Ke J dq to first order; the library's matrix supplies everything else.
    (The sampled-data analysis of the same law, at its period, replaces this where it exists.)"""
    nq, nt = lib.nq, lib.nt
    r = remedies
    A = lib.closed_loop_contact(q, S, kp, kv, kf if r.filter_s == 0 else np.zeros(nt), Ke, formulation)
    if not r.any():
        return A
    settings = r.settings(nt)
    kd, ki = settings["kd"], settings["ki"]
    M, J, N = lib.inertia(q), lib.jacobian(q), force_basis(S)
    F = N @ N.T
    JN = J.T @ N
    m = N.shape[1] if r.integral else 0
    p = nt if r.filter_s > 0 else 0
    out = np.zeros((2 * nq + m + p, 2 * nq + m + p))
    out[: 2 * nq, : 2 * nq] = A
    acceleration = slice(nq, 2 * nq)
    out[acceleration, nq : 2 * nq] -= np.linalg.solve(M, J.T @ F @ np.diag(kd) @ F @ J)
    force_deviation = Ke @ J  # d(f - f_des)/dq
    if m:
        integrate = N.T @ np.diag(ki) @ F  # d zeta/dt = N^T ki.(F (f_des - fh))
        out[acceleration, 2 * nq : 2 * nq + m] = np.linalg.solve(M, JN)
        if p:
            out[2 * nq : 2 * nq + m, 2 * nq + m :] = -integrate
        else:
            out[2 * nq : 2 * nq + m, :nq] = -integrate @ force_deviation
    if p:
        g = slice(2 * nq + m, 2 * nq + m + p)
        out[acceleration, g] = -np.linalg.solve(M, J.T @ F @ np.diag(kf))
        out[g, :nq] = force_deviation / r.filter_s
        out[g, g] = -np.eye(nt) / r.filter_s
    return out


def wall_stiffness(lib: Library, setup: Setup) -> np.ndarray:
    """Ke of the linearization: the surface's stiffness along its normal (task rows x, y[, z])."""
    return wall_stiffness_of(lib.nt, setup)


def wall_stiffness_of(nt: int, setup: Setup) -> np.ndarray:
    return setup.stiffness * np.outer(setup.normal[:nt], setup.normal[:nt])


def rate_floor(lib: Library, setup: Setup) -> float:
    """The absolute part of the rate tolerance (1/s): RATE_FLOOR + omega^2 h / 2, omega^2 the
    largest eigenvalue of M^-1 J^T Ke J at q0 (the wall mode's squared frequency) and h MuJoCo's
    timestep. Semi-implicit Euler's error in the rate of that mode is first order in h: measured
    against RK4 on the paper's arm, 0.15 to 0.27 omega^2 h (0.011 1/s at 1e4 N/m, 0.06 to 0.11 at
    1e5, 0.83 at 1e6 with N = 100 substeps of 10 us; a quarter of that at N = 400), so the floor is
    about twice it (RK4's own departure from the prediction is <= 0.04 omega^2 h)."""
    Ke = wall_stiffness(lib, setup)
    M, J = lib.inertia(setup.q0), lib.jacobian(setup.q0)
    omega2 = float(np.max(np.linalg.eigvals(np.linalg.solve(M, J.T @ Ke @ J)).real))
    return RATE_FLOOR + omega2 * setup.loop.timestep / 2


def _fit(t: np.ndarray, modal: np.ndarray) -> tuple[float, int]:
    """Least-squares slope of log(modal) against t from the start until modal has grown 30-fold
    (or the end), and the number of samples fitted."""
    end = len(modal)
    grown = np.nonzero(modal > 30 * modal[0])[0]
    if grown.size:
        end = max(int(grown[0]), min(2, len(modal)))  # a line needs two points
    return float(np.polyfit(t[:end], np.log(modal[:end]), 1)[0]), end


def modal_rate(lib: Library, setup: Setup, trace: Trace) -> tuple[float, float]:
    """The continuous comparison, meaningful for the one-step-per-period plant only
    (Loop.continuous()): (predicted, measured) real part of the least stable pole, poles_contact's
    margin (with remedies: of linearization()), and the slope of log |w^H (x - x_eq)| (w the
    pole's left eigenvector of that matrix) fitted by least squares until that coordinate has grown
    30-fold or the run ends."""
    Ke = wall_stiffness(lib, setup)
    A = linearization(
        lib, setup.q0, setup.S, setup.kp, setup.kv, setup.kf, Ke, setup.formulation, setup.remedies
    )
    values, vectors = np.linalg.eig(A)
    if setup.remedies.any():  # the augmented system: all its poles from numpy
        margin = float(np.max(values.real))
    else:
        margin = lib.poles_contact(setup.q0, setup.S, setup.kp, setup.kv, setup.kf, Ke, setup.formulation)[3]
    left = np.linalg.inv(vectors)[int(np.argmax(values.real))]
    modal = np.abs(np.column_stack([trace.q - setup.q0, trace.qd, trace.extra]) @ left)
    return float(margin), _fit(trace.t, modal)[0]


def sampled_prediction(lib: Library, setup: Setup) -> tuple[float, complex]:
    """(radius, its pole): poles_sampled of the C library at the equilibrium, with the run's
    period, delay and remedies."""
    loop, r = setup.loop, setup.remedies.settings(lib.nt)
    re, im, n_poles, _, radius = lib.poles_sampled(
        setup.q0,
        setup.S,
        setup.kp,
        setup.kv,
        setup.kf,
        wall_stiffness(lib, setup),
        setup.formulation,
        loop.period,
        loop.delay,
        kd=r["kd"],
        ki=r["ki"],
        tau_f=r["tau_f"],
        f_des=setup.f_des,
    )
    poles = re[:n_poles] + 1j * im[:n_poles]
    return float(radius), complex(poles[int(np.argmax(np.abs(poles)))])


def sampled_loop_matrix(arm: Arm, setup: Setup) -> np.ndarray:
    """The discrete loop in joint coordinates, nothing removed (evidence.sampled.full_loop), state
    [dq; dqd; fh_(k-1) - f_des (filter); z (integral); tau_(k-1) - tau_eq (delay 1)]."""
    from ..evidence import sampled

    r = setup.remedies.settings(arm.nt)
    return sampled.full_loop(
        arm,
        setup.q0,
        setup.S,
        setup.kp,
        setup.kv,
        setup.kf,
        wall_stiffness_of(arm.nt, setup),
        setup.formulation,
        setup.loop.period,
        setup.loop.delay,
        contract.NUMERICS["double"]["rank_rtol"],
        r["kd"],
        r["ki"],
        r["tau_f"],
        setup.f_des,
    )


def sampled_rate(arm: Arm, lib: Library, setup: Setup, trace: Trace) -> dict:
    """The sampled loop's prediction, ln(radius) / T of poles_sampled, and the measured rate: the
    slope of log |w^H x_k| at the samples, x_k the loop's state in full_loop's coordinates and w
    the left eigenvector of the full loop's eigenvalue at the least stable pole, fitted until that
    coordinate has grown 30-fold or the run ends (``fitted_s``: over which time; ``contact_kept``:
    whether the tip touched the wall at every sample of it)."""
    radius, pole = sampled_prediction(lib, setup)
    loop = sampled_loop_matrix(arm, setup)
    values, vectors = np.linalg.eig(loop)
    nearest = int(np.argmin(np.abs(values - pole)))
    # The full loop's eigenvalue at the C's pole (the same loop when the uncontrolled subspace is
    # empty, as for the paper's arm against the wall; else the pole would not be there).
    if abs(values[nearest] - pole) > 1e-6 * max(1.0, abs(pole)):
        raise ScenarioError(
            f"{setup.label}: the loop in joint coordinates has no eigenvalue at poles_sampled's "
            f"least stable pole {pole:.6g} (nearest {values[nearest]:.6g})"
        )
    left = np.linalg.inv(vectors)[nearest]
    x = np.column_stack([trace.q - setup.q0, trace.qd, trace.sampled])
    modal = np.abs(x @ left)
    measured, end = _fit(trace.t, modal)
    period = setup.loop.period
    return {
        "radius": radius,
        "pole": [pole.real, pole.imag],
        "predicted_rate": float(np.log(radius) / period) if radius > 0 else float("-inf"),
        "measured_rate": measured,
        "fitted_s": float(trace.t[end - 1]),
        "contact_kept": bool(trace.in_contact[:end].all()),
    }


def metrics(setup: Setup, trace: Trace, lib: Library, arm: Arm) -> dict:
    free = np.eye(len(setup.f_des)) - setup.S
    error = np.linalg.norm((trace.f - setup.f_des) @ free.T, axis=1)  # the force rows' error, N
    first = int(np.argmax(trace.in_contact)) if trace.in_contact.any() else len(trace.t)
    tail = trace.t >= 0.8 * trace.t[-1]
    fed = feed_forward(setup, 0.0)
    out = {
        "formulation": setup.formulation,
        "duration_s": float(trace.t[-1]),
        "remedies": setup.remedies.as_dict(),
        "loop": setup.loop.as_dict(),
        "velocity_feed_forward": fed[0] is not None,
        "acceleration_feed_forward": fed[1] is not None,
        "force_error_rms_N": float(np.sqrt(np.mean(error**2))),
        "force_error_steady_N": float(np.mean(error[tail])),
        "position_error_rms_m": float(np.sqrt(np.mean(trace.position_error**2))),
        "peak_penetration_m": float(np.max(trace.penetration)),
        "contact_lost": bool(not trace.in_contact[first:].all()) if first < len(trace.t) else True,
        "diverged": bool(trace.stopped.startswith("diverged")),
        "stopped": trace.stopped,
    }
    if setup.label.startswith("theta2"):
        sampled = sampled_rate(arm, lib, setup, trace)
        out.update(
            stiffness_N_per_m=setup.stiffness,
            kf=float(setup.kf[0]),
            radius=sampled["radius"],
            sampled_rate=sampled["predicted_rate"],
            fitted_s=sampled["fitted_s"],
            contact_kept=sampled["contact_kept"],
        )
        if setup.loop.continuous():
            # One semi-implicit Euler step per period reproduces the continuous loop's rate:
            # poles_contact's (or linearization()'s) is the reference, not the sampled loop's.
            predicted, measured = modal_rate(lib, setup, trace)
            out["reference"] = "continuous (one semi-implicit Euler step per period)"
        else:
            predicted, measured = sampled["predicted_rate"], sampled["measured_rate"]
            out["reference"] = "sampled (poles_sampled: ln(radius) / T)"
        tolerance = RATE_RTOL * abs(predicted) + rate_floor(lib, setup)
        out.update(
            predicted_rate=predicted,
            measured_rate=measured,
            rate_tolerance=tolerance,
            agrees=bool(
                abs(measured - predicted) <= tolerance
                and (np.sign(predicted) == np.sign(measured) or abs(predicted) <= tolerance)
            ),
        )
    return out


def plot(traces: list[tuple[Setup, Trace]], path: Path, title: str = "") -> Path:
    """Force into the surface and the position rows' error against time, a column per setup;
    ``title`` (the arm, the scenario, the loop) says which run the figure is of."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = sorted({s.label for s, _ in traces})
    fig, axes = plt.subplots(2, len(labels), figsize=(5 * len(labels), 6), squeeze=False)
    for col, label in enumerate(labels):
        for setup, trace in ((s, t) for s, t in traces if s.label == label):
            axes[0, col].plot(trace.t, trace.pressing, label=setup.formulation)
            axes[1, col].plot(trace.t, 1e3 * trace.position_error, label=setup.formulation)
        axes[0, col].axhline(FORCE, color="gray", lw=0.5, ls=":")
        axes[0, col].set(title=label, ylabel="force into the surface (N)")
        axes[1, col].set(xlabel="t (s)", ylabel="position error, position rows (mm)")
        axes[0, col].legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def _box_bottom(surface: str) -> tuple[np.ndarray, float]:
    """Centre and lowest corner's height of a box written by _box (turned about y by its euler)."""
    pos, size, euler = (
        np.array(re.search(rf'{key}="([^"]+)"', surface)[1].split(), dtype=float)
        for key in ("pos", "size", "euler")
    )
    c, s = np.cos(euler[1]), np.sin(euler[1])
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * size
    return pos, float(pos[2] + np.min(-s * corners[:, 0] + c * corners[:, 2]))


def _stage(setup: Setup) -> str:
    """What the picture adds to the scene, visual only (no collisions): a floor below everything
    and, under a table, a pedestal from the floor to the surface."""
    pos, bottom = _box_bottom(setup.surface)
    floor = min(0.0, bottom)
    out = (
        f'    <geom name="floor" type="plane" size="3 3 0.01" pos="0 0 {floor!r}" contype="0" '
        'conaffinity="0" rgba="0.5 0.5 0.47 1"/>\n'
    )
    if bottom > floor + 0.05:
        height = (bottom - floor) / 2
        out += _box("pedestal", (0.1, 0.1, height), (pos[0], pos[1], floor + height), rgba="0.45 0.45 0.5 1")
    return out


def render(arm: Arm, setup: Setup, trace: Trace, path: Path) -> str:
    """A captioned picture of the scene at the end of the run: the contact point (red) and the
    tool's path over the run (yellow); the reason when offscreen rendering fails."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        import mujoco

        condim = 1 if setup.friction == 0 else 3
        world = setup.surface + _stage(setup)
        model = mujoco.MjModel.from_xml_string(mjcf.model_xml(arm, world, TIMESTEP, _pair(condim, 0.0, 1e4)))
        model.vis.headlight.ambient[:] = 0.35
        model.vis.headlight.diffuse[:] = 0.6
        data = mujoco.MjData(model)
        tool = model.site("tool").id
        path_points = []
        for q in trace.q[:: max(1, len(trace.q) // 200)]:
            data.qpos[:] = q
            mujoco.mj_kinematics(model, data)
            path_points.append(data.site_xpos[tool].copy())
        data.qpos[:] = trace.q[-1]
        mujoco.mj_forward(model, data)
        with mujoco.Renderer(model, 480, 640) as renderer:
            camera = mujoco.MjvCamera()
            camera.lookat[:] = data.site_xpos[tool]
            camera.distance, camera.azimuth, camera.elevation = 1.6, 135.0, -25.0
            renderer.update_scene(data, camera)
            scene = renderer.scene
            marks = [(p, 0.004, (1.0, 0.85, 0.1, 1.0)) for p in path_points]
            if data.ncon:
                marks.append((data.contact[0].pos.copy(), 0.02, (0.9, 0.1, 0.1, 1.0)))
            # the arm's base on the floor: a column from the floor to the first moving body
            base, floor = data.xpos[1], model.geom("floor").pos[2]
            if base[2] > floor + 0.01 and scene.ngeom < scene.maxgeom:
                geom = scene.geoms[scene.ngeom]
                grey = np.array((0.35, 0.35, 0.38, 1.0), dtype=np.float32)
                mujoco.mjv_initGeom(
                    geom, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), grey
                )
                mujoco.mjv_connector(
                    geom, mujoco.mjtGeom.mjGEOM_CAPSULE, 0.06, np.array([*base[:2], floor]), base
                )
                scene.ngeom += 1
            for pos, radius, rgba in marks[: scene.maxgeom - scene.ngeom]:
                mujoco.mjv_initGeom(
                    scene.geoms[scene.ngeom],
                    mujoco.mjtGeom.mjGEOM_SPHERE,
                    np.full(3, radius),
                    pos,
                    np.eye(3).ravel(),
                    np.array(rgba, dtype=np.float32),
                )
                scene.ngeom += 1
            pixels = renderer.render()
        fig, ax = plt.subplots(figsize=(6.4, 5.2), dpi=100)
        ax.imshow(pixels)
        ax.axis("off")
        contact = "in contact (red: contact point)" if data.ncon else "not in contact"
        ax.set_title(
            f"{arm.name}, {setup.label}, {setup.formulation}: t = {trace.t[-1]:.2f} s, end of the run\n"
            f"{contact}; yellow: the tool's path",
            fontsize=9,
        )
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
        return str(path.name)
    except Exception as exc:  # rendering needs an OpenGL backend (MUJOCO_GL=osmesa or egl); say why not
        return f"unavailable: {type(exc).__name__}: {exc}".splitlines()[0]


def check_scenario(arm: Arm, scenario: str, typed: str = "ARM") -> None:
    """ScenarioError unless ``scenario`` exists and is written for ``arm``; ``typed`` is the arm
    as the user typed it (with a URDF's --base, --tip, ...), so that the commands the refusal
    suggests for another arm run as printed."""
    if scenario not in SCENARIOS:
        raise ScenarioError(f"unknown scenario {scenario!r}; known: {', '.join(SCENARIOS)}")
    expected = SCENARIOS[scenario][0]
    if arm.name != expected:
        fits = "; ".join(
            f"{', '.join(s for s in SCENARIOS if SCENARIOS[s][0] == name)} for {name}"
            for name in dict.fromkeys(arm for arm, _ in SCENARIOS.values())
        )
        raise ScenarioError(
            f"scenario {scenario!r} is written for {expected}, not {arm.name} (the scenarios fit the "
            f"bundled arms: {fits}); for another arm, `hybridgen stability {typed} --contact NX,NY,NZ,K "
            f"--rate HZ --delay 1` gives the sampled loop's stability against a surface of stiffness K "
            f"and `hybridgen tune {typed} --stiffness K` gains for it"
        )


def run(
    arm: Arm,
    lib: Library,
    scenario: str,
    out: Path,
    duration: float | None = None,
    progress=None,
    remedies: Remedies = Remedies(),
    feed_forward: str = "acceleration",
    loop: Loop = Loop(),
    stiffness: float | None = None,
    kf: float | None = None,
    gains: tuple | None = None,
    gains_record: dict | None = None,
) -> dict:
    """``feed_forward`` (one of FEED_FORWARD): what the controller is given of a moving target:
    "velocity" its velocity as xd_des, "acceleration" also its acceleration as xdd_des, "none"
    nothing (the paper's law, which sees only the pose; the position then lags the target).
    ``loop``: the control rate, delay and the plant's integration. ``stiffness`` (N/m): the
    surface's (None: WALL_STIFFNESS); ``kf``: the wall's (None: 1; KF_PARAMETRIZED scenarios
    only). ``gains``: (kp, kv, kf) arrays replacing every setup's (a --gains file's,
    ``gains_record`` in metrics.json)."""
    check_scenario(arm, scenario)
    loop.check()
    check_periods(scenario, duration, loop)
    if feed_forward not in FEED_FORWARD:
        raise ScenarioError(f"feed_forward must be one of {', '.join(FEED_FORWARD)}, got {feed_forward!r}")
    if scenario not in KF_PARAMETRIZED and kf is not None:
        raise ScenarioError(
            f"kf is a parameter of the {', '.join(KF_PARAMETRIZED)} scenario only; {scenario} is written "
            "for its own (kf = 1 on every row)"
        )
    make = SCENARIOS[scenario][1]
    k = WALL_STIFFNESS if stiffness is None else stiffness
    setups = make(lib, duration, k, 1.0 if kf is None else kf)
    out.mkdir(parents=True, exist_ok=True)
    results, traces = {"scenario": scenario, "arm": arm.name, "loop": loop.as_dict(), "runs": []}, []
    if gains is not None:
        setups = [replace(s, kp=gains[0], kv=gains[1], kf=gains[2]) for s in setups]
        results["gains_file"] = gains_record
    for setup in (replace(s, remedies=remedies, feed_forward=feed_forward, loop=loop) for s in setups):
        bar = None if progress is None else (lambda x, s=setup: progress(f"{s.label} {s.formulation}", x))
        trace = simulate(arm, lib, setup, bar)
        traces.append((setup, trace))
        results["runs"].append({"setup": setup.label, **metrics(setup, trace, lib, arm)})
    title = f"{arm.name}, scenario {scenario}, {loop.rate:g} Hz, delay {loop.delay}"
    results["plot"] = plot(traces, out / "force_position.png", title).name
    results["frame"] = render(arm, traces[-1][0], traces[-1][1], out / "frame.png")
    (out / "metrics.json").write_text(json.dumps(results, indent=2) + "\n")
    return results
