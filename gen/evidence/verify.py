"""A generated library (or its recorded outputs on a target) against the numpy reference.

One *case* is a set of inputs (configuration, velocities, torques, target pose, S, gains,
forces); :data:`CALLS` is the fixed list of library calls made for it, in order, so that a
program on a microcontroller can make the same calls and print their results, and
:func:`check_case` can compare either with :mod:`hybridgen.evidence.reference`.

Tolerances, all normwise (max-abs error over a max-abs scale), with ``rtol`` 1e-10 for
double (about 5e5 unit roundoffs) and 1000 float eps for float:
- fk, jacobian, inertia: ``rtol`` of the result (sums of products of sines and cosines with
  well-scaled coefficients).
- gravity: ``rtol`` of sum_i m_i |gravity| |com_i| (the size of the terms that cancel).
- coriolis: ``rtol`` of max(|c|, |M| |qd|^2): c is a quadratic form in qd whose coefficients
  are derivatives of M, and its terms cancel where c is small.
- forward_dynamics: ``rtol`` of |qdd|, or 1000 eps cond(M) |qdd| where M is worse
  conditioned (a backward-stable solve loses cond(M) eps).
- pose_error: ``rtol`` of max(1, |xe|) (1 m / 1 rad pose scale: a difference of poses cancels).
- joint_error, hybrid_step, sufficient_condition: ``rtol`` x cond(A) of the result's scale,
  A = S J (MIN_NORM) or J (ORIGINAL), cond on A's range (singular values above the cutoff).
- closed_loop: ``rtol`` x cond(M) cond(A) of |A_19| (M^-1 K T composes both).
- DAMPED: as MIN_NORM, with cond(A) replaced by min(cond(S J), |S J| / lambda) where lambda > 0
  (the damped map's sensitivity is bounded by 1 / lambda instead of 1 / sigma_min).
- hold: ``rtol`` of the gravity scale plus |kv| |qd|.
- null_space: ``rtol`` x cond(J) (on its range) of |kr (q_rest - q) - kn qd|.
- closed_loop: ``rtol`` x cond(M) cond(A) of |A_19| (M^-1 K T composes both); closed_loop_contact
  the same of its |A| (the contact stiffness J^T W Ke J adds only products of well-scaled terms).
"""

from __future__ import annotations

import numpy as np

from ..kit import contract
from . import reference as ref

ORIGINAL, MIN_NORM, DAMPED = ref.ORIGINAL, ref.MIN_NORM, ref.DAMPED
LABELS = {f.value: f.label for f in contract.FORMULATIONS}

# (function, input names from the case, formulation or None), in the order they are made.
CALLS = [
    ("fk", ("q",), None),
    ("jacobian", ("q",), None),
    ("inertia", ("q",), None),
    ("gravity", ("q",), None),
    ("coriolis", ("q", "qd"), None),
    ("forward_dynamics", ("q", "qd", "tau"), None),
    ("pose_error", ("q", "T_des"), None),
    *[
        (name, args, f)
        for f in (MIN_NORM, ORIGINAL, DAMPED)
        for name, args in (
            ("joint_error", ("q", "S", "xe")),
            ("hybrid_step", ("q", "qd", "T_des", "S", "f", "f_des", "kp", "kv", "kf")),
            ("closed_loop", ("q", "S", "kp", "kv")),
            ("sufficient_condition", ("q", "S")),
        )
    ],
    ("hold", ("q", "qd", "kv"), None),
    ("null_space", ("q", "qd", "q_rest", "kr", "kn"), None),
    *[("closed_loop_contact", ("q", "S", "kp", "kv", "kf", "Ke"), f) for f in (MIN_NORM, ORIGINAL, DAMPED)],
]


class Mismatch(AssertionError):
    """A result differs from the reference by more than its tolerance."""


def norm(x) -> float:
    return float(np.max(np.abs(x))) if np.size(x) else 0.0


def check(name, got, want, scale, rtol):
    got = np.asarray(got, dtype=float)
    err = norm(got - np.asarray(want))
    if not np.all(np.isfinite(got)):
        raise Mismatch(f"{name}: non-finite output {got}")
    if not err <= rtol * scale:
        raise Mismatch(f"{name}: error {err:.3e} > {rtol:.1e} x scale {scale:.3e}\n got {got}\n want {want}")
    return err / (rtol * scale) if scale > 0 else 0.0


