"""Second-order Taylor models over a box of q, and of k for the sampled loop (docs/certify.md,
"The Hurwitz test", "The sampled-data loop").

A model of f over the box Q (centre c, d_j = q_j - c_j; k - k_c is a variable like a joint) is

    f(q) in C + sum_j G_j d_j + sum_(j <= l) H_jl d_j d_l      for every q in Q,

with C, G_j, H_jl balls (scalars or matrices): for every q there are C' in C, G_j' in G_j,
H_jl' in H_jl with equality. G and H are the derivatives at c, tight balls; C's radius carries
everything of third order and the rounding. Every operation keeps that claim:

- a sum adds the parts; a product keeps every term of degree <= 2 exactly (C C', C G_j' +
  G_j C', C H_jl' + H_jl C' + G_j G_l' + G_l G_j') and bounds the rest, (sum G d)(sum H' d d) +
  (sum H d d)(sum G' d) + (sum H d d)(sum H' d d), entrywise by the magnitudes of those parts
  over the box, into C's radius;
- a function of a scalar model x = x0 + u (u its terms of degree >= 1), f(x) = f(x0) + f'(x0) u +
  f''(x0) u^2 / 2 + f'''(xi) u^3 / 6, with f, f', f'' enclosed on the ball x0 and |f'''| bounded
  over x's whole range (sin and cos: 1);
- an inverse expands about the midpoint Xm of its centre (exact floats), after preconditioning
  both sides by Xm's SVD so that Xm is near I: with N = Xm^-1 (X - Xm),
  X^-1 = (I - N + N^2) Xm^-1 - N^3 (I + N)^-1 Xm^-1, and with F >= |N| entrywise and
  ||F||_inf < 1 proven, |(I + N)^-1| <= (I - F)^-1 (Neumann): the last term is bounded by
  F^3 (I - F)^-1 |Xm^-1|. ||F||_inf < 1 proves X invertible at every point of the box;
  otherwise :class:`balls.NotProven`.

The kinematics and the inertia are modelled by walking the generator's CasADi graphs (the same
algorithm as the C) with these models. A first-order form whose remainder is a box-wide bound
(the mean-value forms of :mod:`balls`) loses the correlation of second-order terms: through the
Panda's M^-1 (cond 500) and the Hurwitz determinants (whose terms cancel by two orders of
magnitude) that stopped the test at boxes of 3e-4 rad; with second-order models the remainders
are of third order in the box's width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property

import casadi as ca
import numpy as np

from . import balls


@cache
def _zero():
    """The exact 0 (arb values are immutable: one serves every model)."""
    return balls.exact(0.0)


def _spread(x):
    """A ball containing [-|x|, |x|] for every value of the ball x."""
    u = x.abs_upper()
    return u.union(-u)


def _magnitude(A):
    """Entrywise upper bounds of |A| (balls >= 0)."""
    out = balls.require().arb_mat(A.nrows(), A.ncols())
    for i in range(A.nrows()):
        for j in range(A.ncols()):
            out[i, j] = A[i, j].abs_upper()
    return out


@dataclass(frozen=True)
class Box:
    """The variables of the models of one box: the boxed joints' offsets d_j = q_j - c_j (and
    k - k_c where k is one: balls around 0; the first ``joints`` of ``deltas``, called joints
    here), then any noise variables e_i in [-1, 1]
    (:func:`with_noise`), which enter linearly only; the products d_j d_l of the joints (j <= l,
    d_j^2 as [0, r_j^2]) and the pairs' order."""

    deltas: tuple
    joints: int
    pairs: tuple
    products: tuple

    @staticmethod
    def of(deltas) -> "Box":
        deltas = tuple(deltas)
        pairs = tuple((j, m) for j in range(len(deltas)) for m in range(j, len(deltas)))
        products = []
        for j, m in pairs:
            if j == m:
                square = deltas[j].abs_upper() ** 2
                products.append(balls.require().arb(0).union(square))
            else:
                products.append(deltas[j] * deltas[m])
        return Box(deltas, len(deltas), pairs, tuple(products))

    def with_noise(self, count: int) -> "Box":
        unit = balls.interval(-1.0, 1.0)
        return Box(self.deltas + (unit,) * count, self.joints, self.pairs, self.products)


