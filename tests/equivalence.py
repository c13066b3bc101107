"""C library against the numpy reference, function by function, at random configurations.

Tolerances (double, unit roundoff 1.1e-16), all normwise (max-abs error over max-abs scale):
- fk, jacobian, inertia: 1e-10 of the result; these are sums of products of sines and
  cosines with well-scaled coefficients, so both sides are accurate to ~10 eps.
- gravity: 1e-10 of sum_i m_i |gravity| |com_i| (the size of the terms that cancel).
- coriolis: 1e-10 of max(|c|, |M| |qd|^2): c is a quadratic form in qd whose
  coefficients are derivatives of M, and its terms cancel where c is small.
- forward_dynamics: 1e-10 of |qdd|, or 1000 eps cond(M) |qdd| where M is worse
  conditioned (a backward-stable solve loses cond(M) eps).
- pose_error: 1e-10 of max(1, |xe|) (1 m / 1 rad pose scale: a difference of poses cancels).
- joint_error and hybrid_step: 1e-10 x cond(A) of the result's scale, A = S J (MIN_NORM)
  or J (ORIGINAL), cond on A's range (the singular values above the rank cutoff).
"""
from __future__ import annotations

import numpy as np

from gen import reference as ref

RTOL = 1e-10


def norm(x) -> float:
    return float(np.max(np.abs(x))) if np.size(x) else 0.0


def check(name, got, want, scale, rtol=RTOL):
    err = norm(np.asarray(got) - np.asarray(want))
    assert np.all(np.isfinite(got)), f"{name}: non-finite output {got}"
    assert err <= rtol * scale, f"{name}: error {err:.3e} > {rtol:.1e} x scale {scale:.3e}\n got {got}\n want {want}"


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


def random_target(arm, lib, rng, sample_q):
    """A desired pose: fk of another configuration, so both position and rotation differ."""
    return lib.fk(sample_q(arm, rng))


def check_configuration(arm, lib, q, qd, rng, sample_q, rtol=RTOL):
    """``rtol`` replaces 1e-10 for a float library (see tests/test_float.py)."""
    rcond = lib.manifest["numerics"]["rank_rtol"]
    eps = lib.manifest["numerics"]["eps"]
    check("fk", lib.fk(q), ref.fk(arm, q), norm(ref.fk(arm, q)), rtol)
    J = ref.jacobian(arm, q)
    check("jacobian", lib.jacobian(q), J, norm(J), rtol)
    M = ref.inertia(arm, q)
    check("inertia", lib.inertia(q), M, norm(M), rtol)
    frames = ref.link_frames(arm, q)
    g_scale = sum(j.mass * norm(arm.gravity) * norm(f[:3, 3]) for j, f in zip(arm.joints, frames[1:]))
    check("gravity", lib.gravity(q), ref.gravity(arm, q), max(g_scale, 1e-300), rtol)
    c = ref.coriolis(arm, q, qd)
    check("coriolis", lib.coriolis(q, qd), c, max(norm(c), norm(M) * norm(qd) ** 2), rtol)
    tau = rng.normal(size=arm.nq) * 10
    qdd = ref.forward_dynamics(arm, q, qd, tau)
    check("forward_dynamics", lib.forward_dynamics(q, qd, tau), qdd, norm(qdd),
          max(rtol, 1000 * eps * np.linalg.cond(M)))
    T_des = random_target(arm, lib, rng, sample_q)
    xe = ref.pose_error(arm, q, T_des)
    check("pose_error", lib.pose_error(q, T_des), xe, max(1.0, norm(xe)), rtol)
    S = random_selection(arm.nt, rng)
    kp, kv = rng.uniform(10, 1000, arm.nq), rng.uniform(1, 100, arm.nq)
    f, f_des, kf = rng.normal(size=arm.nt), rng.normal(size=arm.nt), rng.uniform(0, 2, arm.nt)
    for formulation, A in ((ref.MIN_NORM, S @ J), (ref.ORIGINAL, J)):
        cond = range_cond(A, rcond)
        P = ref.projection_map(arm, q, S, formulation, rcond)
        theta = P @ xe
        check(f"joint_error[{formulation}]", lib.joint_error(q, S, xe, formulation), theta,
              cond * norm(P) * norm(xe), rtol)
        want = ref.hybrid_step(arm, q, qd, T_des, S, f, f_des, kp, kv, kf, formulation, rcond)
        scale = (norm(kp) * norm(P) * (norm(xe) + norm(J) * norm(qd))
                 + norm(J) * norm(f_des + kf * (f_des - f)) + g_scale)
        check(f"hybrid_step[{formulation}]",
              lib.hybrid_step(q, qd, T_des, S, f, f_des, kp, kv, kf, formulation), want, cond * scale, rtol)