def range_cond(A, rcond) -> float:
    s = np.linalg.svd(A, compute_uv=False)
    kept = s[s > rcond * s[0]] if s.size and s[0] > 0 else s[:0]
    return float(kept[0] / kept[-1]) if kept.size else 1.0


def random_selection(nt: int, rng) -> np.ndarray:
    """A 0/1 diagonal half of the time, else R^T diag(s) R with a random orthogonal R."""
    s = np.diag(rng.integers(0, 2, nt).astype(float))
    if rng.random() < 0.5:
        return s
    R, _ = np.linalg.qr(rng.normal(size=(nt, nt)))
    return R.T @ s @ R


def sample_q(arm, rng, n: int | None = None) -> np.ndarray:
    """Uniform within the joint limits (unlimited joints: [-pi, pi] rad or [-0.5, 0.5] m);
    one configuration, or ``n`` of them as rows."""
    lo = [j.limits[0] if j.limits else (-np.pi if j.revolute else -0.5) for j in arm.joints]
    hi = [j.limits[1] if j.limits else (np.pi if j.revolute else 0.5) for j in arm.joints]
    return rng.uniform(lo, hi, size=None if n is None else (n, arm.nq))


def random_case(arm, rng, dtype=np.float64) -> dict:
    """Inputs for one case, rounded to ``dtype`` (the reference then sees what the library sees)."""

    def r(x):
        return np.asarray(x, dtype=dtype).astype(float)

    q = r(sample_q(arm, rng))
    case = {
        "q": q,
        "qd": r(rng.normal(size=arm.nq)),
        "tau": r(10 * rng.normal(size=arm.nq)),
        "T_des": r(ref.fk(arm, sample_q(arm, rng))),
        "S": r(random_selection(arm.nt, rng)),
        "kp": r(rng.uniform(10, 1000, arm.nq)),
        "kv": r(rng.uniform(1, 100, arm.nq)),
        "f": r(rng.normal(size=arm.nt)),
        "f_des": r(rng.normal(size=arm.nt)),
        "kf": r(rng.uniform(0, 2, arm.nt)),
        "q_rest": r(sample_q(arm, rng)),
        "kr": r(rng.uniform(1, 100, arm.nq)),
        "kn": r(rng.uniform(0.1, 10, arm.nq)),
    }
    case["xe"] = r(ref.pose_error(arm, q, case["T_des"]))
    case["Ke"] = r(random_stiffness(arm.nt, rng))
    case["kd"] = r(rng.uniform(0, 50, arm.nt))  # the sampled loop's remedies
    case["ki"] = r(rng.uniform(0, 10, arm.nt))
    return case


def random_stiffness(nt: int, rng, largest: float = 1e4) -> np.ndarray:
    """A symmetric positive semidefinite environment stiffness R diag(k) R^T, k in [0, largest]
    (N/m; N m/rad in orientation rows), one eigenvalue zero a third of the time (a surface)."""
    k = rng.uniform(0, largest, nt)
    if rng.random() < 1 / 3:
        k[rng.integers(nt)] = 0
    R, _ = np.linalg.qr(rng.normal(size=(nt, nt)))
    return R @ np.diag(k) @ R.T


