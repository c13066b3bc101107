"""The Routh-Hurwitz proof of a contact box of the continuous loop, for every k of its interval at
once (docs/certify.md, "The Hurwitz test").

In contact the reduced loop is Ar(q, k) = [[0, I], [Kr0(q) + k Kr1(q), Dr(q)]] (balls.Loop proves
Kr affine in k and Dr free of it on the generator's graphs, or refuses), so its characteristic
polynomial det(s I - Ar) = det(s^2 I - s Dr - Kr0 - k Kr1) is a polynomial in s and k whose
coefficients are polynomials in the entries of Kr0, Kr1 and Dr. Each entry is a second-order
Taylor model over the box of q (:mod:`taylor`), whose uncertainty is a noise variable of its own;
the coefficients b_m, formed by the models' products, are lifted again (:func:`_with_noise`)
before the Hurwitz determinants, so that their terms, which cancel by two orders of magnitude on
a 7-joint arm, carry each coefficient's uncertainty by its true derivative. An exact zero (a
column of Kr0, Dr or Kr1 that the selection or the spring leaves out) stays an exact zero through
every product, so a coefficient that is structurally 0 never multiplies a power of a stiff k
with a width. The sampled loop's Phi, a Taylor model of the hold's exponential
(:meth:`balls.Loop.sampled_model`), is decided the same way after the Moebius map: :func:`mobius`.

The decision, for the characteristic polynomial p(s) = s^n + b_1 s^(n-1) + ... + b_n (n = 2r),
each b_m and each Hurwitz determinant Delta_m a polynomial in k with coefficients enclosed over
the q-box:

- **stable** (Lienard-Chipart): every b_m > 0 and Delta_(n-1), Delta_(n-3), ... > 0 for every
  q in the box and k in its interval. Then every root of p has a negative real part at every
  point: the claim of a stable box.
- **unstable**: a coefficient b_m or a Hurwitz determinant Delta_m proven < 0 for every q and
  k. A polynomial whose roots are all in the open left half plane has every b_m and Delta_m > 0
  (Routh-Hurwitz); one whose roots are in the closed left half plane is the limit of those
  (shift its roots left by eps), so they are >= 0 there. So at every point some root has a
  positive real part, whether or not the number of them changes inside the box (a second mode
  crossing the axis in an unstable region).
- **constant**: b_n proven of one sign (nonzero) over the box, and either Delta_(n-1) too or the
  coefficients of the even or the odd part of p(i w) (as polynomials in w^2) all of one strict
  sign. A root crosses the imaginary axis only through 0 (b_n = 0) or as a pair +-i w, w > 0: a
  pair of roots with sum 0, so Delta_(n-1) = 0 by Orlando's formula (Delta_(n-1) =
  +-prod_(i<j) (l_i + l_j)), and a common positive root w^2 of both parts, which a part with
  coefficients of one sign has not (Descartes' rule of signs). The roots move continuously on
  the connected box, so the number in the right half plane is the same at every point. With
  the centre's poles enclosed in the right half plane (certify's counterexample) the box is
  **unstable**.

The sign of a polynomial in k over [k_lo, k_hi] (k > 0) is proven on the polynomial divided by
its lowest power of k, in the mean-value form in k on geometric halves of the interval (scalar
work, no matrix is enclosed again). No floating-point tolerance enters any decision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import balls, taylor

MAX_ROWS = 3  # r: the polynomial has degree 2r; its Hurwitz determinants are (2r - 1) square
# the sampled loop's state: Phi at most this square (a 3-joint arm at delay 1); the expansion of
# q(w) takes N 2^N products of its entries' models, ~1 s per box at N = 9
MAX_ORDER = 9
K_SPLITS = 12  # the depth of the geometric halving of k in a sign test (at most 2^12 pieces)
HINT_SPLITS = 6  # and of the pieces looked at for where to split k when the test failed


# A polynomial in (s, k): {(power of s, power of k): taylor.Scalar}, exact zeros left out.
def _add(p: dict, q: dict, sign: int = 1) -> dict:
    out = dict(p)
    for key, value in q.items():
        term = value if sign > 0 else -value
        out[key] = out[key] + term if key in out else term
    return {key: value for key, value in out.items() if not value.is_zero()}


def _mul(p: dict, q: dict) -> dict:
    out: dict = {}
    for (i, j), a in p.items():
        for (m, n), b in q.items():
            key, term = (i + m, j + n), a * b
            out[key] = out[key] + term if key in out else term
    return {key: value for key, value in out.items() if not value.is_zero()}


def _determinant(matrix: list[list[dict]], one) -> dict:
    """det of a square matrix of polynomials, by Laplace expansion along the rows, memoized on
    the set of columns left (n 2^n products instead of n!); ``one`` the constant 1 of the
    entries' kind."""
    n = len(matrix)
    unit = {(0, 0): one}
    memo: dict = {}

    def minor(row: int, columns: int) -> dict:
        if row == n:
            return unit
        if (row, columns) not in memo:
            total: dict = {}
            sign = 1
            for c in range(n):
                if columns & (1 << c):
                    if matrix[row][c]:
                        total = _add(total, _mul(matrix[row][c], minor(row + 1, columns & ~(1 << c))), sign)
                    sign = -sign
            memo[(row, columns)] = total
        return memo[(row, columns)]

    return minor(0, (1 << n) - 1)


