"""Ball arithmetic (Arb, through python-flint) for ``hybridgen certify``: the generator's own
CasADi kernels evaluated with ball values, verified linear algebra on ball matrices, and the
closed-loop matrices of the runtime enclosed over a box of configurations and an interval of
stiffness.

Every function here is *inclusion isotone*: for every point inside the input balls, the exact
value of the computation at that point lies inside the output balls (Arb rounds every
operation outwards; Arb's own functions follow the same inclusion principle,
flintlib.org/doc/using.html). The decisions built on them (``positive_definite``, whose
Cholesky refuses a pivot ball not > 0, and ``arb_solve``, which fails unless every matrix in
the balls is invertible) therefore hold for every point at once.

python-flint is imported lazily so that the rest of hybridgen runs without it; ``require``
raises :class:`MissingDependency` with the one line to install it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..kit import contract
from . import taylor

INSTALL = "pip install 'hybridgen[certify]' (python-flint, dask[distributed], scipy)"
PRECISION = 64  # bits of every ball midpoint: rounding ~5e-20 relative, far below any box width


class MissingDependency(RuntimeError):
    """python-flint or dask.distributed is not installed."""


class NotProven(ArithmeticError):
    """A step that had to be proven for the whole box was not (a pivot ball containing 0)."""


def require():
    """The flint module, or :class:`MissingDependency` naming the install command."""
    try:
        import flint
    except ImportError:
        raise MissingDependency(f"hybridgen certify needs {INSTALL}") from None
    flint.ctx.prec = PRECISION
    return flint


# ------------------------------------------------------------------ scalars and matrices
def exact(x: float):
    """The float x as an exact ball (radius 0)."""
    return require().arb(float(x))


def interval(lo: float, hi: float):
    """A ball containing the whole interval [lo, hi] (lo, hi floats, taken exactly)."""
    arb = require().arb
    return arb(float(lo)).union(arb(float(hi)))


def matrix(rows):
    """A list of lists of arb (or numbers) -> arb_mat."""
    flint = require()
    rows = [[x if isinstance(x, flint.arb) else flint.arb(float(x)) for x in row] for row in rows]
    if not rows or not rows[0]:
        return flint.arb_mat(len(rows), 0)
    return flint.arb_mat(rows)


def entries(A) -> list[list]:
    return [[A[i, j] for j in range(A.ncols())] for i in range(A.nrows())]


def mid(A) -> np.ndarray:
    """The midpoints of an arb_mat as floats (rounded to nearest: an approximation, no proof)."""
    return np.array([[float(A[i, j].mid()) for j in range(A.ncols())] for i in range(A.nrows())])


def radius(A) -> np.ndarray:
    """Upper bounds of the radii (floats rounded up)."""
    return np.array([[_up(A[i, j].rad()) for j in range(A.ncols())] for i in range(A.nrows())]).reshape(
        A.nrows(), A.ncols()
    )


def _up(x) -> float:
    """A float >= the arb x's upper end."""
    value = float(x.upper().mid())
    return value if value >= x.upper() else math.nextafter(value, math.inf)


def from_numpy(X: np.ndarray):
    return matrix(np.asarray(X, dtype=float).tolist())


def contains(A, X: np.ndarray, slack: np.ndarray | float = 0.0) -> np.ndarray:
    """Per entry: is X (floats) within slack of the ball A[i, j]?"""
    flint = require()
    X = np.asarray(X, dtype=float)
    slack = np.broadcast_to(np.asarray(slack, dtype=float), X.shape)
    out = np.zeros(X.shape, dtype=bool)
    for i in range(X.shape[0]):
        for j in range(X.shape[1]):
            widened = A[i, j] + flint.arb(0, float(slack[i, j]))
            out[i, j] = bool(widened.contains(flint.arb(float(X[i, j]))))
    return out


# ------------------------------------------------------------------ verified linear algebra
def cholesky(A) -> list[list]:
    """Lower-triangular L with A = L L^T for every symmetric matrix in the ball matrix A (only
    its lower triangle is read), or :class:`NotProven` if a pivot ball is not > 0. A success
    proves every symmetric matrix in A positive definite: each point matrix's elimination stays
    inside the balls, so its pivots are > 0."""
    flint = require()
    n = A.nrows()
    L = [[flint.arb(0)] * n for _ in range(n)]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= L[j][k] * L[j][k]
        if not s > 0:
            raise NotProven(f"pivot {j} of a Cholesky factorization is not proven > 0 ({s.str(5)})")
        L[j][j] = s.sqrt()
        for i in range(j + 1, n):
            t = A[i, j]
            for k in range(j):
                t -= L[i][k] * L[j][k]
            L[i][j] = t / L[j][j]
    return L


def arb_solve(A, B):
    """X = A^-1 B for every matrix in the ball matrix A by Arb's preconditioned solver (the
    inclusion principle of flintlib.org/doc/using.html: the result encloses A^-1 B for every A
    in the balls, so a result at all proves every such A invertible); :class:`NotProven` if Arb
    cannot. Preconditioning by the midpoint's inverse keeps wide balls from compounding the way
    plain elimination does."""
    try:
        X = A.solve(B, algorithm="precond")
    except ZeroDivisionError:
        raise NotProven("a matrix of the loop is not proven invertible over the box") from None
    if not all(X[i, j].is_finite() for i in range(X.nrows()) for j in range(X.ncols())):
        raise NotProven("a matrix of the loop is not proven invertible over the box")
    return X


def full_row_rank(C) -> None:
    """Prove C (r x n) of rank r for every matrix in the balls: a square C by Arb's
    preconditioned solve (invertible for every matrix in the balls), else C C^T > 0 (centred
    test); the product C C^T of a square, ill-conditioned C (the 2R's J near 8 deg) is enclosed
    too wide for the Cholesky test where the solve still proves it."""
    if C.nrows() == C.ncols():
        arb_solve(C, identity(C.nrows()))
        return
    if not positive_definite(C * C.transpose()):
        raise NotProven("rank of the Jacobian rows not proven constant over the box (C C^T > 0)")