def _rounded(x) -> tuple:
    """(the float nearest x's midpoint, exact; an upper bound of |x - it| over the ball)."""
    f = balls.exact(float(x.mid()))
    return f, (x - f).abs_upper()


def _lifted(centre, slopes: tuple, curvature: tuple, old: Box, box: Box, variable: int):
    """One coefficient's (centre, slopes, curvature) on ``box`` (``old`` plus noise variables):
    every ball replaced by its rounded midpoint, and what that left out (its radius, the
    rounding, times the variable's range) carried by the noise variable ``variable``'s slope."""
    zero = balls.exact(0.0)
    centre, spread = _rounded(centre)
    out_slopes = [zero] * len(box.deltas)
    for j, (g, d) in enumerate(zip(slopes, old.deltas)):
        out_slopes[j], deviation = _rounded(g)
        spread += deviation * d.abs_upper()
    out_curvature = []
    for h, p in zip(curvature, old.products):
        h, deviation = _rounded(h)
        out_curvature.append(h)
        spread += deviation * p.abs_upper()
    if not spread.is_zero():
        out_slopes[variable] = balls.exact(balls._up(spread))
    return centre, out_slopes, out_curvature


def with_noise(scalars: list) -> list:
    """The same scalars on a box with one new variable e_i in [-1, 1] per scalar, whose slope
    rho_i carries everything the scalar's balls left uncertain (rho_i >= rad C + sum_j rad G_j
    |d_j| + sum rad H |d d|, with the rounding of C, G, H to their exact float midpoints). The
    claim holds for every q and e, so for the e_i that q makes; a function of the scalars (a
    Hurwitz determinant, whose terms cancel by orders of magnitude) then carries each one's
    uncertainty through its true derivative instead of the sum of its terms' magnitudes."""
    if not scalars:
        return []
    old = scalars[0].box
    box = old.with_noise(len(scalars))
    n = len(old.deltas)
    out = []
    for i, x in enumerate(scalars):
        centre, slopes, curvature = _lifted(x.centre, x.slopes, x.curvature, old, box, n + i)
        out.append(Scalar(centre, tuple(slopes), tuple(curvature), box))
    return out


def models_with_noise(models: list) -> list:
    """:func:`with_noise` for matrices: one noise variable per entry that is not exactly 0 (an exact
    zero stays one: the structure the Hurwitz test relies on)."""
    flint = balls.require()
    old = models[0].box
    entries = [(a, i, j) for a, X in enumerate(models) for i in range(X.shape[0]) for j in range(X.shape[1])]
    entries = [(a, i, j) for a, i, j in entries if not models[a].entry(i, j).is_zero()]
    box = old.with_noise(len(entries))
    n = len(old.deltas)
    out = []
    for a, X in enumerate(models):
        C = flint.arb_mat(*X.shape)
        G = [flint.arb_mat(*X.shape) for _ in box.deltas]
        H = [flint.arb_mat(*X.shape) for _ in box.pairs]
        for variable, (b, i, j) in enumerate(entries, start=n):
            if b != a:
                continue
            x = X.entry(i, j)
            C[i, j], slopes, curvature = _lifted(x.centre, x.slopes, x.curvature, old, box, variable)
            for M, v in zip(G, slopes):
                M[i, j] = v
            for M, v in zip(H, curvature):
                M[i, j] = v
        out.append(Model(C, tuple(G), tuple(H), box))
    return out


def _higher(lq_a, le_a, qq_a, lq_b, le_b, qq_b):
    """A bound of u_a u_b - (sum_joints G d)_a (sum_joints G d)_b, u the terms of degree >= 1 (the
    part of a product a model does not keep): lq (u_a's terms in the joints) times the noise and
    quadratic terms of b, plus a's noise and quadratic terms times all of u_b; magnitudes."""
    return lq_a * (le_b + qq_b) + (le_a + qq_a) * (lq_b + le_b + qq_b)