def characteristic(parts: list) -> list[dict]:
    """det(s^2 I - s Dr - Kr0 - k Kr1) from (Kr0, Kr1, Dr) as :class:`taylor.Model` over one
    box: the coefficients b_0 .. b_n (b_m that of s^(n - m)), each {power of k: taylor.Scalar}."""
    K0, K1, D = parts
    r = K0.shape[0]
    one = taylor.Scalar.constant(1.0, K0.box)
    matrix = []
    for i in range(r):
        row = []
        for j in range(r):
            p = {(1, 0): -D.entry(i, j), (0, 0): -K0.entry(i, j), (0, 1): -K1.entry(i, j)}
            if i == j:
                p[(2, 0)] = one
            row.append({key: value for key, value in p.items() if not value.is_zero()})
        matrix.append(row)
    p = _determinant(matrix, one)
    n = 2 * r
    coefficients = [{} for _ in range(n + 1)]
    for (i, j), value in p.items():
        coefficients[n - i][j] = value
    return coefficients


def _with_noise(b: list[dict]) -> list[dict]:
    """The coefficients on :func:`taylor.with_noise`'s box: each one's uncertainty a variable of
    its own, so that the Hurwitz determinants (sums of products of the b_m that cancel by two
    orders of magnitude on the Panda) see it through their true derivatives."""
    keys = [(m, power) for m in range(1, len(b)) for power in sorted(b[m])]
    lifted = dict(zip(keys, taylor.with_noise([b[m][power] for m, power in keys])))
    if not lifted:
        return b
    one = next(iter(lifted.values())).one()
    return [{0: one}] + [{power: lifted[(m, power)] for power in sorted(b[m])} for m in range(1, len(b))]


def hurwitz_determinant(b: list[dict], m: int) -> dict:
    """Delta_m: the leading m x m minor of the Hurwitz matrix H[i][j] = b_(2j - i) (1-based),
    as {power of k: the coefficients' kind}."""
    n = len(b) - 1
    rows = []
    for i in range(1, m + 1):
        row = []
        for j in range(1, m + 1):
            index = 2 * j - i
            row.append({(0, power): v for power, v in b[index].items()} if 0 <= index <= n else {})
        rows.append(row)
    one = next(iter(b[0].values())).one()
    return {power: value for (_, power), value in _determinant(rows, one).items()}


def _positive(coefficients: dict, k_lo: float, k_hi: float, depth_limit: int = K_SPLITS) -> bool:
    """True only if sum_j g_j(q) k^j > 0 for every q in the box and every k in [k_lo, k_hi]
    (0 < k_lo): on the polynomial over k^(lowest power), each piece of a geometric halving of the
    interval (down to 2^-depth_limit of it) in the mean-value form in k at the piece's geometric
    midpoint c, where the value at c is the sum of the models g_j c^j enclosed over the box at
    once (so that the powers' correlated changes with q cancel), its slope in k from the g_j
    enclosed one by one."""
    if not coefficients:
        return False  # identically 0
    low = min(coefficients)
    models = {power - low: value for power, value in coefficients.items()}
    g = {power: value.enclosure() for power, value in models.items()}
    slope = {power - 1: power * value for power, value in g.items() if power > 0}

    def evaluate(poly: dict, k):
        total = balls.exact(0.0)
        for power, value in poly.items():
            total = total + value * k**power
        return total

    def at(c: float):
        total = None
        for power, value in models.items():
            term = value.times(balls.exact(c) ** power)
            total = term if total is None else total + term
        return total.enclosure()

    pieces = [(k_lo, k_hi, 0)]
    while pieces:
        a, b, depth = pieces.pop()
        k = balls.interval(a, b)
        plain = evaluate(g, k)
        if not plain > 0:
            c = math.sqrt(a * b)
            centred = at(c) + evaluate(slope, k) * (k - balls.exact(c))
            if not centred > 0:
                if depth >= depth_limit or a == b:
                    return False
                pieces += [(a, c, depth + 1), (c, b, depth + 1)]
    return True