def positive_definite(Q) -> bool:
    """True only if every symmetric matrix in the ball matrix Q is positive definite, in the
    centred form: with C the (symmetric, float) midpoints and rho >= ||Q - C||_F (from the
    balls), Q >= C - rho I by Weyl's inequality, and C - rho I is proven positive definite by
    the verified Cholesky. Only Q's lower triangle is read (Q is symmetric at every point)."""
    flint = require()
    n = Q.nrows()
    centre = [[flint.arb(0)] * n for _ in range(n)]
    squares = flint.arb(0)
    for i in range(n):
        for j in range(i + 1):
            c = flint.arb(float(Q[i, j].mid()))
            centre[i][j] = centre[j][i] = c
            deviation = (Q[i, j] - c).abs_upper()
            squares += deviation * deviation * (1 if i == j else 2)
    rho = squares.sqrt()
    for i in range(n):
        centre[i][i] = centre[i][i] - rho
    try:
        cholesky(matrix(centre))
    except NotProven:
        return False
    return True


def negative_direction(*Ps) -> bool:
    """True only if there is one v with v^T P v < 0 for every matrix P in each of the ball
    matrices Ps (or exact float matrices; proven in arb), so also for every convex combination
    of them: v is the eigenvector of the smallest eigenvalue of one of their midpoints (floats,
    exact as given)."""
    Ps = [from_numpy(P) if isinstance(P, np.ndarray) else P for P in Ps]
    for P in Ps:
        values, vectors = np.linalg.eigh(mid(P))
        if not values[0] < 0:
            continue
        v = from_numpy(vectors[:, :1])
        if all(bool((v.transpose() * Q * v)[0, 0] < 0) for Q in Ps):
            return True
    return False


def affine_in_k(function: ca.Function, spring: np.ndarray, name: str = "Ke") -> bool:
    """True only if every output of the CasADi ``function`` is affine in k along its input
    ``name`` = k ``spring``, proven on the graph itself: the derivative in k (CasADi's Jacobian
    of the same graph) does not depend on k (``casadi.depends_on``, a structural test: a
    dependence it cannot rule out counts as one). A graph of the operations enclosed here whose
    k-derivative is a graph free of k is affine in k wherever it is defined."""
    inputs = function.sx_in()
    k = ca.SX.sym("k")
    inputs[function.name_in().index(name)] = k * ca.DM(np.asarray(spring, dtype=float))
    stacked = ca.vertcat(*[ca.vec(ca.densify(o)) for o in function.call(inputs)])
    return not ca.depends_on(ca.jacobian(stacked, k), k)


# ------------------------------------------------------------------ CasADi graphs in balls
_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
}
_UNARY = {
    ca.OP_ASSIGN: lambda a: a,
    ca.OP_NEG: lambda a: -a,
    ca.OP_SQ: lambda a: a * a,
    ca.OP_TWICE: lambda a: a + a,
    ca.OP_INV: lambda a: 1 / a,
    ca.OP_SIN: lambda a: a.sin(),
    ca.OP_COS: lambda a: a.cos(),
    ca.OP_TAN: lambda a: a.tan(),
    ca.OP_SQRT: lambda a: a.sqrt(),
    ca.OP_EXP: lambda a: a.exp(),
    ca.OP_LOG: lambda a: a.log(),
    ca.OP_FABS: lambda a: abs(a),
}


@dataclass(frozen=True)
class Program:
    """A CasADi SX function's algorithm as plain data: (op, output slot, input slots, constant)
    per instruction, and each input's and output's (rows, cols, nonzero -> (row, col))."""

    name: str
    work: int
    code: tuple
    inputs: tuple  # per input: (rows, cols, ((row, col) per nonzero))
    outputs: tuple

    @staticmethod
    def of(function: ca.Function) -> "Program":
        def layout(sp):
            rows, cols = sp.get_triplet()
            return (sp.size1(), sp.size2(), tuple(zip(rows, cols)))

        code = []
        for k in range(function.n_instructions()):
            op = function.instruction_id(k)
            if op not in _BINARY and op not in _UNARY and op not in (ca.OP_INPUT, ca.OP_OUTPUT, ca.OP_CONST):
                raise NotImplementedError(f"{function.name()}: CasADi operation {op} has no ball form")
            code.append(
                (
                    op,
                    tuple(function.instruction_output(k)),
                    tuple(function.instruction_input(k)),
                    float(function.instruction_constant(k)) if op == ca.OP_CONST else 0.0,
                )
            )
        return Program(
            function.name(),
            function.sz_w(),
            tuple(code),
            tuple(layout(function.sparsity_in(i)) for i in range(function.n_in())),
            tuple(layout(function.sparsity_out(i)) for i in range(function.n_out())),
        )

    def run(self, inputs: list, constant, binary: dict, unary: dict) -> list:
        """The algorithm on values of any kind: ``inputs`` per input a list of values per nonzero
        (in the input's nonzero order), ``constant`` makes a value of a float, ``binary`` and
        ``unary`` map CasADi operations to functions of values -> per output a list of values
        per nonzero; NotProven at an operation the tables lack."""
        outs = [[None] * len(nz) for _, _, nz in self.outputs]
        w = [None] * self.work
        for op, out, inp, value in self.code:
            if op == ca.OP_INPUT:
                w[out[0]] = inputs[inp[0]][inp[1]]
            elif op == ca.OP_OUTPUT:
                outs[out[0]][out[1]] = w[inp[0]]
            elif op == ca.OP_CONST:
                w[out[0]] = constant(value)
            elif op in binary:
                w[out[0]] = binary[op](w[inp[0]], w[inp[1]])
            elif op in unary:
                w[out[0]] = unary[op](w[inp[0]])
            else:
                raise NotProven(f"{self.name}: CasADi operation {op} has no form here")
        return outs

    def __call__(self, *args) -> list:
        """Evaluate with ball inputs (each an arb_mat of the input's shape) -> arb_mats."""
        flint = require()
        values = [[arg[r, c] for r, c in nz] for arg, (_, _, nz) in zip(args, self.inputs)]
        outs = self.run(values, flint.arb, _BINARY, _UNARY)
        result = []
        for values_out, (rows, cols, nz) in zip(outs, self.outputs):
            M = flint.arb_mat(rows, cols)
            for value, (r, c) in zip(values_out, nz):
                M[r, c] = flint.arb(0) if value is None else value
            result.append(M)
        return result


