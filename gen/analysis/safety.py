"""`hybridgen safety`: MIN_NORM against DAMPED on trajectories through and near singular
configurations, simulated with the generated library itself.

A 1 kHz controller with a zero-order hold: every 1 ms the library's sampled controller,
``controller_step`` (hybridgen.Controller: hybrid_step's law, its remedies off; S = I, every
task row position-controlled, f = f_des = 0) gives tau, plus ``null_space`` holding the
start posture for a redundant arm (without it the Panda's self-motion drifts freely), ``hold``
replaces it if the step fails, ``saturate`` clamps it to the arm file's effort limits, and the
arm's ``forward_dynamics`` is integrated over the millisecond by 4 RK4 steps. The scenarios:

- ``puma560``: a straight line, orientation held, through a pose 0.01 rad from the wrist
  singularity (q5 = 0, joints 4 and 6 aligned), along the task direction the arm cannot
  move in there: the exact solution turns q4 and q6 by about pi in a fraction of a second.
- ``panda``: the target moves radially outward past the reach of the stretched elbow and
  stays there: the arm ends at the workspace boundary, where J loses rank.

Measured per formulation: peak |tau| (commanded, before saturation), peak |theta_es| (the
joint error of the pose error), largest position and orientation tracking error, the time
with at least one joint clamped, and sigma_min of J over time. The null-space demo runs the
Panda holding a pose from a 0.05 rad/s self-motion, with and without ``null_space``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..arm.armfile import Arm
from ..evidence import reference as ref
from ..kit import contract
from ..library.controller import Controller
from ..library.loader import HybridgenError, Library

PERIOD, SUBSTEPS = 1e-3, 4  # s: the control period, RK4 steps per period
FORMULATIONS = (contract.MIN_NORM.label, contract.DAMPED.label)


@dataclass(frozen=True)
class Scenario:
    """T_des(t): the orientation of fk(q_mid) held, the position moving from fk(q_mid) along a
    straight line at ``speed`` m/s, centred on t = duration / 2 ("weak": along the position part
    of the weakest task direction of J at q_mid, the direction the arm cannot move in there)
    or starting at t = 0 and stopping after ``travel`` m ("radial": outward from the shoulder at
    ``shoulder``). q(0) solves T_des(0) by Newton from q_mid. Joint-space PD gains: each joint
    a critically damped response at ``bandwidth`` rad/s with its own inertia at q_mid,
    kp_i = w^2 M_ii and kv_i = 2 w M_ii (w dt = 0.02 at 1 kHz: the sampled loop is far from
    its stability limit, so what differs is the formulation, not the sampling)."""

    arm: str
    what: str
    q_mid: tuple
    path: str  # "weak" | "radial"
    speed: float  # m/s
    duration: float  # s
    bandwidth: float  # rad/s
    travel: float = 0.0  # m, radial paths
    shoulder: tuple = (0.0, 0.0, 0.0)


SCENARIOS = {
    "puma560": Scenario(
        "puma560",
        "straight line at 0.05 m/s, orientation held, through a pose 0.01 rad from the "
        "wrist singularity (q5 = 0, joints 4 and 6 aligned)",
        (0.3, 0.7, -1.2, 0.4, 0.01, 0.5),
        "weak",
        0.05,
        2.0,
        20.0,
    ),
    "panda": Scenario(
        "panda",
        "target moving radially outward from the ready pose at 0.1 m/s for 0.32 m, "
        "orientation held: 1.5 cm past the reach of the stretched elbow (q4 -> 0)",
        (0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785),
        "radial",
        0.1,
        5.0,
        20.0,
        travel=0.32,
        shoulder=(0.0, 0.0, 0.333),
    ),
}


def direction(lib: Library, scenario: Scenario) -> np.ndarray:
    """Unit direction of the target's motion."""
    q_mid = np.array(scenario.q_mid)
    if scenario.path == "weak":
        u = np.linalg.svd(lib.jacobian(q_mid))[0][:3, -1]
    else:
        u = lib.fk(q_mid)[:3, 3] - np.array(scenario.shoulder)
    return u / np.linalg.norm(u)


def target(lib: Library, scenario: Scenario, t: float) -> np.ndarray:
    T = lib.fk(np.array(scenario.q_mid)).copy()
    if scenario.path == "weak":
        distance = scenario.speed * (t - scenario.duration / 2)
    else:
        distance = min(scenario.speed * t, scenario.travel)
    T[:3, 3] += distance * direction(lib, scenario)
    return T


def ik(lib: Library, T: np.ndarray, q: np.ndarray, iterations: int = 500) -> np.ndarray:
    """Newton on the pose error, lightly damped steps: the start configuration, from a guess."""
    for _ in range(iterations):
        e = lib.pose_error(q, T)
        if np.max(np.abs(e)) < 1e-12:
            return q
        J = lib.jacobian(q)
        q = q + J.T @ np.linalg.solve(J @ J.T + 1e-6 * np.eye(len(e)), e)
    raise RuntimeError("ik did not converge")