def _proven_pieces(coefficients: dict, k_lo: float, k_hi: float) -> list[tuple]:
    """The pieces of [k_lo, k_hi] (of its geometric halving, down to 2^-HINT_SPLITS of it) on which
    sum_j g_j k^j > 0 is proven, as :func:`_positive` proves it, in order."""
    if not coefficients:
        return []
    out = []

    def visit(a: float, b: float, depth: int) -> None:
        if _positive(coefficients, a, b, depth_limit=0):
            out.append((a, b))
        elif depth < HINT_SPLITS:
            c = math.sqrt(a * b)
            visit(a, c, depth + 1)
            visit(c, b, depth + 1)

    visit(k_lo, k_hi, 0)
    return out


def _intersect(first: list[tuple], second: list[tuple]) -> list[tuple]:
    out = []
    for a, b in first:
        for c, d in second:
            lo, hi = max(a, c), min(b, d)
            if lo < hi:
                out.append((lo, hi))
    return sorted(out)


def k_split(b: list[dict], k_lo: float, k_hi: float) -> tuple[float, float] | None:
    """Where to cut [k_lo, k_hi] so that one side is a stiffness interval on which every
    condition of the Hurwitz test was proven, and that proven piece's share of the interval (of
    log k): floats, where to split, not a status; None if no piece of it was proven."""
    proven = [(k_lo, k_hi)]
    for _, g in _conditions(b):
        proven = _intersect(proven, _proven_pieces(g, k_lo, k_hi))
        if not proven:
            return None
    merged = [list(proven[0])]
    for a, c in proven[1:]:
        if a <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], c)
        else:
            merged.append([a, c])
    first, last = merged[0], merged[-1]

    def share(a: float, c: float) -> float:
        return math.log(c / a) / math.log(k_hi / k_lo)

    if first[0] == k_lo and first[1] < k_hi:
        return first[1], share(*first)
    if last[1] == k_hi and last[0] > k_lo:
        return last[0], share(*last)
    return (first[0], share(*first)) if first[0] > k_lo else None


def _conditions(b: list[dict]) -> list[tuple]:
    """Lienard-Chipart's conditions on b_0 s^n + ... + b_n, (name, {power of k: taylor.Scalar}) each to be
    proven > 0: every b_m, then Delta_(n-1), Delta_(n-3), ... down to Delta_3 (Delta_1 = b_1)."""
    n = len(b) - 1
    out = [(f"b_{m}", b[m]) for m in range(1, n + 1)]
    return out + [(f"Delta_{m}", hurwitz_determinant(b, m)) for m in range(n - 1, 2, -2)]


def _negated(coefficients: dict) -> dict:
    return {power: -value for power, value in coefficients.items()}


@dataclass(frozen=True)
class Verdict:
    """``status``: "stable", "unstable" (a root in the open right half plane at every point of the
    box), "constant" (the number of right-half-plane poles is the same over the whole box: the
    centre's decides) or "" (none of them); ``reason`` says what failed."""

    status: str
    reason: str = ""
    # where to split k, one side of it having passed every condition, and that side's share of
    # the interval (of log k)
    k_split: tuple[float, float] | None = None


def decide(loop, q, k_lo: float, k_hi: float) -> Verdict:
    """The Hurwitz verdict of the box (q balls) x [k_lo, k_hi], 0 < k_lo <= k_hi (in free space
    any such k; balls.NotProven when a rank or an inverse of the loop is not proven over the box)."""
    if not 0 < k_lo <= k_hi:  # the sign tests divide by the lowest power of k
        raise ValueError(f"the Hurwitz test needs 0 < k_lo <= k_hi, got [{k_lo}, {k_hi}]")
    parts = loop.parts_in_k(q)
    r = parts[0].shape[0]
    if r > MAX_ROWS:
        return Verdict("", f"the Hurwitz test is written for r <= {MAX_ROWS} rows (r = {r})")
    b = _with_noise(characteristic(parts))
    verdict = _verdict(b, k_lo, k_hi)
    if verdict.status or k_lo == k_hi:
        return verdict
    return Verdict(verdict.status, verdict.reason, k_split(b, k_lo, k_hi))