class Kernel:
    """A kernel evaluated in the mean-value (centred) form over the balls of its ``variable``
    inputs: f(X) is in f(c) + f'(X) (X - c) for c the midpoints (the mean value theorem, per
    entry, on the segment from c, inside the box), whose overestimation is of second order in
    the width where the plain ball walk's is of first order; each entry keeps the narrower of
    the two enclosures (both contain it)."""

    def __init__(self, function: ca.Function, variable: tuple[int, ...]):
        self.value = Program.of(function)
        self.variable = variable
        inputs = function.sx_in()
        outputs = function.call(inputs)
        stacked = ca.vertcat(*[ca.vec(ca.densify(o)) for o in outputs])
        x = ca.vertcat(*[ca.vec(inputs[i]) for i in variable])
        slope = ca.Function(function.name() + "_slope", inputs, ca.cse([ca.jacobian(stacked, x)]))
        self.slope = Program.of(slope)

    def __call__(self, *args) -> list:
        flint = require()
        natural = self.value(*args)
        deltas, centre = [], list(args)
        for i in self.variable:
            rows, cols, nz = self.value.inputs[i]
            c = flint.arb_mat(rows, cols)
            for r, k in nz:
                c[r, k] = flint.arb(args[i][r, k].mid())
                deltas.append(args[i][r, k] - c[r, k])
            centre[i] = c
        if all(d.is_zero() for d in deltas):
            return natural
        at_centre = self.value(*centre)
        (slope,) = self.slope(*args)
        change = slope * matrix([[d] for d in deltas])
        out, offset = [], 0
        for plain, fc in zip(natural, at_centre):
            rows, cols = plain.nrows(), plain.ncols()
            M = flint.arb_mat(rows, cols)
            for r in range(rows):
                for k in range(cols):
                    centred = fc[r, k] + change[offset + r + k * rows, 0]
                    M[r, k] = centred if centred.rad() < plain[r, k].rad() else plain[r, k]
            out.append(M)
            offset += rows * cols
        return out


# ------------------------------------------------------------------ the closed loop in balls
def _blocks(top_left, top_right, bottom_left, bottom_right):
    n, m = top_left.nrows(), top_left.ncols()
    A = require().arb_mat(2 * n, 2 * m)
    for block, (r0, c0) in (
        (top_left, (0, 0)),
        (top_right, (0, m)),
        (bottom_left, (n, 0)),
        (bottom_right, (n, m)),
    ):
        _place(A, block, r0, c0)
    return A


def identity(n: int):
    flint = require()
    A = flint.arb_mat(n, n)
    for i in range(n):
        A[i, i] = 1
    return A


