"""Departures from the paper's law in the force-controlled rows (issue 14, item 5), all off by
default: with every option at 0 the controller is exactly the library's ``hybrid_step``.

They are what engineers add where the paper's law cannot hold a force (the minimum-norm
formulation's wall mode is undamped at theta2 = +-90 deg, the original's grows): with
F = I - S, the projector on the force-controlled rows,

- force-direction damping ``damping`` = kd (N s/m; N m s/rad in moment rows):
  tau += -kd J^T F J qd. The paper's damping is Kv T, which is zero in those directions.
- force-error integral ``integral`` = ki (1/s): tau += ki J^T F z, dz/dt = F (f_des - f_law).
- first-order force filter ``filter_s`` = tau_f (s): the law is given f_law, with
  tau_f d(f_law)/dt = f - f_law, instead of the measured f.

They run outside the generated library, around its unchanged ``hybrid_step`` (z and f_law are
stepped by forward Euler at the control rate), and their linearization augments the library's
``closed_loop_contact`` with the states z (in the range of F) and f_law.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..library.loader import Library


@dataclass(frozen=True)
class Remedies:
    damping: float = 0.0
    integral: float = 0.0
    filter_s: float = 0.0

    def any(self) -> bool:
        return self != Remedies()

    def as_dict(self) -> dict:
        return asdict(self)


def force_basis(S: np.ndarray) -> np.ndarray:
    """Orthonormal basis N (NT x m) of the range of I - S (m = rank), so F = N N^T."""
    values, vectors = np.linalg.eigh(np.eye(len(S)) - S)
    return vectors[:, values > 0.5]


class Controller:
    """hybrid_step with the remedies, called once per control period ``dt``."""

    def __init__(self, lib: Library, S, f_des, kp, kv, kf, formulation: str, remedies: Remedies, dt: float):
        self.lib, self.S, self.f_des, self.kp, self.kv, self.kf = lib, S, f_des, kp, kv, kf
        self.formulation, self.remedies, self.dt = formulation, remedies, dt
        self.N = force_basis(S)
        self.zeta = np.zeros(self.N.shape[1])  # z = N zeta
        self.f_law = None

    def torque(self, q, qd, T_des, f) -> np.ndarray:
        r = self.remedies
        if r.filter_s > 0 and self.f_law is None:
            self.f_law = np.array(f, dtype=float)
        f_law = self.f_law if r.filter_s > 0 else f
        tau = self.lib.hybrid_step(
            q, qd, T_des, self.S, f_law, self.f_des, self.kp, self.kv, self.kf, self.formulation
        )
        if r.damping or r.integral:
            JN = self.lib.jacobian(q).T @ self.N  # J^T N: F = N N^T
            tau = tau + JN @ (r.integral * self.zeta - r.damping * (JN.T @ qd))
        self.zeta = self.zeta + self.dt * (self.N.T @ (self.f_des - f_law))
        if r.filter_s > 0:
            self.f_law = self.f_law + self.dt / r.filter_s * (f - self.f_law)
        return tau

    def state(self) -> np.ndarray:
        """The remedies' states as in ``linearization``: zeta (if integral), f_law - f_des (if filter)."""
        parts = []
        if self.remedies.integral:
            parts.append(self.zeta)
        if self.remedies.filter_s > 0:
            parts.append((self.f_law if self.f_law is not None else self.f_des) - self.f_des)
        return np.concatenate(parts) if parts else np.zeros(0)


def linearization(lib: Library, q, S, kp, kv, kf, Ke, formulation: str, remedies: Remedies) -> np.ndarray:
    """State matrix of the loop in contact with the remedies, state [q; qd; zeta; f_law - f_des]
    (zeta only with the integral, f_law only with the filter). f - f_des = Ke J dq to first
    order; the library's matrix supplies everything else."""
    nq, nt = lib.nq, lib.nt
    r = remedies
    A = lib.closed_loop_contact(q, S, kp, kv, kf if r.filter_s == 0 else np.zeros(nt), Ke, formulation)
    if not r.any():
        return A
    M, J, N = lib.inertia(q), lib.jacobian(q), force_basis(S)
    JN = J.T @ N
    m = N.shape[1] if r.integral else 0
    p = nt if r.filter_s > 0 else 0
    out = np.zeros((2 * nq + m + p, 2 * nq + m + p))
    out[: 2 * nq, : 2 * nq] = A
    acceleration = slice(nq, 2 * nq)
    out[acceleration, nq : 2 * nq] -= r.damping * np.linalg.solve(M, JN @ JN.T)
    force_deviation = Ke @ J  # d(f - f_des)/dq
    if m:
        out[acceleration, 2 * nq : 2 * nq + m] = r.integral * np.linalg.solve(M, JN)
        if p:
            out[2 * nq : 2 * nq + m, 2 * nq + m :] = -N.T
        else:
            out[2 * nq : 2 * nq + m, :nq] = -N.T @ force_deviation
    if p:
        g = slice(2 * nq + m, 2 * nq + m + p)
        out[acceleration, g] = -np.linalg.solve(M, J.T @ (np.eye(nt) - S) @ np.diag(kf))
        out[g, :nq] = force_deviation / r.filter_s
        out[g, g] = -np.eye(nt) / r.filter_s
    return out