def _verdict(b: list[dict], k_lo: float, k_hi: float) -> Verdict:
    """Lienard-Chipart on b_0 s^n + ... + b_n, b_0 > 0 proven by the caller (each b_m {power of
    k: taylor.Scalar}); or one of its quantities proven < 0 (a root in the open right half plane
    at every point); or the constant count of roots in the right half plane."""
    n = len(b) - 1
    if any(not b[m] for m in range(1, n + 1)):
        return Verdict("", "a coefficient of the characteristic polynomial is identically 0")
    conditions = _conditions(b)
    last = conditions[n][1] if n > 2 else b[1]  # Delta_(n-1), first after the b_m (Delta_1 = b_1)
    failed = None
    for name, g in conditions:
        if _positive(g, k_lo, k_hi):
            continue
        failed = failed or name
        if _positive(_negated(g), k_lo, k_hi):
            return Verdict("unstable", f"{name} is proven < 0 over the box")
    if failed is None:
        return Verdict("stable")
    if _definite(b[n], k_lo, k_hi) and (_definite(last, k_lo, k_hi) or _one_signed_part(b, k_lo, k_hi)):
        return Verdict("constant", f"{failed} is not proven > 0 over the box")
    return Verdict("", f"{failed} is not proven > 0 over the box")


def _definite(g: dict, k_lo: float, k_hi: float) -> bool:
    """g proven of one sign (nonzero) over the box and the k interval."""
    return _positive(g, k_lo, k_hi) or _positive(_negated(g), k_lo, k_hi)


def _one_signed_part(b: list[dict], k_lo: float, k_hi: float) -> bool:
    """True only if p(i w) = E(w^2) + i w O(w^2) has no root w > 0, because the coefficients of
    E or of O as polynomials in x = w^2 are all of one strict sign (Descartes: no positive root).
    E's coefficient of x^j is (-1)^j b_(n - 2j), O's is (-1)^j b_(n - 2j - 1)."""
    n = len(b) - 1
    for offset in (0, 1):
        part = [
            (b[n - 2 * j - offset] if j % 2 == 0 else _negated(b[n - 2 * j - offset]))
            for j in range((n - offset) // 2 + 1)
        ]
        for sign in (1, -1):
            if all(_positive(g if sign > 0 else _negated(g), k_lo, k_hi) for g in part):
                return True
    return False


# ------------------------------------------------------------------ the sampled loop
def mobius(Phi) -> list:
    """The coefficients d_0 .. d_N of q(w) = det(w (I + Phi) - (Phi - I)), d_0 that of w^N, for Phi
    a :class:`taylor.Model` over the box (a taylor.Scalar each; Phi's exact zeros kept). q(w) is
    (1 - w)^N p((1 + w) / (1 - w)) for p(z) = det(z I - Phi): the map z = (1 + w) / (1 - w) takes
    the open unit disc onto the open left half plane, so p's roots are all inside the unit
    circle exactly when q has degree N (d_0 = det(I + Phi) != 0) and is Hurwitz. Formed from the
    pencil rather than from p's coefficients: at a fast rate every eigenvalue is near z = 1, and
    p's coefficients (near those of (z - 1)^N) would cancel to q's by many orders of magnitude."""
    N = Phi.shape[0]
    one = taylor.Scalar.constant(1.0, Phi.box)
    matrix = []
    for i in range(N):
        row = []
        for j in range(N):
            entry = Phi.entry(i, j)
            plus, minus = (entry + one, entry - one) if i == j else (entry, entry)
            p = {(1, 0): plus, (0, 0): -minus}
            row.append({key: value for key, value in p.items() if not value.is_zero()})
        matrix.append(row)
    q = _determinant(matrix, one)
    zero = taylor.Scalar.constant(0.0, Phi.box)
    return [q.get((N - m, 0), zero) for m in range(N + 1)]


def decide_sampled(Phi) -> Verdict:
    """The verdict of a box of the sampled loop x+ = Phi x (Phi a :class:`taylor.Model`, k one of
    its variables): every eigenvalue inside the unit circle for every point of the box
    ("stable"), one outside at every point ("unstable": a quantity of q proven < 0), or the
    number outside the same at every point ("constant": no eigenvalue crosses
    the unit circle, through z = 1 (q's d_N = det(I - Phi) = 0), z = -1 (d_0 = 0) or as a pair on
    it (Delta_(N-1) = 0)), by the Hurwitz test of :func:`mobius`'s q, each coefficient lifted to
    a noise variable of its own first (:func:`_with_noise`'s reason)."""
    d = taylor.with_noise(mobius(Phi))
    lead = {0: d[0]}
    if _positive(_negated(lead), 1.0, 1.0):
        d = [-x for x in d]
    elif not _positive(lead, 1.0, 1.0):
        return Verdict("", "det(I + Phi) is not proven nonzero over the box (an eigenvalue may be -1)")
    return _verdict([{0: x} for x in d], 1.0, 1.0)