# ------------------------------------------------------------------ scalars and matrices
@dataclass(frozen=True)
class _Terms:
    """What scalars and matrices share: ``centre``, ``slopes`` (one per variable of the box),
    ``curvature`` (one per pair of joints), ``box``; sums, and the terms a product keeps."""

    centre: object
    slopes: tuple
    curvature: tuple
    box: Box

    def _with(self, centre, slopes, curvature):
        return type(self)(centre, tuple(slopes), tuple(curvature), self.box)

    def _zero(self):
        raise NotImplementedError

    def linear(self, first: int = 0, last: int | None = None):
        """sum_j G_j d_j over the box, for the variables first .. last - 1 (all by default)."""
        total = self._zero()
        for g, d in list(zip(self.slopes, self.box.deltas))[first:last]:
            total += g * d
        return total

    def quadratic(self):
        total = self._zero()
        for h, p in zip(self.curvature, self.box.products):
            total += h * p
        return total

    def _parts(self) -> tuple:
        """The linear terms in the joints, in the noise variables, the quadratic terms."""
        n = self.box.joints
        return self.linear(0, n), self.linear(n), self.quadratic()

    def _same_box(self, other) -> None:
        if other.box is not self.box:  # their variables would not line up
            raise ValueError("models of two different boxes combined")

    def __add__(self, other):
        self._same_box(other)
        return self._with(
            self.centre + other.centre,
            (a + b for a, b in zip(self.slopes, other.slopes)),
            (a + b for a, b in zip(self.curvature, other.curvature)),
        )

    def __sub__(self, other):
        return self + (-other)

    def __neg__(self):
        return self._with(-self.centre, (-a for a in self.slopes), (-a for a in self.curvature))

    def times(self, x):
        """By a ball x (no terms of its own)."""
        return self._with(self.centre * x, (a * x for a in self.slopes), (a * x for a in self.curvature))

    def on(self, box: Box):
        """The same model on ``box``, this model's box with noise variables added (Box.with_noise),
        along which it does not move."""
        old = self.box
        n = len(old.deltas)
        if box.products is not old.products or any(a is not b for a, b in zip(box.deltas, old.deltas)):
            raise ValueError("a model moved to a box that does not extend its own")
        zero = self._zero()
        return type(self)(self.centre, self.slopes + (zero,) * (len(box.deltas) - n), self.curvature, box)

    def _product(self, other, centre):
        """The model of self times other (the product of each pair of parts in that order),
        ``centre`` the product of the centres widened by the terms of degree >= 3."""
        self._same_box(other)
        a, b = self, other
        slopes = [a.centre * y + x * b.centre for x, y in zip(a.slopes, b.slopes)]
        curvature = []
        for (j, m), ha, hb in zip(a.box.pairs, a.curvature, b.curvature):
            cross = a.slopes[j] * b.slopes[m]
            if j != m:
                cross += a.slopes[m] * b.slopes[j]
            curvature.append(a.centre * hb + ha * b.centre + cross)
        return self._with(centre, slopes, curvature)


@dataclass(frozen=True)
class Scalar(_Terms):
    """A scalar model: ``centre`` (arb), ``slopes`` (arb per variable), ``curvature`` (arb per
    pair of :attr:`Box.pairs`)."""

    @staticmethod
    def constant(value, box: Box) -> "Scalar":
        x = value if isinstance(value, balls.require().arb) else balls.exact(value)
        zero = balls.exact(0.0)
        return Scalar(x, (zero,) * len(box.deltas), (zero,) * len(box.pairs), box)

    @staticmethod
    def variable(centre: float, j: int, box: Box) -> "Scalar":
        """q_j = c_j + d_j."""
        zero, one = balls.exact(0.0), balls.exact(1.0)
        slopes = tuple(one if i == j else zero for i in range(len(box.deltas)))
        return Scalar(balls.exact(centre), slopes, (zero,) * len(box.pairs), box)

    def one(self) -> "Scalar":
        return Scalar.constant(1.0, self.box)

    def _zero(self):
        return _zero()

    def enclosure(self):
        """The value over the whole box."""
        return self.centre + self.linear() + self.quadratic()

    def is_zero(self) -> bool:
        return self.centre.is_zero() and all(x.is_zero() for x in self.slopes + self.curvature)

    @cached_property
    def _bounds(self) -> tuple:
        """Upper bounds of |_parts()| over the box (a scalar enters many products: a determinant's
        entries and minors)."""
        return tuple(x.abs_upper() for x in self._parts())

    def __mul__(self, other: "Scalar") -> "Scalar":
        centre = self.centre * other.centre
        higher = _higher(*self._bounds, *other._bounds)
        return self._product(other, centre if higher.is_zero() else centre + _spread(higher))

    def apply(self, f, f1, f2, f3_bound) -> "Scalar":
        """f(x) from f, f', f'' (of a ball) and f3_bound(range) >= |f'''| over the range."""
        x0 = self.centre
        u = self._with(balls.exact(0.0), self.slopes, self.curvature)
        u2 = u * u
        spread = u.enclosure()
        out = u.times(f1(x0)) + u2.times(f2(x0) * balls.exact(0.5))
        rest = f3_bound(x0 + spread) * spread.abs_upper() ** 3 / 6
        return out._with(out.centre + f(x0) + _spread(rest), out.slopes, out.curvature)