def check_case(arm, lib, case: dict, rtol: float, numerics: dict) -> dict[str, float]:
    """Make every call of :data:`CALLS` on ``lib`` and compare; returns the worst error / tolerance
    ratio per function (each <= 1). Raises :class:`Mismatch` on the first failure."""
    rcond, eps = numerics["rank_rtol"], numerics["eps"]
    q, qd, S, kp, kv = case["q"], case["qd"], case["S"], case["kp"], case["kv"]
    J, M = ref.jacobian(arm, q), ref.inertia(arm, q)
    frames = ref.link_frames(arm, q)
    g_scale = max(
        sum(j.mass * norm(arm.gravity) * norm(f[:3, 3]) for j, f in zip(arm.joints, frames[1:])), 1e-300
    )
    worst: dict[str, float] = {}

    def record(name, ratio):
        worst[name] = max(worst.get(name, 0.0), ratio)

    for name, args, formulation in CALLS:
        inputs = [case[a] for a in args] + ([formulation] if formulation is not None else [])
        got = getattr(lib, name)(*inputs)
        label = name if formulation is None else f"{name}[{LABELS[formulation]}]"
        cond = map_cond(arm, q, S, J, formulation, rcond) if formulation is not None else 1.0
        P = ref.projection_map(arm, q, S, formulation, rcond) if formulation is not None else None
        if name == "fk":
            want = ref.fk(arm, q)
            record(name, check(label, got, want, norm(want), rtol))
        elif name == "jacobian":
            record(name, check(label, got, J, norm(J), rtol))
        elif name == "inertia":
            record(name, check(label, got, M, norm(M), rtol))
        elif name == "gravity":
            record(name, check(label, got, ref.gravity(arm, q), g_scale, rtol))
        elif name == "coriolis":
            c = ref.coriolis(arm, q, qd)
            record(name, check(label, got, c, max(norm(c), norm(M) * norm(qd) ** 2), rtol))
        elif name == "forward_dynamics":
            qdd = ref.forward_dynamics(arm, q, qd, case["tau"])
            record(name, check(label, got, qdd, norm(qdd), max(rtol, 1000 * eps * np.linalg.cond(M))))
        elif name == "pose_error":
            xe = ref.pose_error(arm, q, case["T_des"])
            record(name, check(label, got, xe, max(1.0, norm(xe)), rtol))
        elif name == "joint_error":
            record(label, check(label, got, P @ case["xe"], cond * norm(P) * norm(case["xe"]), rtol))
        elif name == "hybrid_step":
            want = ref.hybrid_step(
                arm, q, qd, case["T_des"], S, case["f"], case["f_des"], kp, kv, case["kf"], formulation, rcond
            )
            xe = ref.pose_error(arm, q, case["T_des"])
            fs = case["f_des"] + case["kf"] * (case["f_des"] - case["f"])
            scale = norm(kp) * norm(P) * (norm(xe) + norm(J) * norm(qd)) + norm(J) * norm(fs) + g_scale
            record(label, check(label, got, want, cond * scale, rtol))
        elif name == "closed_loop":
            want = ref.closed_loop(arm, q, S, kp, kv, formulation, rcond)
            record(label, check(label, got, want, np.linalg.cond(M) * cond * norm(want), rtol))
        elif name == "closed_loop_contact":
            want = ref.closed_loop_contact(arm, q, S, kp, kv, case["kf"], case["Ke"], formulation, rcond)
            record(label, check(label, got, want, np.linalg.cond(M) * cond * norm(want), rtol))
        elif name == "sufficient_condition":
            T = ref.selected_map(arm, q, S, formulation, rcond)
            want = ref.sufficient_bounds(arm, q, S, formulation, rcond)
            record(label, check(label, got, want, cond * max(1.0, norm(T)), rtol))
        elif name == "hold":
            want = ref.hold(arm, q, qd, kv)
            record(name, check(label, got, want, g_scale + norm(kv) * norm(qd), rtol))
        elif name == "null_space":
            z = case["kr"] * (case["q_rest"] - q) - case["kn"] * qd
            want = ref.null_space(arm, q, qd, case["q_rest"], case["kr"], case["kn"], rcond)
            record(name, check(label, got, want, range_cond(J, rcond) * norm(z), rtol))
    return worst


def map_cond(arm, q, S, J, formulation, rcond) -> float:
    """The condition number that scales the tolerance of a formulation's map: of A = S J
    (MIN_NORM) or J (ORIGINAL) on its range; for DAMPED with lambda > 0, |B| / lambda, the
    largest relative change of sigma / (sigma^2 + lambda^2) per relative change of B
    (sigma / (sigma^2 + lambda^2) <= 1 / (2 lambda)), capped by that of S J."""
    if formulation == ORIGINAL:
        return range_cond(J, rcond)
    cond = range_cond(S @ J, rcond)
    if formulation == DAMPED:
        _, lam = ref.damping(arm, q, S)
        if lam > 0:
            cond = min(cond, max(1.0, norm(S @ J) / lam))
    return cond