def start(lib: Library, scenario: Scenario) -> np.ndarray:
    return ik(lib, target(lib, scenario, 0.0), np.array(scenario.q_mid))


@dataclass
class Run:
    t: np.ndarray
    q: np.ndarray
    tau_peak: np.ndarray  # max |tau| over joints, commanded, per period
    theta_peak: np.ndarray  # max |theta_es| per period
    position_error: np.ndarray  # m
    orientation_error: np.ndarray  # rad
    clamped: np.ndarray  # joints clamped per period
    sigma_min: np.ndarray
    held: int = 0  # periods where controller_step failed and hold was commanded
    stopped: str = ""
    extra: dict = field(default_factory=dict)


def gains(lib: Library, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    inertia = np.diag(lib.inertia(np.array(scenario.q_mid)))
    w = scenario.bandwidth
    return w * w * inertia, 2 * w * inertia


def simulate(arm: Arm, lib: Library, scenario: Scenario, formulation: str, kp, kv) -> Run:
    n = arm.nq
    S, zeros = np.eye(arm.nt), np.zeros(arm.nt)
    q, qd = start(lib, scenario), np.zeros(n)
    q_rest, redundant = q, arm.nq > arm.nt
    rows: list[tuple] = []
    held, stopped, steps = 0, "", int(round(scenario.duration / PERIOD))
    controller = Controller(lib, S=S, kp=kp, kv=kv, kf=zeros, formulation=formulation, period=PERIOD)
    qs = [q]
    for i in range(steps):
        T_des = target(lib, scenario, i * PERIOD)
        try:
            tau = controller.step(q, qd, T_des, zeros, zeros)
            if redundant:  # hold the start posture in the null space, with the same gains
                tau = tau + lib.null_space(q, qd, q_rest, kp, kv)
        except HybridgenError:
            tau = lib.hold(q, qd, kv)
            held += 1  # the controller is unseeded by the error: nothing to reset
        applied, clamped = lib.saturate(tau)
        xe = lib.pose_error(q, T_des)
        theta = lib.joint_error(q, S, xe, formulation)
        sigma = np.linalg.svd(lib.jacobian(q), compute_uv=False)[-1]
        rows.append(
            (
                np.max(np.abs(tau)),
                np.max(np.abs(theta)),
                np.linalg.norm(xe[:3]),
                np.linalg.norm(xe[3:]),
                clamped,
                sigma,
            )
        )
        try:
            q, qd = _advance(lib, q, qd, applied)
        except HybridgenError as exc:
            stopped = f"t = {i * PERIOD:.3f} s: {exc}"
            break
        qs.append(q)
    cols = [np.array(c) for c in zip(*rows)]
    return Run(PERIOD * np.arange(len(rows)), np.array(qs), *cols, held=held, stopped=stopped)


def _advance(lib: Library, q, qd, tau):
    """One control period of the arm under the held torque tau, by RK4 substeps."""
    h = PERIOD / SUBSTEPS
    n = len(q)
    x = np.concatenate([q, qd])

    def rate(x):
        return np.concatenate([x[n:], lib.forward_dynamics(x[:n], x[n:], tau)])

    for _ in range(SUBSTEPS):
        k1 = rate(x)
        k2 = rate(x + h / 2 * k1)
        k3 = rate(x + h / 2 * k2)
        k4 = rate(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if not np.all(np.isfinite(x)):
        raise HybridgenError("forward_dynamics", -2, "ERR_NONFINITE", "the simulated state overflowed")
    return x[:n], x[n:]


def summary(arm: Arm, run: Run) -> dict:
    return {
        "peak_tau": float(np.max(run.tau_peak)),
        "peak_theta_es": float(np.max(run.theta_peak)),
        "max_position_error_mm": 1e3 * float(np.max(run.position_error)),
        "max_orientation_error_deg": float(np.rad2deg(np.max(run.orientation_error))),
        "final_position_error_mm": 1e3 * float(run.position_error[-1]),
        "saturated_s": float(np.sum(run.clamped > 0) * PERIOD),
        "has_effort_limits": any(j.effort is not None for j in arm.joints),
        "min_sigma": float(np.min(run.sigma_min)),
        "held_periods": run.held,
        "stopped": run.stopped,
    }


def self_motion(
    arm: Arm, lib: Library, kp=None, kv=None, kn: float = 10.0, speed: float = 0.05, duration: float = 2.0
) -> dict:
    """The Panda holds a pose (MIN_NORM, S = I, gains kp, kv; None: the scenario's) from a
    self-motion of ``speed`` rad/s: the null-space speed |N qd| after ``duration`` s without and
    with null_space (kr = 0, kn)."""
    if kp is None:
        kp, kv = gains(lib, SCENARIOS["panda"])
    q0 = np.array(SCENARIOS["panda"].q_mid)
    T_des = lib.fk(q0)
    S, zeros = np.eye(arm.nt), np.zeros(arm.nt)
    U, s, Vt = np.linalg.svd(lib.jacobian(q0))
    out = {}
    for label, gain in (("without", 0.0), ("with", kn)):
        q, qd = q0, speed * Vt[-1]
        controller = Controller(
            lib, S=S, kp=kp, kv=kv, kf=zeros, formulation=contract.MIN_NORM.label, period=PERIOD
        )
        for _ in range(int(round(duration / PERIOD))):
            tau = controller.step(q, qd, T_des, zeros, zeros)
            tau = tau + lib.null_space(q, qd, q, np.zeros(arm.nq), np.full(arm.nq, gain))
            q, qd = _advance(lib, q, qd, lib.saturate(tau)[0])
        J = ref.jacobian(arm, q)
        N = np.eye(arm.nq) - np.linalg.pinv(J) @ J
        out[label] = float(np.linalg.norm(N @ qd))
    return {"initial": speed, "kn": kn, "duration": duration, **out}


def run(arm: Arm, lib: Library, kp=None, kv=None, source: str | None = None) -> dict:
    """Both formulations on the arm's scenario with the scenario's inertia-scaled gains, or the
    ``kp``, ``kv`` given (``source``: where they come from, for the report)."""
    scenario = SCENARIOS[arm.name]
    if kp is None:
        kp, kv = gains(lib, scenario)
    runs = {f: simulate(arm, lib, scenario, f, kp, kv) for f in FORMULATIONS}
    result = {
        "arm": arm.name,
        "scenario": scenario.what,
        "damping": lib.manifest["damping"],
        "kp": [float(v) for v in kp],
        "kv": [float(v) for v in kv],
        "gains": source or f"the scenario's: {scenario.bandwidth} rad/s per joint",
        "bandwidth": scenario.bandwidth,
        "duration": scenario.duration,
        "summary": {f: summary(arm, r) for f, r in runs.items()},
        "runs": runs,
    }
    if arm.nq > arm.nt:
        result["self_motion"] = self_motion(arm, lib, kp, kv)
    return result


def table(result: dict) -> str:
    limited = result["summary"]["min_norm"]["has_effort_limits"]
    lines = [
        "| formulation | peak abs(tau) (N m) | peak abs(theta_es) (rad) | max position error (mm) | "
        "max orientation error (deg) | final position error (mm) | time in saturation (s) | smallest sigma "
        "of J |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f, s in result["summary"].items():
        saturation = f"{s['saturated_s']:.3f}" if limited else "n/a (no effort limits)"
        lines.append(
            f"| {f} | {s['peak_tau']:.4g} | {s['peak_theta_es']:.4g} | {s['max_position_error_mm']:.3g} | "
            f"{s['max_orientation_error_deg']:.3g} | {s['final_position_error_mm']:.3g} | {saturation} | "
            f"{s['min_sigma']:.3g} |" + (f" stopped: {s['stopped']}" if s["stopped"] else "")
        )
    return "\n".join(lines)


def report(result: dict) -> str:
    d = result["damping"]
    kp, kv = (", ".join(f"{g:.3g}" for g in result[k]) for k in ("kp", "kv"))
    text = (
        f"# Safety near singularities: {result['arm']}\n\n{result['scenario']}; S = I, kp = [{kp}], "
        f"kv = [{kv}] ({result['gains']}), {result['duration']} s at 1 kHz, "
        f"DAMPED with lambda_max = "
        f"{d['lambda_max']}, threshold = {d['threshold']}.\n\n" + table(result) + "\n"
    )
    if "self_motion" in result:
        m = result["self_motion"]
        text += (
            f"\nSelf-motion: holding a pose from a {m['initial']} rad/s null-space velocity, |N qd| after "
            f"{m['duration']} s is {m['without']:.3g} rad/s without null_space and {m['with']:.3g} rad/s "
            "with "
            f"null_space (kr = 0, kn = {m['kn']}).\n"
        )
    return text


def figure(result: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 4, figsize=(16, 3.6))
    for f, style in zip(FORMULATIONS, ("-", "--")):
        r = result["runs"][f]
        axes[0].semilogy(r.t, r.tau_peak, style, label=f)
        axes[1].semilogy(r.t, r.theta_peak, style, label=f)
        axes[2].plot(r.t, 1e3 * r.position_error, style, label=f"{f}, position (mm)")
        axes[2].plot(r.t, np.rad2deg(r.orientation_error), style, alpha=0.6, label=f"{f}, orientation (deg)")
        axes[3].semilogy(r.t, r.sigma_min, style, label=f)
    axes[3].axhline(result["damping"]["threshold"], color="gray", lw=0.5, label="damping threshold")
    for ax, title in zip(
        axes,
        (
            "peak |tau| commanded (N m)",
            "peak |theta_es| (rad)",
            "tracking error",
            "smallest singular value of J",
        ),
    ):
        ax.set(xlabel="t (s)", title=title)
        ax.legend(fontsize=7)
    fig.suptitle(f"{result['arm']}: {result['scenario']}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