def _bounded(value: float):
    return lambda _range: balls.exact(value)


def _inverse(x: Scalar) -> Scalar:
    if (x.enclosure()).contains(0):
        raise balls.NotProven("a division by a quantity that may be 0 over the box")
    return x.apply(lambda a: 1 / a, lambda a: -1 / a**2, lambda a: 2 / a**3, lambda r: (6 / r**4).abs_upper())


_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a * _inverse(b),
}
_UNARY = {
    ca.OP_ASSIGN: lambda a: a,
    ca.OP_NEG: lambda a: -a,
    ca.OP_SQ: lambda a: a * a,
    ca.OP_TWICE: lambda a: a + a,
    ca.OP_INV: _inverse,
    ca.OP_SIN: lambda a: a.apply(lambda x: x.sin(), lambda x: x.cos(), lambda x: -x.sin(), _bounded(1.0)),
    ca.OP_COS: lambda a: a.apply(lambda x: x.cos(), lambda x: -x.sin(), lambda x: -x.cos(), _bounded(1.0)),
}


def call(kernel: balls.Kernel, args: list) -> list:
    """A kernel's outputs as models over the box, from a :class:`Model` of each input (of the
    input's shape; the box of the first)."""
    program = kernel.value
    inputs = [[X.entry(r, c) for r, c in nz] for X, (_, _, nz) in zip(args, program.inputs)]
    box = args[0].box
    out = []
    for values, (rows, cols, nz) in zip(walk(program, inputs), program.outputs):
        entries = {rc: v for rc, v in zip(nz, values) if v is not None}
        out.append(Model.of_entries(rows, cols, entries, box))
    return out


def walk(program: balls.Program, inputs: list) -> list:
    """A CasADi graph (its :class:`balls.Program`) evaluated on models: ``inputs`` per input a
    list of :class:`Scalar` per nonzero, in the input's nonzero order -> per output such a list
    (NotProven at an operation with no model here)."""
    box = inputs[0][0].box
    return program.run(inputs, lambda value: Scalar.constant(value, box), _BINARY, _UNARY)


