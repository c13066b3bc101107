"""Reference (numpy, scipy) for the sampled-data loop in contact: ``poles_sampled`` built
another way, for the tests. scipy is imported when called (a test extra).

The same loop as the C runtime (templates/runtime/sampled.c; the header's "Sampled"): the plant
linearized at q_eq, M dq'' = dtau - (G + J^T Ke J) dq with G = d(g + J^T f_des)/dq, under a
zero-order hold of tau; the controller's law (hybrid_step's, with the remedies) sampled at kT (force filter
fh_k = a fh_(k-1) + (1 - a) f_k, integral z_(k+1) = z_k + T ki.(F (f_des - fh_k)) after tau,
damping kd on F J qd), delay 0 or 1. Built differently from the C: G by central differences of
the reference gravity and Jacobian; the plant's input is the full torque (NQ), discretized by
scipy's expm; the controller is a discrete state-space (A_c, B_c, C_c, D_c) over the law's own
variables (fh in all NT rows, F z in a basis of range(F diag(ki) F) from numpy's SVD), interconnected with the
plant; the structural subspaces the definition removes after discretizing (unread filter
states, held torques the reduced plant does not see) are split off by an orthonormal
complement; the uncontrolled subspace's poles from the closed form 1, cos(sqrt(lambda_i) T).
"""

from __future__ import annotations

import numpy as np

from ..arm.armfile import Arm
from ..kit import contract
from . import reference as ref


def held_stiffness(arm: Arm, q, f_des, h: float = 1e-6) -> np.ndarray:
    """G = d(g(q) + J(q)^T f_des)/dq by central differences (truncation O(h^2 |g'''|), roundoff
    O(eps |g| / h): ~1e-10 relative at h = 1e-6 for the bundled arms)."""

    def torque(x):
        return ref.gravity(arm, x) + ref.jacobian(arm, x).T @ f_des

    q = np.asarray(q, float)
    columns = []
    for j in range(arm.nq):
        e = np.zeros(arm.nq)
        e[j] = h
        columns.append((torque(q + e) - torque(q - e)) / (2 * h))
    return np.array(columns).T


def _value(formulation) -> int:
    """The reference's formulation argument (the C value) from a label ("min_norm") or a value."""
    return contract.formulation(formulation).value if isinstance(formulation, str) else int(formulation)


def _null_space(A: np.ndarray, rcond: float, scale: float = 0.0) -> np.ndarray:
    """Orthonormal basis of the null space of A (columns), singular values <= rcond scale as zero
    (scale 0: the largest singular value)."""
    _, s, vt = np.linalg.svd(A)
    cut = rcond * (scale if scale > 0 else (s[0] if s.size else 0.0))
    rank = int(np.sum(s > cut)) if s.size and s[0] > 0 else 0
    return vt[rank:].T


def _range(A: np.ndarray, rcond: float, scale: float) -> np.ndarray:
    """Orthonormal basis of the range of A: left singular vectors with s > rcond scale."""
    u, s, _ = np.linalg.svd(A)
    return u[:, s > rcond * scale] if scale > 0 else u[:, :0]


