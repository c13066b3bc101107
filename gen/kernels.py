"""Stage 3a: the symbolic model -> the CasADi functions printed into the C library.

Each kernel is a CasADi SX function with common subexpressions eliminated
(``casadi.cse``) across all of its outputs, so e.g. the hybrid step's forward
kinematics, Jacobian and gravity share their sines, cosines and frame products.
"""
from __future__ import annotations

import casadi as ca

from .model import SymbolicModel
from .printer import Kernel, print_kernel


def _specs(m: SymbolicModel, task_indices):
    """(name, doc, input names, inputs, output names, outputs) of every kernel."""
    return [
        ("fk", "world -> tool transform", ["q"], [m.q], ["T"], [m.fk]),
        ("jacobian", "geometric Jacobian, task rows", ["q"], [m.q], ["J"], [m.jacobian]),
        ("inertia", "joint-space inertia M(q)", ["q"], [m.q], ["M"], [m.inertia]),
        ("gravity", "gravity torque g(q)", ["q"], [m.q], ["g"], [m.gravity]),
        ("coriolis", "Coriolis and centrifugal torque c = C(q, qd) qd", ["q", "qd"], [m.q, m.qd], ["c"], [m.coriolis]),
        ("control_terms", "fk, Jacobian and gravity for the control law", ["q"], [m.q], ["T", "J", "g"],
         [m.fk, m.jacobian, m.gravity]),
        _closed_loop(m, task_indices),
    ]


def _closed_loop(m: SymbolicModel, task_indices):
    """K = d(res)/dq and D = d(res)/dqd of the closed loop's generalised-force residual
    res = tau(q, qd) - c(q, qd) - g(q), tau the hybrid step with f = f_des = 0, kf = 0 and
    T_des = fk(q_eq), at the equilibrium q = q_eq, qd = 0.

    Then M qdd = res gives the state matrix [[0, I], [M^-1 K, M^-1 D]] exactly, because
    res = 0 at the equilibrium (so the derivative of M^-1 does not enter). The map P of the
    formulation is an input, evaluated at q_eq: its derivative multiplies the pose error,
    which is zero there. The pose error is written to first order (vee of the skew part of
    R_des R^T), which has the same derivative as the rotation vector at the identity.
    """
    nq, nt = m.q.numel(), m.jacobian.size1()
    q_eq, P = ca.SX.sym("q", nq), ca.SX.sym("P", nq, nt)
    kp, kv = ca.SX.sym("kp", nq), ca.SX.sym("kv", nq)
    target = ca.substitute(m.fk, m.q, q_eq)
    rotation = target[0:3, 0:3] @ m.fk[0:3, 0:3].T
    skew = 0.5 * (rotation - rotation.T)
    twist = ca.vertcat(target[0:3, 3] - m.fk[0:3, 3], skew[2, 1], skew[0, 2], skew[1, 0])
    xe = twist[list(task_indices)]
    tau = kp * (P @ xe) + kv * (P @ (-m.jacobian @ m.qd)) + m.gravity
    residual = tau - m.coriolis - m.gravity
    stiffness, damping = ca.jacobian(residual, m.q), ca.jacobian(residual, m.qd)
    at_rest = ca.substitute([stiffness, damping], [m.q, m.qd], [q_eq, ca.SX.zeros(nq)])
    return ("closed_loop", "linearised closed loop: K and D of M dx = K dq + D dqd", ["q", "P", "kp", "kv"],
            [q_eq, P, kp, kv], ["K", "D"], at_rest)


def build(model: SymbolicModel, task_indices, prefix: str, real: str) -> list[Kernel]:
    kernels = []
    for name, doc, in_names, inputs, out_names, outputs in _specs(model, task_indices):
        shared = ca.cse(list(outputs))
        function = ca.Function(name, inputs, shared, in_names, out_names)
        kernels.append(print_kernel(function, f"{prefix}_k_{name}", doc, "real", real == "float"))
    return kernels