@dataclass
class Loop:
    """The continuous closed loop of one arm, formulation, S and gains, in balls.

    ``spring`` is the stiffness pattern E (NT x NT): K_e = k E for k in an interval (None: free
    space). The formulations enclosed are ORIGINAL (P = J^-1 S, or J^T (J J^T)^-1 S for
    NQ > NT) and MIN_NORM (P = (SJ)^+ = B^T (B B^T)^-1 placed in S's columns, B the rows of J
    that S selects); DAMPED's lambda is not smooth in q and is not enclosed.
    """

    programs: dict
    nq: int
    nt: int
    formulation: str
    S: np.ndarray
    kp: np.ndarray
    kv: np.ndarray
    kf: np.ndarray
    spring: np.ndarray | None
    # In contact: the generator's loop is proven affine in k on its graphs (see :func:`loop`).
    # The reduction below writes Kc = -J^T W K_e J, linear in k, so it is refused otherwise.
    affine: bool = False
    task: tuple = ()  # the task rows' names (x, y, ...), for what a refusal says

    @property
    def selected(self) -> list[int]:
        return [i for i in range(self.nt) if self.S[i, i] == 1]

    @property
    def rows(self) -> list[int]:
        """The task rows whose Jacobian rows span the loop's stiffness and damping: S's rows, and
        in contact every row i whose column of E is nonzero (K_e J = sum_i E[:, i] k J[i, :])."""
        rows = set(self.selected)
        if self.spring is not None:
            rows |= {i for i in range(self.nt) if np.any(self.spring[:, i] != 0)}
        return sorted(rows)

    def _q(self, q):
        return q if not isinstance(q, np.ndarray) else from_numpy(q.reshape(-1, 1))

    def projection(self, J):
        """P (NQ x NT) of the formulation for every J in the ball matrix J; NotProven if the
        rank needed (S J full row rank; J invertible for ORIGINAL) is not proven."""
        flint = require()
        nq, nt, sel = self.nq, self.nt, self.selected
        P = flint.arb_mat(nq, nt)
        if self.formulation == "min_norm":
            B = matrix([[J[i, j] for j in range(nq)] for i in sel])
            full_row_rank(B)  # S J of full row rank over the box
            Bplus = arb_solve(B * B.transpose(), B).transpose()  # B^T (B B^T)^-1
            for a, i in enumerate(sel):
                for j in range(nq):
                    P[j, i] = Bplus[j, a]
        elif self.formulation == "original":
            S = from_numpy(self.S)
            if nq == nt:
                P = arb_solve(J, S)  # proves J invertible over the box
            elif nq > nt:
                full_row_rank(J)
                P = J.transpose() * arb_solve(J * J.transpose(), S)
            else:
                raise NotImplementedError("ORIGINAL with NQ < NT (J^+ = (J^T J)^-1 J^T) is not enclosed")
        else:
            raise NotImplementedError(f"the {self.formulation} formulation is not enclosed")
        return P

    def parts(self, q, k=None):
        """(M, J, K, D) enclosed at q (an NQ x 1 arb_mat or floats) and k (a ball, in contact):
        K and D of the runtime's closed_loop kernel (plus contact_stiffness's Kc in contact)."""
        q = self._q(q)
        (J,) = self.programs["jacobian"](q)
        (M,) = self.programs["inertia"](q)
        P = self.projection(J)
        kp, kv = from_numpy(self.kp.reshape(-1, 1)), from_numpy(self.kv.reshape(-1, 1))
        K, D = self.programs["closed_loop"](q, P, kp, kv)
        if self.spring is not None:
            Ke = from_numpy(self.spring) * k
            (Kc,) = self.programs["contact_stiffness"](
                q, from_numpy(self.S), from_numpy(self.kf.reshape(-1, 1)), Ke
            )
            K = K + Kc
        return M, J, K, D

    def state_matrix(self, q, k=None):
        """A = [[0, I], [M^-1 K, M^-1 D]] (2 NQ square) as the runtime's closed_loop and
        closed_loop_contact define it."""
        M, _, K, D = self.parts(q, k)
        n = self.nq
        return _blocks(require().arb_mat(n, n), identity(n), arb_solve(M, K), arb_solve(M, D))

    def _with_slopes(self, name: str, q, dims: list[int], *rest):
        """A kernel's value over the balls q (and its other inputs ``rest``, exact or balls), and
        its derivative along each q_j of ``dims`` (enclosed over the same balls, from the kernel's
        CasADi Jacobian, whose first columns are q's)."""
        kernel = self.programs[name]
        (value,) = kernel(q, *rest)
        if not dims:
            return value, []
        (slope,) = kernel.slope(q, *rest)
        rows, cols = value.nrows(), value.ncols()
        slopes = []
        for j in dims:
            D = require().arb_mat(rows, cols)
            for r in range(rows):
                for c in range(cols):
                    D[r, c] = slope[r + c * rows, j]
            slopes.append(D)
        return value, slopes

    def _kernel_jet(self, name: str, args: tuple, tangents: list):
        """A kernel's outputs over the balls ``args`` and, per output, its derivative along each
        tangent, by the kernel's own CasADi Jacobian (the chain rule through the graph, enclosed
        over the same balls): a tangent gives the derivative of some of the kernel's variable
        inputs ({input index: arb_mat of its shape}; the others do not move)."""
        flint = require()
        kernel = self.programs[name]
        values = kernel(*args)
        slopes = [[] for _ in values]
        if tangents:
            (slope,) = kernel.slope(*args)
        for tangent in tangents:
            column = []
            for i in kernel.variable:
                d = tangent.get(i)
                column += [flint.arb(0) if d is None else d[r, c] for r, c in kernel.value.inputs[i][2]]
            change, offset = slope * matrix([[x] for x in column]), 0
            for out, value in zip(slopes, values):
                rows, cols = value.nrows(), value.ncols()
                X = flint.arb_mat(rows, cols)
                for r in range(rows):
                    for c in range(cols):
                        X[r, c] = change[offset + r + c * rows, 0]
                out.append(X)
                offset += rows * cols
        return values, slopes

    def _projection_jet(self, J, dJ: list):
        """P's columns of S's rows (NQ x |S|) and their derivatives along the slopes dJ of J, for
        every J in the balls (NotProven unless the rank needed is proven over them)."""
        nq, nt, sel = self.nq, self.nt, self.selected

        def pseudo_inverse(B, dB):  # B^T (B B^T)^-1 and its derivatives, B of full row rank
            full_row_rank(B)
            Gi = arb_solve(B * B.transpose(), identity(B.nrows()))
            Bp = B.transpose() * Gi
            Bt = B.transpose()
            return Bp, [dBj.transpose() * Gi - Bp * (dBj * Bt + B * dBj.transpose()) * Gi for dBj in dB]

        if self.formulation == "min_norm":
            return pseudo_inverse(_pick(J, sel), [_pick(d, sel) for d in dJ])
        if self.formulation == "original" and nq == nt:
            Ji = arb_solve(J, identity(nq))  # proves J invertible over the box
            Psel = matrix([[Ji[i, j] for j in sel] for i in range(nq)])
            return Psel, [-(Ji * d * Psel) for d in dJ]
        if self.formulation == "original" and nq > nt:
            Jp, dJp = pseudo_inverse(J, dJ)
            Psel = matrix([[Jp[i, j] for j in sel] for i in range(nq)])
            return Psel, [matrix([[d[i, j] for j in sel] for i in range(nq)]) for d in dJp]
        raise NotImplementedError(f"the {self.formulation} formulation is not enclosed here")

    def _reduced_jet(self, q, k, dims: list[int]):
        """(Kr, Dr) and their derivatives along each q_j of ``dims``, all enclosed over the balls
        q (see :meth:`reduced` for the algebra; each derivative by the product rule and
        d(A^-1) = -A^-1 dA A^-1)."""
        nq, nt, rows = self.nq, self.nt, self.rows
        J, dJ = self._with_slopes("jacobian", q, dims)
        M, dM = self._with_slopes("inertia", q, dims)

        Psel, dPsel = self._projection_jet(J, dJ)
        E = self._selected_among_rows()
        Kp, Kv = matrix(np.diag(-self.kp).tolist()), matrix(np.diag(-self.kv).tolist())
        stiffness, damping = Kp * Psel * E, Kv * Psel * E
        d_stiffness = [Kp * d * E for d in dPsel]
        d_damping = [Kv * d * E for d in dPsel]
        if self.spring is not None:
            W = np.eye(nt) + (np.eye(nt) - self.S) @ np.diag(self.kf)
            WE = from_numpy((W @ self.spring)[:, rows]) * k  # W K_e[:, rows]
            stiffness = stiffness - J.transpose() * WE
            d_stiffness = [ds - d.transpose() * WE for ds, d in zip(d_stiffness, dJ)]
        C, dC = _pick(J, rows), [_pick(d, rows) for d in dJ]
        full_row_rank(C)
        Mi = arb_solve(M, identity(nq))
        X, Y = Mi * stiffness, Mi * damping
        Kr, Dr = C * X, C * Y
        dKr = [dc * X + C * (Mi * (ds - dm * X)) for dc, ds, dm in zip(dC, d_stiffness, dM)]
        dDr = [dc * Y + C * (Mi * (dd - dm * Y)) for dc, dd, dm in zip(dC, d_damping, dM)]
        return Kr, Dr, dKr, dDr

    def reduced(self, q, k=None):
        """The closed loop without its structural zeros, (Kr, Dr) of Ar = [[0, I], [Kr, Dr]],
        enclosed for every q in the balls (and k in its ball).

        With C = the rows of J named by ``rows`` (r of them; C C^T proven positive definite, so
        of rank r over the whole box) and C^+ = C^T (C C^T)^-1: K = -Kp T + Kc and D = -Kv T
        vanish on null(C) (T = P J with P's columns zero outside S's rows; Kc = -J^T W K_e J,
        W = I + (I - S) diag(kf), K_e's columns zero outside ``rows``), so z = C dq obeys
        z'' = Kr z + Dr z' with Kr = C M^-1 K C^+, Dr = C M^-1 D C^+, and A's spectrum is Ar's
        and 2 (NQ - r) zeros. The products with C^+ are exact identities, used as such so that
        no ball is multiplied by one it depends on: J C^+ has the rows ``rows`` equal to I, so
        T C^+ = P[:, S rows] E (E picks S's rows among ``rows``) and K_e J C^+ = K_e[:, rows].

        Over a box, the centred (mean-value) form: Kr(X) is in Kr(c) + sum_j Kr_j'(X) (X_j - c_j),
        c the box's centre (Kr is smooth on the box: every inverse in it was proven to exist
        over the whole box); each entry keeps the narrower of that and the plain enclosure.
        """
        Kr, Dr, _ = self.jet(q, k)
        return Kr, Dr

    def jet(self, q, k=None):
        """(Kr, Dr) over the balls q as :meth:`reduced` encloses them, and the jet of the box:
        (the boxed joints j (those of q with a radius), [dKr/dq_j], [dDr/dq_j] enclosed over the
        same balls, (Kr, Dr) at q's midpoints)."""
        flint = require()
        if self.spring is not None and not self.affine:
            raise NotProven("the loop is not proven affine in the stiffness k (contact_stiffness's graph)")
        q = self._q(q)
        dims = [j for j in range(self.nq) if not q[j, 0].rad().is_zero()]
        Kb, Db, dK, dD = self._reduced_jet(q, k, dims)
        if not dims:
            return Kb, Db, (dims, dK, dD, (Kb, Db))
        centre = flint.arb_mat(self.nq, 1)
        for j in range(self.nq):
            centre[j, 0] = flint.arb(q[j, 0].mid())
        Kc, Dc, _, _ = self._reduced_jet(centre, k, [])
        out = []
        for plain, at_centre, slopes in ((Kb, Kc, dK), (Db, Dc, dD)):
            centred = at_centre
            for j, slope in zip(dims, slopes):
                centred = centred + slope * (q[j, 0] - centre[j, 0])
            out.append(narrower(plain, centred))
        return out[0], out[1], (dims, dK, dD, (Kc, Dc))

    def parts_in_k(self, q):
        """Kr = Kr0 + k Kr1 and Dr (free of k) over the balls q, for the Hurwitz test
        (hybridgen.analysis.hurwitz): [Kr0, Kr1, Dr] as :class:`taylor.Model` over the box. Kr1 is
        the spring's part at k = 1 with the gains left out, so no product mixes the two parts (in
        free space it is exactly 0)."""
        if self.spring is not None and not self.affine:
            raise NotProven("the loop is not proven affine in the stiffness k (contact_stiffness's graph)")
        dims, centre, box = taylor.box_of(self._q(q))
        J = taylor.Model.of_kernel(self.programs["jacobian"], centre, dims, box)
        M = taylor.Model.of_kernel(self.programs["inertia"], centre, dims, box)
        # their remainders as variables: M^-1 carries them by its true derivative, not |M^-1| |dM| |M^-1|
        J, M = taylor.models_with_noise([J, M])
        Kr0, Dr = self._reduced_form(J, M, exact(0.0), position=True)
        Kr1, _ = self._reduced_form(J, M, exact(1.0), position=False)
        # each entry's uncertainty a variable of its own: the characteristic polynomial's
        # coefficients are sums of products of the entries, whose magnitudes would add up
        return taylor.models_with_noise([Kr0, Kr1, Dr])

    def _reduced_form(self, J, M, k, position: bool):
        """(Kr, Dr) as models from those of J and M: the algebra of :meth:`reduced`, each product
        and inverse of :mod:`taylor` (which proves every inverse over the box). ``position``
        False leaves the gains out (Kr is then the spring's part alone, Dr 0)."""
        nt, rows = self.nt, self.rows
        Psel = self._selected_projection(J)
        E = self._selected_among_rows()
        Kp = matrix(np.diag(-self.kp if position else 0 * self.kp).tolist())
        Kv = matrix(np.diag(-self.kv if position else 0 * self.kv).tolist())
        stiffness, damping = Psel.scaled(Kp, E), Psel.scaled(Kv, E)
        if self.spring is not None:
            W = np.eye(nt) + (np.eye(nt) - self.S) @ np.diag(self.kf)
            WE = from_numpy((W @ self.spring)[:, rows]) * k  # W K_e[:, rows]
            stiffness = stiffness - J.transpose().scaled(right=WE)
        C = J.rows(rows)
        (C @ C.transpose()).inverse(self._rows_name())  # proves C of full row rank over the box
        Mi = M.inverse("M, the inertia")
        return C @ (Mi @ stiffness), C @ (Mi @ damping)

    def sampled(self, q, k, period: float, delay: int, scale=None):
        """(the :class:`Sampled` enclosure of Phi, (omega, sigma)): the discrete closed loop of the
        runtime's poles_sampled (the library's "Sampled"; kd = ki = 0, no force filter,
        f_des = 0) in joint coordinates, for every q in the balls and k in its ball, state
        (dq, dq' / omega, tau_(k-1) / sigma) (delay 1) or (dq, dq' / omega) (delay 0); omega,
        sigma powers of 2 (exact: a similarity), from the midpoints unless given.

        Plant: M dq'' = tau - (G + J^T Ke J) dq, G = held_stiffness (gravity computed at the sample
        and held), under a zero-order hold of tau: [[Phi_p, Gamma], [0, I]] = exp([[A_p, B], [0, 0]] h)
        by Arb's arb_mat.exp (inclusion isotone: it encloses the exponential of every matrix in the
        balls). Controller: tau_k = (G - Kp T - J^T F diag(kf) Ke J) dq_k - Kv T dq'_k, each term a
        generator kernel (closed_loop; contact_stiffness with S = I, which leaves -J^T Ke' J, at
        Ke' = Ke for the spring and Ke' = F diag(kf) Ke for the force feedback). Delay 0: Phi =
        Phi_p + Gamma Dc; delay 1: [[Phi_p, Gamma], [Dc, 0]]. Nothing is removed: its eigenvalues
        are the library's poles when the loop has no uncontrolled subspace (certify proves it:
        the rows ``rows`` of J square and invertible over the box, certify.structural).

        Over a box, also in the mean-value form: Phi's derivative along each boxed q_j and k,
        enclosed over the box (the product rule, d(M^-1) = -M^-1 dM M^-1, and the exponential's
        derivative along Y as the upper right block of exp([[X, Y], [0, X]])), so that the
        certificate's residual can be centred too (certify._stein_residual)."""
        flint = require()
        if len(self.rows) != self.nq:  # a structural subspace at every point: certify.structural refuses it
            raise NotProven("the sampled loop has a structural subspace (fewer Jacobian rows than joints)")
        q = self._q(q)
        dims = [j for j in range(self.nq) if not q[j, 0].rad().is_zero()]
        wide_k = self.spring is not None and not k.rad().is_zero()
        Phi, slopes, scale = self._sampled_jet(q, k, period, delay, dims, wide_k, scale)
        if not slopes:
            return Sampled(Phi, Phi, [], []), scale
        centre = flint.arb_mat(self.nq, 1)
        for j in range(self.nq):
            centre[j, 0] = flint.arb(q[j, 0].mid())
        kc = None if k is None else flint.arb(k.mid())
        Phi_c, _, _ = self._sampled_jet(centre, kc, period, delay, [], False, scale)
        deltas = [q[j, 0] - centre[j, 0] for j in dims] + ([k - kc] if wide_k else [])
        centred = Phi_c
        for slope, delta in zip(slopes, deltas):
            centred = centred + slope * delta
        variables = [*dims, "k"][: len(slopes)]
        return Sampled(narrower(Phi, centred), Phi_c, list(zip(slopes, deltas)), variables), scale

    def sampled_model(self, q, k, period: float, delay: int, scale=None):
        """(Phi as a :class:`taylor.Model`, (omega, sigma)): the loop of :meth:`sampled` over the
        box of q (balls) and k (a ball), in second-order Taylor models whose variables are the
        boxed joints' offsets and k - k_c (k_c k's midpoint), then noise variables: the same
        algebra, each kernel walked on models, M^-1 and the projection's inverse by
        :meth:`taylor.Model.inverse` (proven over the box), the hold by :meth:`taylor.Model.exp`."""
        if len(self.rows) != self.nq:  # a structural subspace at every point: certify.structural refuses it
            raise NotProven("the sampled loop has a structural subspace (fewer Jacobian rows than joints)")
        n, nt, sel = self.nq, self.nt, self.selected
        dims, centre, box = taylor.box_of(self._q(q))
        wide_k = self.spring is not None and not k.rad().is_zero()
        kc = None if k is None else float(k.mid())
        if wide_k:
            box = taylor.Box.of([*box.deltas, k - exact(kc)])
        qm = taylor.Model.of_q(centre, dims, box)
        J, M = (taylor.call(self.programs[name], [qm])[0] for name in ("jacobian", "inertia"))
        J, M = taylor.models_with_noise([J, M])
        box = J.box
        qm = qm.on(box)
        constant = lambda X: taylor.Model.constant(X, box)  # noqa: E731
        (G,) = taylor.call(self.programs["held_stiffness"], [qm, constant(np.zeros((nt, 1)))])
        C = J.rows(self.rows)
        (C @ C.transpose()).inverse(self._rows_name())  # square (r = NQ) and invertible over the box: no V_n
        pick = np.zeros((len(sel), nt))
        pick[range(len(sel)), sel] = 1
        P = self._selected_projection(J).scaled(right=from_numpy(pick))
        kp, kv = (constant(x.reshape(-1, 1)) for x in (self.kp, self.kv))
        K, D = taylor.call(self.programs["closed_loop"], [qm, P, kp, kv])
        plant, position = -G, G + K
        if self.spring is not None:
            spring, feedback = self._contact_models(qm, kc, len(dims) if wide_k else None)
            plant, position = plant + spring, position + feedback
        Mi = M.inverse("M, the inertia")
        A21 = Mi @ plant
        omega, sigma = scale or _scale(mid(A21.centre), mid(position.centre), mid(D.centre))
        w, s = exact(omega), exact(sigma)
        X = taylor.Model.blocks(
            3 * n,
            3 * n,
            [(constant(np.eye(n) * omega), 0, n), (A21.times(1 / w), n, 0), (Mi.times(s / w), n, 2 * n)],
            box,
        ).times(exact(period))
        hold = X.exp()
        Phi_p, Gamma = hold.block(0, 2 * n, 0, 2 * n), hold.block(0, 2 * n, 2 * n, 3 * n)
        Dc = taylor.Model.blocks(n, 2 * n, [(position.times(1 / s), 0, 0), (D.times(w / s), 0, n)], box)
        if delay == 0:
            Phi = Phi_p + Gamma @ Dc
        else:
            Phi = taylor.Model.blocks(3 * n, 3 * n, [(Phi_p, 0, 0), (Gamma, 0, 2 * n), (Dc, 2 * n, 0)], box)
        return Phi, (omega, sigma)

    def _contact_models(self, q, kc: float, variable: int | None):
        """-J^T K_e' J (contact_stiffness with S = I) as models over q's box, at K_e' = k E (the
        spring) and k F diag(kf) E (the force feedback), k = kc + the box's variable ``variable``
        (None: k is kc, exact)."""
        box, nt = q.box, self.nt
        k = taylor.Scalar.constant(kc, box) if variable is None else taylor.Scalar.variable(kc, variable, box)
        eye, unused = taylor.Model.constant(np.eye(nt), box), taylor.Model.constant(np.zeros((nt, 1)), box)
        out = []
        for pattern in (self.spring, (np.eye(nt) - self.S) @ np.diag(self.kf) @ self.spring):
            entries = {(i, j): k.times(exact(pattern[i, j])) for i, j in zip(*np.nonzero(pattern))}
            Ke = taylor.Model.of_entries(nt, nt, entries, box)
            out += taylor.call(self.programs["contact_stiffness"], [q, eye, unused, Ke])
        return out

    def _selected_among_rows(self):
        """The 0/1 matrix (|S| x len(rows)) that picks S's rows among :attr:`rows`."""
        rows = self.rows
        E = require().arb_mat(len(self.selected), len(rows))
        for a, i in enumerate(self.selected):
            E[a, rows.index(i)] = 1
        return E

    def _rows_name(self) -> str:
        names = ", ".join(self.task[i] if self.task else str(i + 1) for i in self.rows)
        return f"C C^T (C the Jacobian's rows {names}, which the loop acts on)"

    def _selected_projection(self, J):
        """P's columns of S's rows (NQ x |S|) as a model, from J's (every inverse proven over the box)."""
        nq, nt, sel = self.nq, self.nt, self.selected
        if self.formulation == "min_norm":
            B = J.rows(sel)
            return B.transpose() @ (B @ B.transpose()).inverse("S J (B B^T, B the selected rows of J)")
        if self.formulation == "original" and nq == nt:
            return J.inverse("J").columns(sel)
        if self.formulation == "original" and nq > nt:
            return (J.transpose() @ (J @ J.transpose()).inverse("J J^T")).columns(sel)
        raise NotImplementedError(f"the {self.formulation} formulation is not enclosed here")

    def _sampled_jet(self, q, k, period, delay, dims, wide_k, scale):
        """(Phi, [dPhi/dq_j for j in dims] (+ [dPhi/dk] if wide_k), (omega, sigma)) over the balls."""
        flint = require()
        n, nt, sel = self.nq, self.nt, self.selected
        J, dJ = self._with_slopes("jacobian", q, dims)
        full_row_rank(_pick(J, self.rows))  # square (r = NQ) and invertible over the box: no V_n
        M, dM = self._with_slopes("inertia", q, dims)
        G, dG = self._with_slopes("held_stiffness", q, dims, flint.arb_mat(nt, 1))
        Psel, dPsel = self._projection_jet(J, dJ)
        P = flint.arb_mat(n, nt)
        for a, i in enumerate(sel):
            for j in range(n):
                P[j, i] = Psel[j, a]
        kp, kv = from_numpy(self.kp.reshape(-1, 1)), from_numpy(self.kv.reshape(-1, 1))
        zero, extra = flint.arb_mat(n, n), [{}] if wide_k else []  # k: a tangent of its own
        units = []
        for j in dims:
            e = flint.arb_mat(n, 1)
            e[j, 0] = 1
            units.append(e)
        dP = []
        for d in dPsel:  # dP/dq_j in P's shape
            X = flint.arb_mat(n, nt)
            for a, i in enumerate(sel):
                for j in range(n):
                    X[j, i] = d[j, a]
            dP.append(X)
        (K, D), (dK, dD) = self._kernel_jet(
            "closed_loop", (q, P, kp, kv), [{0: e, 1: d} for e, d in zip(units, dP)] + extra
        )
        plant, position = -G, G + K
        dG = [*dG, *([zero] * len(extra))]
        dM = [*dM, *([zero] * len(extra))]
        d_plant = [-g for g in dG]
        d_position = [g + x for g, x in zip(dG, dK)]
        d_damping = dD
        if self.spring is not None:
            eye, unused = identity(nt), flint.arb_mat(nt, 1)
            E = from_numpy(self.spring)
            Fk = from_numpy((np.eye(nt) - self.S) @ np.diag(self.kf) @ self.spring)
            # -J^T Ke' J (contact_stiffness with S = I) at Ke' = k E and k Fk, along q_j and k
            (spring,), (d_spring,) = self._kernel_jet(
                "contact_stiffness", (q, eye, unused, E * k), [{0: e} for e in units] + [{3: E}] * len(extra)
            )
            (feedback,), (d_feedback,) = self._kernel_jet(
                "contact_stiffness",
                (q, eye, unused, Fk * k),
                [{0: e} for e in units] + [{3: Fk}] * len(extra),
            )
            plant, position = plant + spring, position + feedback
            d_plant = [x + y for x, y in zip(d_plant, d_spring)]
            d_position = [x + y for x, y in zip(d_position, d_feedback)]
        Mi = arb_solve(M, identity(n))
        dMi = [-(Mi * dm * Mi) for dm in dM]
        A21 = Mi * plant
        dA21 = [dmi * plant + Mi * dp for dmi, dp in zip(dMi, d_plant)]
        omega, sigma = scale or _scale(mid(A21), mid(position), mid(D))
        w, s, h = exact(omega), exact(sigma), exact(period)

        def augmented(a21, mi, velocity=True):  # [[0, w I, 0], [A21 / w, 0, Mi s / w], [0, 0, 0]] h
            X = flint.arb_mat(3 * n, 3 * n)
            if velocity:
                _place(X, identity(n) * w, 0, n)
            _place(X, a21 * (1 / w), n, 0)
            _place(X, mi * (s / w), n, 2 * n)
            return X * h

        def controller(pos, damp):  # tau_k / sigma from (dq, dq' / omega)
            C = flint.arb_mat(n, 2 * n)
            _place(C, pos * (1 / s), 0, 0)
            _place(C, damp * (w / s), 0, n)
            return C

        def loop(Ez, Dc, Ez_value=None, Dc_value=None):  # Phi from the hold's blocks and Dc (or slopes)
            m = 2 * n
            Phi_p, Gamma = _block(Ez, 0, m, 0, m), _block(Ez, 0, m, m, 3 * n)
            if delay == 0:
                if Ez_value is None:
                    return Phi_p + Gamma * Dc
                return Phi_p + Gamma * Dc_value + _block(Ez_value, 0, m, m, 3 * n) * Dc
            out = flint.arb_mat(3 * n, 3 * n)
            _place(out, Phi_p, 0, 0)
            _place(out, Gamma, 0, m)
            _place(out, Dc, m, 0)
            return out

        X = augmented(A21, Mi)
        Ez = X.exp()
        Dc = controller(position, D)
        Phi = loop(Ez, Dc)
        slopes = []
        for da, dmi, dp, dd in zip(dA21, dMi, d_position, d_damping):
            Y = augmented(da, dmi, velocity=False)
            big = flint.arb_mat(6 * n, 6 * n)
            _place(big, X, 0, 0)
            _place(big, Y, 0, 3 * n)
            _place(big, X, 3 * n, 3 * n)
            dEz = _block(big.exp(), 0, 3 * n, 3 * n, 6 * n)  # the derivative of exp at X along Y
            slopes.append(loop(dEz, controller(dp, dd), Ez, Dc))
        return Phi, slopes, (omega, sigma)