# ------------------------------------------------------------------ matrices
@dataclass(frozen=True)
class Model(_Terms):
    """A matrix model: ``centre``, ``slopes`` and ``curvature`` as arb_mats (per variable, per
    pair of :attr:`Box.pairs`)."""

    @staticmethod
    def constant(X, box: Box) -> "Model":
        X = balls.from_numpy(X) if isinstance(X, np.ndarray) else X
        zero = balls.require().arb_mat(X.nrows(), X.ncols())
        return Model(X, (zero,) * len(box.deltas), (zero,) * len(box.pairs), box)

    @staticmethod
    def of_kernel(kernel: balls.Kernel, q_centre: np.ndarray, dims: list[int], box: Box, *rest) -> "Model":
        """A kernel's first output over the box, q its first input (``q_centre`` floats; the
        joints ``dims`` boxed, in the order of ``box``), ``rest`` its other inputs (exact)."""
        q = Model.of_q(q_centre, dims, box)
        return call(kernel, [q, *(Model.constant(x, box) for x in rest)])[0]

    @staticmethod
    def of_q(q_centre: np.ndarray, dims: list[int], box: Box) -> "Model":
        """q (NQ x 1) over the box: c_j + d_j for the boxed joints ``dims`` (box's first
        variables, in that order), the others exact."""
        entries = {(j, 0): Scalar.constant(float(x), box) for j, x in enumerate(q_centre)}
        for position, j in enumerate(dims):
            entries[j, 0] = Scalar.variable(float(q_centre[j]), position, box)
        return Model.of_entries(len(q_centre), 1, entries, box)

    @staticmethod
    def of_entries(rows: int, cols: int, entries: dict, box: Box) -> "Model":
        flint = balls.require()
        C = flint.arb_mat(rows, cols)
        G = [flint.arb_mat(rows, cols) for _ in box.deltas]
        H = [flint.arb_mat(rows, cols) for _ in box.pairs]
        for (r, c), v in entries.items():
            C[r, c] = v.centre
            for X, x in zip(G, v.slopes):
                X[r, c] = x
            for X, x in zip(H, v.curvature):
                X[r, c] = x
        return Model(C, tuple(G), tuple(H), box)

    @property
    def shape(self) -> tuple[int, int]:
        return self.centre.nrows(), self.centre.ncols()

    def entry(self, i: int, j: int) -> Scalar:
        return Scalar(
            self.centre[i, j],
            tuple(X[i, j] for X in self.slopes),
            tuple(X[i, j] for X in self.curvature),
            self.box,
        )

    def _zero(self):
        return balls.require().arb_mat(*self.shape)

    def enclosure(self):
        """The value over the whole box."""
        return self.centre + self.linear() + self.quadratic()

    def scaled(self, left=None, right=None) -> "Model":
        """left X right for exact (or ball) matrices: no terms of their own."""

        def apply(X):
            X = X if left is None else left * X
            return X if right is None else X * right

        return self._with(apply(self.centre), map(apply, self.slopes), map(apply, self.curvature))

    def transpose(self) -> "Model":
        t = lambda X: X.transpose()  # noqa: E731
        return self._with(t(self.centre), map(t, self.slopes), map(t, self.curvature))

    def rows(self, which: list[int]) -> "Model":
        pick = lambda X: balls._pick(X, which)  # noqa: E731
        return self._with(pick(self.centre), map(pick, self.slopes), map(pick, self.curvature))

    def columns(self, which: list[int]) -> "Model":
        return self.transpose().rows(which).transpose()

    def __matmul__(self, other: "Model") -> "Model":
        centre = self.centre * other.centre
        higher = _higher(*map(_magnitude, self._parts()), *map(_magnitude, other._parts()))
        for i in range(centre.nrows()):
            for j in range(centre.ncols()):
                if not higher[i, j].is_zero():
                    centre[i, j] += _spread(higher[i, j])
        return self._product(other, centre)

    def inverse(self, name: str = "a matrix of the loop") -> "Model":
        """X^-1 at every point of the box (NotProven, saying ``name``, unless every X there is
        proven invertible), preconditioned by the midpoint's SVD Xm = U Sigma V^T:
        X^-1 = R (L X R)^-1 L with L = Sigma^-1/2 U^T, R = V Sigma^-1/2 (exact floats), so that
        L X R is near I."""
        U, sigma, Vt = np.linalg.svd(balls.mid(self.centre))
        if not sigma[-1] > 0:
            raise balls.NotProven(f"{name} is singular at the box's centre")
        L = balls.from_numpy(np.diag(sigma**-0.5) @ U.T)
        R = balls.from_numpy(Vt.T @ np.diag(sigma**-0.5))
        return self.scaled(L, R)._near_identity_inverse(name).scaled(R, L)

    def _near_identity_inverse(self, name: str) -> "Model":
        flint = balls.require()
        n = self.shape[0]
        middle = balls.from_numpy(balls.mid(self.centre))  # exact floats
        eye = balls.identity(n)
        Yi = balls.arb_solve(middle, eye)
        N = self._with(
            Yi * (self.centre - middle), (Yi * G for G in self.slopes), (Yi * H for H in self.curvature)
        )
        F = _magnitude(N.enclosure())  # >= |N| entrywise at every point of the box
        for i in range(n):
            row = flint.arb(0)
            for j in range(n):
                row += F[i, j]
            if not row < 1:
                raise balls.NotProven(f"{name} is not proven invertible over the box")
        G = _magnitude(balls.arb_solve(eye - F, eye))  # >= (I - F)^-1 entrywise
        series = (Model.constant(eye, self.box) - N + N @ N).scaled(right=Yi)
        rest = F * F * F * G * _magnitude(Yi)
        centre = series.centre
        for i in range(n):
            for j in range(n):
                centre[i, j] += _spread(rest[i, j])
        return series._with(centre, series.slopes, series.curvature)

    def block(self, r0: int, r1: int, c0: int, c1: int) -> "Model":
        cut = lambda X: balls._block(X, r0, r1, c0, c1)  # noqa: E731
        return self._with(cut(self.centre), map(cut, self.slopes), map(cut, self.curvature))

    @staticmethod
    def blocks(rows: int, cols: int, placed: list, box: Box) -> "Model":
        """A rows x cols model of the blocks ``placed``, (Model, first row, first column) each,
        exactly 0 elsewhere."""
        flint = balls.require()
        zero = lambda: flint.arb_mat(rows, cols)  # noqa: E731
        out = Model(zero(), tuple(zero() for _ in box.deltas), tuple(zero() for _ in box.pairs), box)
        for X, r0, c0 in placed:
            X._same_box(out)
            balls._place(out.centre, X.centre, r0, c0)
            for target, part in zip(out.slopes + out.curvature, X.slopes + X.curvature):
                balls._place(target, part, r0, c0)
        return out

    def _zero_rows(self) -> list[bool]:
        rows, cols = self.shape
        parts = (self.centre, *self.slopes, *self.curvature)
        return [all(X[i, j].is_zero() for X in parts for j in range(cols)) for i in range(rows)]

    def exp(self) -> "Model":
        """exp(X) at every point of the box, by scaling and squaring: Y = X / 2^s (exact) with
        rho >= ||Y||_inf over the box at most 1/2, exp(Y) = sum_(i <= m) Y^i / i! (Horner, in
        models) plus the tail, ||sum_(i > m) Y^i / i!||_inf <= rho^(m+1) / (m+1)! / (1 - rho /
        (m + 2)), which bounds each of its entries (added to the centre's radius, except in the
        rows where X is exactly 0: they stay 0 in every power), then squared s times."""
        n = self.shape[0]
        magnitude = _magnitude(self.enclosure())
        row_sums = [sum((magnitude[i, j] for j in range(n)), balls.exact(0.0)) for i in range(n)]
        rho = max(row_sums, key=balls._up)
        s = max(0, math.ceil(math.log2(max(balls._up(rho), 1e-300) / 0.5)))
        Y = self.times(balls.exact(2.0**-s))
        rho = rho * balls.exact(2.0**-s)
        m, term = 1, rho
        while not term < 2.0**-64 or m < 4:
            m += 1
            term = term * rho / m
        tail = term * rho / (m + 1) / (1 - rho / (m + 2))
        eye = Model.constant(balls.identity(n), self.box)
        T = eye
        for i in range(m, 0, -1):
            T = eye + (Y @ T).times(balls.exact(1.0) / i)
        centre, zero = T.centre, self._zero_rows()
        for i in range(n):
            if not zero[i]:
                for j in range(n):
                    centre[i, j] += _spread(tail)
        T = T._with(centre, T.slopes, T.curvature)
        for _ in range(s):
            T = T @ T
        return T


def box_of(q) -> tuple[list[int], np.ndarray, Box]:
    """(the boxed joints (those with a radius), the centre c as floats (the balls' midpoints, rounded:
    any c works, d_j = q_j - c_j is a ball), the :class:`Box`) of a ball vector q."""
    dims = [j for j in range(q.nrows()) if not q[j, 0].rad().is_zero()]
    centre = np.array([float(q[j, 0].mid()) for j in range(q.nrows())])
    return dims, centre, Box.of(q[j, 0] - balls.exact(centre[j]) for j in dims)
