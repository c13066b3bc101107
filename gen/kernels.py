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
        ("coriolis", "Coriolis and centrifugal torque c = C(q, qd) qd", ["q", "qd"], [m.q, m.qd], ["c"], [m.coriolis]),
        ("control_terms", "fk, Jacobian and gravity for the control law", ["q"], [m.q], ["T", "J", "g"],
         [m.fk, m.jacobian, m.gravity]),
    ]


def build(model: SymbolicModel, prefix: str, real: str) -> list[Kernel]:
    kernels = []
    for name, doc, in_names, inputs, out_names, outputs in _specs(model):
        shared = ca.cse(list(outputs))
        function = ca.Function(name, inputs, shared, in_names, out_names)
        kernels.append(print_kernel(function, f"{prefix}_k_{name}", doc, "real", real == "float"))
    return kernels