def _scale(A21: np.ndarray, position: np.ndarray, damping: np.ndarray) -> tuple[float, float]:
    """(omega, sigma), powers of 2: omega ~ sqrt(||A21||), so that dq and dq' / omega are of one
    size, sigma ~ ||tau_k|| per unit of that state, so that tau / sigma is too."""
    omega = 2.0 ** round(0.5 * math.log2(max(1.0, float(np.linalg.norm(A21, 2)))))
    gain = np.hstack([position, omega * damping])
    return omega, 2.0 ** round(math.log2(max(1.0, float(np.linalg.norm(gain, 2)))))


@dataclass
class Sampled:
    """The sampled loop's Phi over a box: ``value`` (the narrower of the plain and the centred
    enclosure), ``centre`` (Phi at the box's midpoint, thin balls) and ``slopes``, (dPhi/dx
    enclosed over the box, x - c) per boxed variable: Phi(x) - Phi(c) lies in sum slope (x - c);
    ``variables`` names them (a joint's index, or "k")."""

    value: object
    centre: object
    slopes: list
    variables: list = ()


def _place(target, block, r0: int, c0: int) -> None:
    for i in range(block.nrows()):
        for j in range(block.ncols()):
            target[r0 + i, c0 + j] = block[i, j]


def _block(X, r0: int, r1: int, c0: int, c1: int):
    return matrix([[X[i, j] for j in range(c0, c1)] for i in range(r0, r1)])