def sampled_loop(
    arm: Arm,
    q,
    S,
    kp,
    kv,
    kf,
    Ke,
    formulation: str,
    period: float,
    delay: int,
    rcond: float,
    kd=None,
    ki=None,
    tau_f: float = 0.0,
    f_des=None,
) -> dict:
    """The sampled loop's matrix and poles: ``loop`` (the discrete closed loop, structural parts
    removed), ``poles`` (its eigenvalues), ``structural`` (the others), ``radius``, and ``full``,
    the same loop in joint coordinates with nothing removed (for the structure checks)."""
    import scipy.linalg as sl

    nq, nt, T = arm.nq, arm.nt, float(period)
    kd = np.zeros(nt) if kd is None else np.asarray(kd, float)
    ki = np.zeros(nt) if ki is None else np.asarray(ki, float)
    f_des = np.zeros(nt) if f_des is None else np.asarray(f_des, float)
    S, Ke, kp, kv, kf = (np.asarray(x, float) for x in (S, Ke, kp, kv, kf))
    M, J = ref.inertia(arm, q), ref.jacobian(arm, q)
    Tm = ref.selected_map(arm, q, S, _value(formulation), rcond)
    G = held_stiffness(arm, q, f_des)
    F = np.eye(nt) - S
    Minv = np.linalg.inv(M)

    # The uncontrolled subspace: the null space of [T; Ke J; diag(kd) F J], each block scaled
    # to max-abs 1 (the scales change only the rank decision, not the subspaces).
    # diag(kd) F J has its own scale, max|kd| max|J| (an F that is numerically 0 stays 0).
    blocks = [B / (np.max(np.abs(B)) or 1.0) for B in (Tm, Ke @ J)]
    blocks.append(np.diag(kd) @ F @ J / ((np.max(kd) * np.max(np.abs(J))) or 1.0))
    Vn = _null_space(np.vstack(blocks), rcond)
    Vc = sl.null_space(Vn.T) if Vn.shape[1] else np.eye(nq)  # orthonormal complement
    r, nu = Vc.shape[1], Vn.shape[1]

    # The continuous plant on the controlled coordinates a = Vc^T dq, input the joint torque.
    Ar = np.block([[np.zeros((r, r)), np.eye(r)], [-Vc.T @ Minv @ (G + J.T @ Ke @ J) @ Vc, np.zeros((r, r))]])
    Br = np.vstack([np.zeros((r, nq)), Vc.T @ Minv])
    E = sl.expm(T * np.block([[Ar, Br], [np.zeros((nq, 2 * r + nq))]]))
    Phi, Gamma = E[: 2 * r, : 2 * r], E[: 2 * r, 2 * r :]

    # The controller: input y = [a; a'] (dq = Vc a), state [fh_(k-1) (filter); zeta (integral)].
    filtered, integral = tau_f > 0, bool(np.any(ki != 0))
    a = float(np.exp(-T / tau_f)) if filtered else 0.0
    Uz = _range(F @ np.diag(ki) @ F, rcond, np.max(ki)) if integral else np.zeros((nt, 0))
    nf, pz = (nt if filtered else 0), Uz.shape[1]
    sense = np.hstack([Ke @ J @ Vc, np.zeros((nt, r))])  # f_k - f_des = Ke J dq_k
    # fh_k = Hs [fh_(k-1); zeta] + Hy y
    Hs = np.hstack([a * np.eye(nt)[:, :nf], np.zeros((nt, pz))])
    Hy = (1 - a) * sense if filtered else sense
    position = np.hstack(
        [(G - np.diag(kp) @ Tm) @ Vc, -(np.diag(kv) @ Tm + J.T @ F @ np.diag(kd) @ F @ J) @ Vc]
    )
    force = -J.T @ F @ np.diag(kf)  # on fh_k
    Cc = force @ Hs + np.hstack([np.zeros((nq, nf)), J.T @ Uz])
    Dc = position + force @ Hy
    Ac = np.vstack([Hs[:nf], np.hstack([np.zeros((pz, nf)), np.eye(pz)]) - T * Uz.T @ np.diag(ki) @ F @ Hs])
    Bc = np.vstack([Hy[:nf], -T * Uz.T @ np.diag(ki) @ F @ Hy])
    nc = nf + pz
    if delay == 0:
        loop = np.block([[Phi + Gamma @ Dc, Gamma @ Cc], [Bc, Ac]])
    else:
        loop = np.block(
            [
                [Phi, np.zeros((2 * r, nc)), Gamma],
                [Bc, Ac, np.zeros((nc, nq))],
                [Dc, Cc, np.zeros((nq, nq))],
            ]
        )

    # Structural, unobservable (so invariant) subspaces: the filter states no row of
    # [F diag(kf); Uz^T diag(ki) F] reads (pole a), the held torques in range(M Vn) (pole 0).
    n = loop.shape[0]
    removed = []
    if filtered:
        read = np.vstack([F @ np.diag(kf), Uz.T @ np.diag(ki) @ F])
        unread = _null_space(read, rcond, max(np.max(np.abs(kf)), np.max(ki)))
        removed.append(
            np.vstack(
                [np.zeros((2 * r, unread.shape[1])), unread, np.zeros((n - 2 * r - nt, unread.shape[1]))]
            )
        )
    if delay and nu:
        unseen = sl.orth(M @ Vn)
        removed.append(np.vstack([np.zeros((n - nq, nu)), unseen]))
    Qs = np.hstack(removed) if removed else np.zeros((n, 0))
    Qc = sl.null_space(Qs.T) if Qs.shape[1] else np.eye(n)
    reduced = Qc.T @ loop @ Qc
    poles = np.linalg.eigvals(reduced) if reduced.size else np.zeros(0, complex)

    # The uncontrolled subspace: b'' = -Gu (b - b_k), poles 1 and cos(sqrt(lambda(Gu)) T).
    Gu = Vn.T @ Minv @ G @ Vn
    lam = np.linalg.eigvals(Gu).astype(complex)
    structural = [np.ones(nu), np.cos(np.sqrt(lam) * T)]
    structural.append(np.zeros(nu if delay else 0))
    structural.append(np.full(Qs.shape[1] - (nu if delay else 0), a))
    structural.append(np.ones(nt - pz if integral else 0))
    return {
        "loop": reduced,
        "poles": poles,
        "structural": np.concatenate(structural).astype(complex),
        "radius": float(np.max(np.abs(poles))) if poles.size else 0.0,
        "rank": r,
        "full": full_loop(arm, q, S, kp, kv, kf, Ke, formulation, T, delay, rcond, kd, ki, tau_f, f_des),
    }


