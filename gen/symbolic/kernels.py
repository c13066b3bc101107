"""Stage 3a: the symbolic model -> the CasADi functions printed into the C library.

Each kernel is a CasADi SX function with common subexpressions eliminated
(``casadi.cse``) across all of its outputs, so e.g. the hybrid step's forward
kinematics, Jacobian and gravity share their sines, cosines and frame products.
"""

from __future__ import annotations

import casadi as ca

from .model import SymbolicModel
from .printer import Kernel, print_kernel


def _specs(m: SymbolicModel):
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
        _closed_loop(m),
        _contact_stiffness(m),
        _held_stiffness(m),
    ]


def _closed_loop(m: SymbolicModel):
    """K and D of the closed loop's linearisation M dqdd = K dq + D dqd at an equilibrium q_eq
    (qd = 0, T_des = fk(q_eq), f = f_des = 0, kf = 0): K = -diag(kp) P J, D = -diag(kv) P J.

    The residual of M qdd = res is res = kp.(P xe) + kv.(P (-J qd)) + g - c - g. At q_eq, xe = 0
    and its slope is -J: the position rows are x(q_eq) - x(q), the rotation rows the first-order
    error vee(skew(R_des R^T)), whose slope at R = R_des is -J's angular rows (R = (1 + [dtheta]x)
    R_des gives R_des R^T = 1 - [dtheta]x). The map P is an input, evaluated at q_eq: its slope
    multiplies xe = 0. c is quadratic in qd, so its slopes vanish at qd = 0, and the gravity
    compensation cancels g. res = 0 at q_eq, so the slope of M^-1 does not enter: the state
    matrix is exactly [[0, 1], [M^-1 K, M^-1 D]]. Written in closed form, not by differentiating
    the residual: the derivative of the pose error through fk was most of this kernel's code.
    tests/test_stability.py checks K and D against central differences of the nonlinear loop
    (hybrid_step through forward_dynamics)."""
    nq, nt = m.q.numel(), m.jacobian.size1()
    P = ca.SX.sym("P", nq, nt)
    kp, kv = ca.SX.sym("kp", nq), ca.SX.sym("kv", nq)
    slope = P @ -m.jacobian  # P dxe/dq = d(P xe)/dq at q_eq, and d(P (-J qd))/dqd
    return (
        "closed_loop",
        "linearised closed loop: K and D of M dx = K dq + D dqd",
        ["q", "P", "kp", "kv"],
        [m.q, P, kp, kv],
        ["K", "D"],
        [ca.diag(kp) @ slope, ca.diag(kv) @ slope],
    )


def _contact_stiffness(m: SymbolicModel):
    """Kc = d(res_c)/dq at q = q_eq: what a linear spring environment adds to the K of
    ``closed_loop``. The environment exerts f = f_des + Ke (x(q) - x(q_eq)) = f_des - Ke xe
    (xe = x(q_eq) - x(q), the pose error of hybrid_step with T_des = fk(q_eq)); the arm feels
    -J^T f and hybrid_step's force part is J^T (I - S)(f_des + kf.(f_des - f)), so

        res_c = J^T (I - S)(f_des + kf.(f_des - f)) - J^T f
              = J^T ((I - S) f_des - f_des) + J^T (I + (I - S) diag(kf)) Ke xe.

    q_eq is an equilibrium only if S f_des = 0 (f_des in the range of I - S); then the first
    term is zero for every q, so f_des does not enter Kc. In the second, xe = 0 at q_eq, so
    the derivative of J^T multiplies zero, and dxe/dq = -J there (``_closed_loop``):
    Kc = -J^T W Ke J, W = I + (I - S) diag(kf). tests/test_contact_linearization.py checks it
    against central differences of the nonlinear loop.
    """
    nt = m.jacobian.size1()
    S = ca.SX.sym("S", nt, nt)
    kf, Ke = ca.SX.sym("kf", nt), ca.SX.sym("Ke", nt, nt)
    J = m.jacobian
    W = ca.SX.eye(nt) + (ca.SX.eye(nt) - S) @ ca.diag(kf)
    return (
        "contact_stiffness",
        "stiffness a linear spring environment adds to the closed loop: "
        "Kc = -J^T (I + (I - S) diag(kf)) Ke J",
        ["q", "S", "kf", "Ke"],
        [m.q, S, kf, Ke],
        ["Kc"],
        [J.T @ W @ Ke @ -J],
    )


def _held_stiffness(m: SymbolicModel):
    """G = d(g(q) + J(q)^T f_des)/dq: the stiffness of the torques that the sampled controller
    computes at the sample and holds, gravity compensation and the desired wrench's J^T f_des,
    while the plant feels g(q(t)) and, from the spring, J(q(t))^T f(t) continuously. In the
    continuous loop the two cancel; sampled, they leave G (q(t) - q(kT)) over each period.
    (model._held_stiffness says how it is formed.)"""
    return (
        "held_stiffness",
        "stiffness of the held gravity and desired-wrench torques: G = d(g + J^T f_des)/dq",
        ["q", "f_des"],
        [m.q, m.f_des],
        ["G"],
        [m.held_stiffness],
    )


def functions(model: SymbolicModel) -> list[tuple[str, ca.Function]]:
    """(doc, CasADi function) of every kernel, in the order printed: the very graphs the C
    library is printed from (``hybridgen certify`` walks them with ball arithmetic)."""
    out = []
    for name, doc, in_names, inputs, out_names, outputs in _specs(model):
        shared = ca.cse(list(outputs))
        out.append((doc, ca.Function(name, inputs, shared, in_names, out_names)))
    return out


def build(model: SymbolicModel, prefix: str, real: str) -> list[Kernel]:
    return [
        print_kernel(function, f"{prefix}_k_{function.name()}", doc, "real", real == "float")
        for doc, function in functions(model)
    ]