def _pick(X, which):
    """Rows ``which`` of the ball matrix X."""
    return matrix([[X[i, j] for j in range(X.ncols())] for i in which])


def narrower(plain, centred):
    """Two enclosures of one matrix, entry by entry the narrower (both contain the true value,
    so either is an enclosure): ``centred``, updated in place and returned."""
    for r in range(plain.nrows()):
        for c in range(plain.ncols()):
            if plain[r, c].rad() < centred[r, c].rad():
                centred[r, c] = plain[r, c]
    return centred


def scaled(Kr, Dr, omega: float, velocity: bool = True):
    """[[0, omega I], [Kr / omega, Dr]]: Ar in the coordinates (z, z' / omega), exact for omega a
    power of 2, so the stiff and the slow parts of the state are of one size. ``velocity``
    False leaves out omega I (Ar's derivative in q, from those of Kr and Dr)."""
    r = Kr.nrows()
    w = exact(omega)
    top = identity(r) * w if velocity else require().arb_mat(r, r)
    return _blocks(require().arb_mat(r, r), top, Kr * (1 / w), Dr)


def loop(arm, formulation: str, S, kp, kv, kf=None, spring=None) -> Loop:
    """The :class:`Loop` of an arm from the generator's own kernels (hybridgen.symbolic)."""
    from ..symbolic import kernels, model

    if formulation not in contract.LABELS:
        raise ValueError(f"unknown formulation {formulation!r}")
    functions = {f.name(): f for _, f in kernels.functions(model.build(arm))}
    # the inputs that carry a box's width: q, the projection map P, the spring K_e
    variable = {
        "jacobian": (0,),
        "inertia": (0,),
        "closed_loop": (0, 1),
        "contact_stiffness": (0, 3),
        "held_stiffness": (0,),  # the sampled loop's (f_des = 0)
    }
    programs = {name: Kernel(functions[name], inputs) for name, inputs in variable.items()}
    kf = np.zeros(arm.nt) if kf is None else np.asarray(kf, dtype=float)
    # k enters the loop only through contact_stiffness's K_e: no other kernel takes K_e, and Kc
    # is affine in k on its graph; then Kr is affine in k and Dr free of it (certify's k-ends).
    affine = spring is not None and (
        all("Ke" not in functions[name].name_in() for name in variable if name != "contact_stiffness")
        and affine_in_k(functions["contact_stiffness"], spring)
    )
    return Loop(
        programs,
        arm.nq,
        arm.nt,
        formulation,
        np.asarray(S, float),
        np.asarray(kp, float),
        np.asarray(kv, float),
        kf,
        None if spring is None else np.asarray(spring, float),
        affine,
        tuple(arm.task),
    )
