"""The two-link arm of Section 6 against the paper's closed forms, and symbolically (sympy)."""

import casadi as ca
import numpy as np
import pytest
import sympy as sp

from conftest import ROOT
from hybridgen.arm import armfile
from hybridgen.symbolic import model

# Fisher & Mujtaba (1991), Section 6 / An & Hollerbach (1987), Case 2.
L1, L2, I1, I2, M1, M2 = 0.462, 0.4445, 8.095, 0.253, 120.1, 2.104


def paper_jacobian(t1, t2):
    s1, c1, s12, c12 = np.sin(t1), np.cos(t1), np.sin(t1 + t2), np.cos(t1 + t2)
    return np.array([[-L1 * s1 - L2 * s12, -L2 * s12], [L1 * c1 + L2 * c12, L2 * c12]])


def paper_inertia(t2):
    """Eq. 20-21."""
    c2 = np.cos(t2)
    m11 = I1 + I2 + M2 * L1 * L2 * c2 + 0.25 * (M1 * L1**2 + M2 * L2**2) + M2 * L1**2
    m12 = I2 + 0.25 * M2 * L2**2 + 0.5 * M2 * L1 * L2 * c2
    m22 = I2 + 0.25 * M2 * L2**2
    return np.array([[m11, m12], [m12, m22]])


def test_closed_forms(compiled):
    arm, lib = compiled("an_hollerbach_2r")
    rng = np.random.default_rng(1)
    for _ in range(1000):
        q = rng.uniform(-np.pi, np.pi, 2)
        np.testing.assert_allclose(lib.jacobian(q), paper_jacobian(*q), rtol=0, atol=1e-14)  # |J| <= 1 m
        np.testing.assert_allclose(lib.inertia(q), paper_inertia(q[1]), rtol=1e-13)  # |M| ~ 20 kg m^2


def sympy_of(function: ca.Function, inputs):
    """Rebuild a CasADi SX function's instruction list as exact sympy expressions."""
    ops = {
        ca.OP_ADD: lambda a, b: a + b,
        ca.OP_SUB: lambda a, b: a - b,
        ca.OP_MUL: lambda a, b: a * b,
        ca.OP_DIV: lambda a, b: a / b,
        ca.OP_NEG: lambda a: -a,
        ca.OP_SIN: sp.sin,
        ca.OP_COS: sp.cos,
        ca.OP_SQ: lambda a: a * a,
        ca.OP_TWICE: lambda a: 2 * a,
        ca.OP_ASSIGN: lambda a: a,
    }
    work, outputs = {}, [sp.zeros(*function.size_out(i)) for i in range(function.n_out())]
    for k in range(function.n_instructions()):
        op, args, res = (
            function.instruction_id(k),
            function.instruction_input(k),
            function.instruction_output(k),
        )
        if op == ca.OP_INPUT:
            work[res[0]] = inputs[args[0]][args[1]]
        elif op == ca.OP_OUTPUT:
            rows, cols = function.sparsity_out(res[0]).get_triplet()
            outputs[res[0]][rows[res[1]], cols[res[1]]] = work[args[0]]
        elif op == ca.OP_CONST:
            work[res[0]] = sp.nsimplify(function.instruction_constant(k), rational=True)
        else:
            work[res[0]] = ops[op](*(work[a] for a in args))
    return outputs


def test_symbolic_jacobian_equals_casadi():
    """sympy's derivative of the DH chain equals CasADi's Jacobian graph, as exact expressions."""
    t1, t2 = sp.symbols("t1 t2", real=True)
    l1, l2 = sp.Rational("0.462"), sp.Rational("0.4445")
    x = l1 * sp.cos(t1) + l2 * sp.cos(t1 + t2)
    y = l1 * sp.sin(t1) + l2 * sp.sin(t1 + t2)
    by_sympy = sp.Matrix([x, y]).jacobian([t1, t2])
    arm = armfile.load(ROOT / "arms" / "an_hollerbach_2r.yaml")
    m = model.build(arm)
    (by_casadi,) = sympy_of(ca.Function("J", [m.q], [m.jacobian]), [[t1, t2]])
    assert sp.simplify(sp.expand_trig(by_casadi - by_sympy)) == sp.zeros(2, 2)
    paper = sp.Matrix(
        [
            [-l1 * sp.sin(t1) - l2 * sp.sin(t1 + t2), -l2 * sp.sin(t1 + t2)],
            [l1 * sp.cos(t1) + l2 * sp.cos(t1 + t2), l2 * sp.cos(t1 + t2)],
        ]
    )
    assert sp.simplify(by_sympy - paper) == sp.zeros(2, 2)


@pytest.mark.parametrize("t2", np.deg2rad([-150, -100, -45, 30, 80, 120]))
def test_sufficient_condition_example(compiled, t2):
    """Figure 3 at sample points: with S = diag(0, 1) and theta_e = [0, 1], the minimum-norm
    joint error satisfies eq. 13, and the original violates it exactly where |theta2| < 90 deg
    (at 90 deg the inner product is 0, the boundary: no sample sits there)."""
    arm, lib = compiled("an_hollerbach_2r")
    q, S, theta_e = np.array([0.0, t2]), np.diag([0.0, 1.0]), np.array([0.0, 1.0])
    xe = paper_jacobian(*q) @ theta_e  # the Cartesian error of theta_e (eq. 2)
    for formulation in ("original", "min_norm"):
        theta_es = lib.joint_error(q, S, xe, formulation)
        inner = theta_e @ theta_es
        # Closed forms: J^-1 S J and (SJ)^+ (SJ) at theta1 = 0.
        J = paper_jacobian(*q)
        T = np.linalg.solve(J, S @ J) if formulation == "original" else np.linalg.pinv(S @ J) @ (S @ J)
        assert inner == pytest.approx(theta_e @ T @ theta_e, abs=1e-12)
        holds = 0 <= inner + 1e-12 and inner <= theta_e @ theta_e + 1e-12
        assert holds == (formulation == "min_norm" or abs(t2) > np.pi / 2)
