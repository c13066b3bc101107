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
        (
            "coriolis",
            "Coriolis and centrifugal torque c = C(q, qd) qd",
            ["q", "qd"],
            [m.q, m.qd],
            ["c"],
            [m.coriolis],
        ),
        (
            "inertia_times",
            "inertia times a joint vector, M(q) v, without forming M (the acceleration feed-forward)",
            ["q", "v"],
            [m.q, m.qd],
            ["Mv"],
            [m.inertia_times],
        ),
        (
            "control_terms",
            "fk, Jacobian and gravity for the control law",
            ["q"],
            [m.q],
            ["T", "J", "g"],
            [m.fk, m.jacobian, m.gravity],
        ),
        _closed_loop(m, task_indices),
        _contact_stiffness(m, task_indices),
        _held_stiffness(m),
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
    return (
        "closed_loop",
        "linearised closed loop: K and D of M dx = K dq + D dqd",
        ["q", "P", "kp", "kv"],
        [q_eq, P, kp, kv],
        ["K", "D"],
        at_rest,
    )


def _contact_stiffness(m: SymbolicModel, task_indices):
    """Kc = d(res_c)/dq at q = q_eq: what a linear spring environment adds to the K of
    ``closed_loop``. The environment exerts f = f_des + Ke (x(q) - x(q_eq)) = f_des - Ke xe
    (xe = x(q_eq) - x(q), the pose error of hybrid_step with T_des = fk(q_eq)); the arm feels
    -J^T f and hybrid_step's force part is J^T (I - S)(f_des + kf.(f_des - f)), so

        res_c = J^T (I - S)(f_des + kf.(f_des - f)) - J^T f
              = J^T ((I - S) f_des - f_des) + J^T (I + (I - S) diag(kf)) Ke xe.

    q_eq is an equilibrium only if S f_des = 0 (f_des in the range of I - S); then the first
    term is zero for every q, so f_des does not enter Kc. In the second, xe = 0 at q_eq, so
    the derivative of J^T multiplies zero and J is taken at q_eq: Kc = J^T W Ke dxe/dq,
    W = I + (I - S) diag(kf), dxe/dq from CasADi (= -J at q_eq). The pose error is written
    to first order, as in ``_closed_loop``.
    """
    nq, nt = m.q.numel(), m.jacobian.size1()
    q_eq, S = ca.SX.sym("q", nq), ca.SX.sym("S", nt, nt)
    kf, Ke = ca.SX.sym("kf", nt), ca.SX.sym("Ke", nt, nt)
    target = ca.substitute(m.fk, m.q, q_eq)
    rotation = target[0:3, 0:3] @ m.fk[0:3, 0:3].T
    skew = 0.5 * (rotation - rotation.T)
    twist = ca.vertcat(target[0:3, 3] - m.fk[0:3, 3], skew[2, 1], skew[0, 2], skew[1, 0])
    slope = ca.substitute(ca.jacobian(twist[list(task_indices)], m.q), m.q, q_eq)  # dxe/dq at q_eq
    J = ca.substitute(m.jacobian, m.q, q_eq)
    W = ca.SX.eye(nt) + (ca.SX.eye(nt) - S) @ ca.diag(kf)
    return (
        "contact_stiffness",
        "stiffness a linear spring environment adds to the closed loop: "
        "Kc = J^T (I + (I - S) diag(kf)) Ke dxe/dq",
        ["q", "S", "kf", "Ke"],
        [q_eq, S, kf, Ke],
        ["Kc"],
        [J.T @ W @ Ke @ slope],
    )


def _held_stiffness(m: SymbolicModel):
    """G = d(g(q) + J(q)^T f_des)/dq: the stiffness of the torques that the sampled controller
    computes at the sample and holds, gravity compensation and the desired wrench's J^T f_des,
    while the plant feels g(q(t)) and, from the spring, J(q(t))^T f(t) continuously. In the
    continuous loop the two cancel; sampled, they leave G (q(t) - q(kT)) over each period."""
    nt = m.jacobian.size1()
    f_des = ca.SX.sym("f_des", nt)
    return (
        "held_stiffness",
        "stiffness of the held gravity and desired-wrench torques: G = d(g + J^T f_des)/dq",
        ["q", "f_des"],
        [m.q, f_des],
        ["G"],
        [ca.jacobian(m.gravity + m.jacobian.T @ f_des, m.q)],
    )


def functions(model: SymbolicModel, task_indices) -> list[tuple[str, ca.Function]]:
    """(doc, CasADi function) of every kernel, in the order printed: the very graphs the C
    library is printed from (``hybridgen certify`` walks them with ball arithmetic)."""
    out = []
    for name, doc, in_names, inputs, out_names, outputs in _specs(model, task_indices):
        shared = ca.cse(list(outputs))
        out.append((doc, ca.Function(name, inputs, shared, in_names, out_names)))
    return out


def build(model: SymbolicModel, task_indices, prefix: str, real: str) -> list[Kernel]:
    return [
        print_kernel(function, f"{prefix}_k_{function.name()}", doc, "real", real == "float")
        for doc, function in functions(model, task_indices)
    ]