def full_loop(
    arm: Arm, q, S, kp, kv, kf, Ke, formulation, T, delay, rcond, kd, ki, tau_f, f_des
) -> np.ndarray:
    """The sampled loop in joint coordinates, nothing removed: state [dq; dqd; fh_(k-1) (NT, filter);
    z (NT, integral); tau_(k-1) (NQ, delay 1)]. Its eigenvalues are the C's poles and structural
    poles together when G V_n = 0 (else held gravity couples V_n into the rest)."""
    import scipy.linalg as sl

    nq, nt = arm.nq, arm.nt
    M, J = ref.inertia(arm, q), ref.jacobian(arm, q)
    Tm = ref.selected_map(arm, q, S, _value(formulation), rcond)
    G = held_stiffness(arm, q, f_des)
    F = np.eye(nt) - S
    A = np.block(
        [[np.zeros((nq, nq)), np.eye(nq)], [-np.linalg.solve(M, G + J.T @ Ke @ J), np.zeros((nq, nq))]]
    )
    B = np.vstack([np.zeros((nq, nq)), np.linalg.inv(M)])
    E = sl.expm(T * np.block([[A, B], [np.zeros((nq, 3 * nq))]]))
    Phi, Gamma = E[: 2 * nq, : 2 * nq], E[: 2 * nq, 2 * nq :]
    filtered, integral = tau_f > 0, bool(np.any(ki != 0))
    a = float(np.exp(-T / tau_f)) if filtered else 0.0
    nf, nz = (nt if filtered else 0), (nt if integral else 0)
    sense = np.hstack([Ke @ J, np.zeros((nt, nq))])
    Hs = np.hstack([a * np.eye(nt)[:, :nf], np.zeros((nt, nz))])
    Hy = (1 - a) * sense if filtered else sense
    position = np.hstack([G - np.diag(kp) @ Tm, -(np.diag(kv) @ Tm + J.T @ F @ np.diag(kd) @ F @ J)])
    force = -J.T @ F @ np.diag(kf)
    Cc = force @ Hs + np.hstack([np.zeros((nq, nf)), (J.T @ F)[:, :nz]])
    Dc = position + force @ Hy
    Ac = np.vstack([Hs[:nf], np.hstack([np.zeros((nz, nf)), np.eye(nz)]) - T * (np.diag(ki) @ F @ Hs)[:nz]])
    Bc = np.vstack([Hy[:nf], -T * (np.diag(ki) @ F @ Hy)[:nz]])
    nc = nf + nz
    if delay == 0:
        return np.block([[Phi + Gamma @ Dc, Gamma @ Cc], [Bc, Ac]])
    return np.block(
        [
            [Phi, np.zeros((2 * nq, nc)), Gamma],
            [Bc, Ac, np.zeros((nc, nq))],
            [Dc, Cc, np.zeros((nq, nq))],
        ]
    )
