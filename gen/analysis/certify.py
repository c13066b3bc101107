"""`hybridgen certify`: stability proven over a box of configurations (and an interval of contact
stiffness), by branch and bound with ball arithmetic, the box queue on Dask.

What a box's status means (docs/certify.md):

- ``stable``: for every q in the box (and every k in its interval) the frozen closed loop's
  poles other than its structural zeros are in the open left half plane, i.e. the controlled
  coordinates of each frozen equilibrium are locally exponentially stable. Proof: a matrix P
  (the Lyapunov solution at the box's centre, rounded to floats, then taken exactly) with
  P > 0 and -(Ar^T P + P Ar) > 0 for every Ar in the box's enclosure, both by the verified
  Cholesky of :func:`hybridgen.analysis.balls.positive_definite`. A stiffness interval is
  decided at its two ends (:func:`_ends`, :func:`_verify`): Ar is affine in k in its lower left
  block only (proven on the graphs per loop), P(q, k) moves with k only in its position block,
  so -(Ar^T P + P Ar) is affine in k. Where the continuous loop acts on r <= 3 rows, the
  Hurwitz test instead (:mod:`hybridgen.analysis.hurwitz`): the Lienard-Chipart conditions on
  Ar's characteristic polynomial, enclosed over the box and proven for every k of its interval.
- ``unstable``: -(Ar^T P + P Ar) > 0 over the whole box and P has a direction v^T P v < 0,
  so by the inertia theorem (Ostrowski-Schneider) every Ar in the box has an eigenvalue with
  positive real part (or, by the Hurwitz test, no pole crosses the imaginary axis in the box);
  and the box's centre is a counterexample whose poles are enclosed by Arb's eigenvalue
  enclosure (acb_mat.eig) with a real part > 0.
- ``undecided``: neither, at the minimum width (or not reached within --max-boxes or
  --time-limit). No floating-point tolerance enters any decision.

It is the frozen loop at each equilibrium, not motion through the box (which would need a
common Lyapunov function along a trajectory).

The loop is a :class:`Loop` of :mod:`hybridgen.analysis.balls`, continuous or, with
``Spec.loop = "sampled"`` (``--rate``, ``--delay``), the sampled-data loop of the library's
poles_sampled (refused where the loop has a structural subspace: :func:`structural`). Where its
state has at most MOBIUS_FIRST entries, Phi is a Taylor model over the box and the Hurwitz test
decides it after the Moebius map (:func:`_by_mobius`); otherwise P - Phi^T P Phi > 0, unstable by
Stein's inertia theorem with |z| > 1 at the centre (:data:`LOOPS`), and, up to hurwitz.MAX_ORDER
states, the Moebius map's test where that fails.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import signal
import textwrap
import time
from collections import Counter, deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..base.version import __version__
from . import balls, hurwitz

KIND = "certify"
TASK_SECONDS = 0.5  # a Dask task decides boxes for this long: ~100x the task's own overhead here
TASK_BOXES = 10_000  # and at most this many
# The modules whose code makes the decisions: a journal written by other code is not resumed.
# A proven side of k narrower than this share of log k is not cut off while q can still be halved
# (_hurwitz_split): cutting off slivers certifies one at a time, halving q proves more of k at once.
K_CUT_SHARE = 0.5
ALGORITHM_SOURCES = ("certify.py", "balls.py", "hurwitz.py", "taylor.py")
# The proofs a box may be decided by: the Hurwitz test where it applies (the continuous loop on
# r <= 3 rows: every k of its interval at once, in a few ms; the sampled loop of at most
# hurwitz.MAX_ORDER states, after the Moebius map), the Lyapunov matrix otherwise. Where the
# Hurwitz test applies, a Lyapunov matrix was not seen to decide a box it left (the paper's arm
# against the wall, at the minimum width) at 3-10 times its cost, so it is not tried.
PROOFS = ("hurwitz", "lyapunov")
# A sampled loop of at most this many states is decided by the Moebius map's Hurwitz test alone;
# a larger one (up to hurwitz.MAX_ORDER) by the Stein test first, an order of magnitude cheaper
# there, and by the Moebius test where that fails (_mobius_worth_it). docs/certify.md has the
# measurements that chose each.
MOBIUS_FIRST = 6


def algorithm() -> str:
    """sha256 of the deciding modules' source: changes with any edit, the same on every machine."""
    digest = hashlib.sha256()
    for name in ALGORITHM_SOURCES:
        digest.update((Path(__file__).parent / name).read_bytes())
    return digest.hexdigest()


# ------------------------------------------------------------------ the problem
@dataclass(frozen=True)
class Spec:
    """Everything a box's decision depends on (picklable: it travels to the Dask workers)."""

    arm: object  # hybridgen.arm.armfile.Arm
    formulation: str
    S: tuple  # diagonal of the 0/1 selection matrix
    kp: tuple
    kv: tuple
    kf: tuple
    joints: tuple  # indices of the boxed joints, in joint order
    lower: tuple  # the root box (rad or m), one per boxed joint
    upper: tuple
    at: tuple  # every joint's value when not boxed (NQ values)
    stiffness: tuple | None = None  # (k_lo, k_hi) N/m, K_e = k diag(1 - S); None: free space
    min_width: float = 2.0**-10  # of the widest normalized side, below which a box is not split
    loop: str = "continuous"  # the loop proven stable: a key of LOOPS
    rate: float | None = None  # "sampled": the control rate (Hz), the period 1 / rate (s)
    delay: int = 0  # "sampled": the torque applied this many periods late (0 or 1, as the library)

    @property
    def period(self) -> float:
        return 1.0 / self.rate

    @property
    def spring(self):
        return None if self.stiffness is None else np.diag(1.0 - np.array(self.S))

    def key(self) -> str:
        """What a journal must match to be resumed: every input of the decisions."""
        data = {k: v for k, v in asdict(self).items() if k != "arm"}
        data["arm_sha256"] = self.arm.sha256
        data["generator"] = __version__
        data["algorithm"] = algorithm()
        return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()

    def dims(self) -> int:
        return len(self.joints) + (self.stiffness is not None)

    def root(self) -> dict:
        return {"id": "r", "lower": list(self.lower), "upper": list(self.upper), "k": self.k_root()}

    def k_root(self):
        return None if self.stiffness is None else list(self.stiffness)

    def widths(self, box: dict) -> list[float]:
        """Normalized side lengths: each boxed joint scaled to [0, 1], k on a log scale."""
        out = [
            (hi - lo) / (H - L) for lo, hi, L, H in zip(box["lower"], box["upper"], self.lower, self.upper)
        ]
        if self.stiffness is not None:
            k_lo, k_hi = self.stiffness
            out.append(math.log(box["k"][1] / box["k"][0]) / math.log(k_hi / k_lo) if k_hi > k_lo else 0.0)
        return out

    def volume(self, box: dict) -> float:
        return float(np.prod([w for w in self.widths(box)] or [1.0]))


def children(spec: Spec, box: dict) -> list[dict]:
    """The two halves of the box across its side ``axis`` (chosen by :func:`decide`; else the
    widest normalized side), k halved geometrically or cut at ``at`` (the Hurwitz test's
    choice)."""
    d = box.get("axis")
    if d is None:
        d = int(np.argmax(spec.widths(box)))
    halves = []
    for side in (0, 1):
        child = {"id": box["id"] + str(side), "lower": list(box["lower"]), "upper": list(box["upper"])}
        child["k"] = None if box["k"] is None else list(box["k"])
        if d < len(spec.joints):
            m = 0.5 * (box["lower"][d] + box["upper"][d])
            (child["upper"] if side == 0 else child["lower"])[d] = m
        else:
            m = box.get("at") or math.sqrt(box["k"][0] * box["k"][1])
            child["k"][1 - side] = m
        halves.append(child)
    return halves


# ------------------------------------------------------------------ one box (runs on a worker)
_LOOPS: dict[tuple, balls.Loop] = {}


def _loop(spec: Spec) -> balls.Loop:
    # keyed by what the loop is built from: Spec.key() (the journal's) hashes the deciding
    # modules' source on every call, a quarter of a box's time
    key = (spec.arm.sha256, spec.formulation, spec.S, spec.kp, spec.kv, spec.kf, spec.stiffness is None)
    if key not in _LOOPS:
        _LOOPS[key] = balls.loop(
            spec.arm,
            spec.formulation,
            np.diag(spec.S),
            np.array(spec.kp),
            np.array(spec.kv),
            np.array(spec.kf),
            spec.spring,
        )
    return _LOOPS[key]


def _enclosure(spec: Spec, lower, upper, k):
    """(q ball vector, k ball) of a box, or of a point when lower == upper."""
    q = [balls.exact(v) for v in spec.at]
    for j, lo, hi in zip(spec.joints, lower, upper):
        q[j] = balls.interval(lo, hi)
    kb = None if k is None else balls.interval(k[0], k[1])
    return balls.matrix([[x] for x in q]), kb


def _omega(Kr_mid: np.ndarray) -> float:
    """A power of 2 near sqrt(|Kr|): the velocity scale (exact in ball arithmetic)."""
    size = max(1.0, float(np.linalg.norm(Kr_mid, 2)))
    return 2.0 ** round(0.5 * math.log2(size))


def _lyapunov(A, Pb):
    """-(A^T P + P A), A and P ball matrices."""
    return -(A.transpose() * Pb + Pb * A)


def _lyapunov_residual(A, P: np.ndarray):
    """-(A^T P + P A) in balls, P taken exactly."""
    return _lyapunov(A, balls.from_numpy(P))


@dataclass(frozen=True)
class LoopKind:
    """What a loop type gives the proof: ``matrix(spec, lower, upper, k, scale)`` -> (the
    enclosure of the matrix whose stability is claimed, the scale used: pass it back to get the
    same coordinates), ``enclosure(that)`` -> its ball matrix (the sampled loop's carries its
    slopes too), ``candidate(that)`` -> a float P (from the midpoint), ``residual(that, P)`` ->
    the ball matrix that must be positive definite, and ``outside(eigenvalue ball)`` -> proven
    unstable.
    With P > 0 and the residual > 0 the box is stable; with the residual > 0 and v^T P v < 0 it
    is unstable (the inertia theorem, continuous or discrete). ``ends``: the residual is
    bilinear in (matrix, P) and the matrix affine in k with k only in its lower left block, so a
    k interval is decided at its two ends (:func:`_ends`); else k enters as one ball."""

    matrix: object
    candidate: object
    residual: object
    outside: object
    ends: bool = False
    enclosure: object = staticmethod(lambda A: A)  # the ball matrix of ``matrix``'s result
    # the certificate's P whose inertia decides, a ball matrix
    lyapunov: object = staticmethod(lambda A, certificate: balls.from_numpy(certificate))


def _sampled_matrix(spec: Spec, lower, upper, k, scale=None):
    qb, kb = _enclosure(spec, lower, upper, k)
    return _loop(spec).sampled(qb, kb, spec.period, spec.delay, scale)


def _sampled_P(Phi, certificate):
    """(P at the box's centre, [dP/dx or None per variable of Phi], P(x) = P + sum_x (x - c) dP/dx
    over the box), ball matrices, of a sampled certificate (P, {variable: dP/dx}) of exact
    floats; a variable without a slope has none (0)."""
    P, slopes = certificate
    dP = [balls.from_numpy(slopes[v]) if v in slopes else None for v in Phi.variables]
    Pq = balls.from_numpy(P)
    for d, (_, delta) in zip(dP, Phi.slopes):
        if d is not None:
            Pq = Pq + d * delta
    return balls.from_numpy(P), dP, Pq


def _stein_terms(Phi, certificate):
    """(P(x) over the box, the residual R(c) = P - Phi_c^T P Phi_c at the centre, and per boxed
    variable x (its name, (x - c) dR/dx(box))), dR/dx = dP/dx - (X + X^T) - Phi^T dP/dx Phi,
    X = dPhi/dx^T P(x) Phi: the mean value theorem along the segment from the centre, every
    factor enclosed over the box."""
    Pc, dP, Pq = _sampled_P(Phi, certificate)
    terms = []
    for d, (slope, delta), variable in zip(dP, Phi.slopes, Phi.variables):
        X = slope.transpose() * (Pq * Phi.value)
        change = -(X + X.transpose())
        if d is not None:
            change = change + d - Phi.value.transpose() * (d * Phi.value)
        terms.append((variable, change * delta))
    return Pq, Pc - Phi.centre.transpose() * (Pc * Phi.centre), terms


def _stein_residual(Phi, certificate):
    """P(x) - Phi^T P(x) Phi in balls over the box (Phi a :class:`balls.Sampled`, P(x) =
    P + sum_x (x - c) dP/dx exactly as the certificate (P, slopes) gives it), each entry the
    narrower of the plain product and the mean-value form of :func:`_stein_terms`. A
    rotation-like Phi moves P - Phi^T P Phi far less than |Phi|^T |P| |dPhi| (the plain
    product's width), and P's slopes (:func:`_sampled_candidate`) make dR/dx vanish at the centre."""
    Pq, centred, terms = _stein_terms(Phi, certificate)
    plain = Pq - Phi.value.transpose() * (Pq * Phi.value)
    if not terms:
        return plain
    for _, term in terms:
        centred = centred + term
    return balls.narrower(plain, centred)


def _sampled_candidate(Phi) -> tuple:
    """(P, {variable: dP/dx}): P from Phi's centre (:func:`candidate`, split at the unit circle),
    and per boxed variable the solution of X - Phi_c^T X Phi_c = Phi_x^T P Phi_c + Phi_c^T P Phi_x
    (Phi_x the midpoint of the slope's enclosure), so that P(x) - Phi(x)^T P(x) Phi(x) is
    stationary at the centre; 0 where that has no finite solution. Floats: a proposal."""
    import scipy.linalg

    A = balls.mid(Phi.centre)
    P = candidate(A, discrete=True)
    slopes = {}
    for (slope, _), variable in zip(Phi.slopes, Phi.variables):
        S = balls.mid(slope)
        Q = S.T @ P @ A
        X = scipy.linalg.solve_discrete_lyapunov(A.T, Q + Q.T)
        X = 0.5 * (X + X.T)
        slopes[variable] = X if np.all(np.isfinite(X)) else np.zeros_like(P)
    return P, slopes


class Refused(ValueError):
    """A loop certify does not prove anything about (one line: why)."""


def structural(spec: Spec) -> None:
    """Refuse a sampled loop that may have an uncontrolled (structural) subspace. The library
    removes it by V_c before discretizing, exact only where G V_n = 0 (docs/contact.md); the
    certificate is of the loop in joint coordinates with nothing removed, which is the library's
    only when there is nothing to remove: K, D and the spring vanish on null(C), C the Jacobian
    rows ``rows`` (kd = 0 here), so n_structural = 0 needs C square (r = NQ), and its
    invertibility is then proven over each box (Loop.sampled). Where r < NQ there is a
    structural subspace at every point, and a certificate would rest on the reduction."""
    if spec.loop != "sampled":
        return
    r, nq = len(_loop(spec).rows), spec.arm.nq
    if r != nq:
        raise Refused(
            f"the sampled loop has 2 (NQ - r) = {2 * (nq - r)} structural modes (the loop acts on r = {r} "
            f"of the NQ = {nq} joint directions), removed by a reduction that is exact only where "
            "G V_n = 0, which certify does not prove: not certified"
        )
    if spec.delay not in (0, 1):
        raise Refused(f"delay {spec.delay}: the library's sampled loop has delay 0 or 1")


def _continuous_matrix(spec: Spec, lower, upper, k, scale=None):
    qb, kb = _enclosure(spec, lower, upper, k)
    Kr, Dr = _loop(spec).reduced(qb, kb)
    omega = _omega(balls.mid(Kr)) if scale is None else scale
    return balls.scaled(Kr, Dr, omega), omega


# The continuous loop: Ar and -(Ar^T P + P Ar) > 0, k by its ends. The sampled-data loop
# x+ = Phi x: Phi enclosed over the box, P - Phi^T P Phi > 0 (not bilinear in Phi: k as a ball),
# unstable by Stein's inertia theorem (P - Phi^T P Phi > 0: as many eigenvalues outside the unit
# circle as P has negative ones), the counterexample's poles enclosed with |z| > 1.
LOOPS = {
    "continuous": LoopKind(
        _continuous_matrix,
        lambda A: candidate(balls.mid(A)),
        _lyapunov_residual,
        lambda e: bool(e.real > 0),
        ends=True,
    ),
    "sampled": LoopKind(
        _sampled_matrix,
        _sampled_candidate,
        _stein_residual,
        lambda e: bool(e.abs_lower() > 1),
        enclosure=lambda A: A.value,
        # P at the centre only: the residual > 0 at every x (with P(x)) puts no eigenvalue of
        # Phi(x) on the unit circle (v* (P - Phi^* P Phi) v = (1 - |z|^2) v* P v for Phi v = z v),
        # Phi is continuous on the connected box, so the count inside is the centre's, which
        # Stein's inertia theorem reads off P(c)'s inertia (P(x)'s own is not needed)
        lyapunov=lambda A, certificate: balls.from_numpy(certificate[0]),
    ),
}


def poles_at(spec: Spec, q: np.ndarray, k: float | None):
    """Arb enclosures of the non-structural poles at one point: [(re, im, radius bound)], and
    whether one is proven unstable (Re > 0; sampled: |z| > 1); None if they could not be
    isolated."""
    flint = balls.require()
    point = list(q[list(spec.joints)]) if spec.joints else []
    kind = LOOPS[spec.loop]
    A = kind.enclosure(kind.matrix(spec, point, point, None if k is None else (k, k))[0])
    for multiple in (False, True):
        try:
            values = flint.acb_mat(A).eig(multiple=multiple)
            break
        except ValueError:
            values = None
    if values is None:
        return None, False
    poles = [
        [float(e.real.mid()), float(e.imag.mid()), max(balls._up(e.real.rad()), balls._up(e.imag.rad()))]
        for e in values
    ]
    return poles, any(LOOPS[spec.loop].outside(e) for e in values)


def candidate(A: np.ndarray, discrete: bool = False) -> np.ndarray:
    """A symmetric P with A^T P + P A = -(V V^T)^-1 < 0 (floats, no proof: the proof is
    :func:`decide`'s). Stable A: the Lyapunov solution (V = I). Otherwise A's real Schur form with
    the right-half-plane block first, T = [[T11, T12], [0, T22]], is block-diagonalized by
    W = [[I, X], [0, I]] (T11 X - X T22 = -T12, solvable as the blocks share no eigenvalue),
    V = U W, and P = V^-T diag(H1, H2) V^-1 with Ti^T Hi + Hi Ti = -I: H1 < 0 carries the
    unstable modes, so P's inertia shows them (and no equation with a singular lambda_i + lambda_j
    is ever solved, as a plain Lyapunov solve would at a pair lambda, -lambda). ``discrete``: the
    same for P - A^T P A = (V V^T)^-1 > 0, split at the unit circle (Hi - Ti^T Hi Ti = I; no
    singular lambda_i lambda_j = 1 equation is solved)."""
    import scipy.linalg

    def lyapunov(T):
        if discrete:
            return scipy.linalg.solve_discrete_lyapunov(T.T, np.eye(len(T)))
        return scipy.linalg.solve_continuous_lyapunov(T.T, -np.eye(len(T)))

    n = len(A)
    T, U, s = scipy.linalg.schur(A, output="real", sort="ouc" if discrete else "rhp")
    if s in (0, n):
        P = lyapunov(A)
    else:
        X = scipy.linalg.solve_sylvester(T[:s, :s], -T[s:, s:], -T[:s, s:])
        W = np.eye(n)
        W[:s, s:] = X
        H = np.zeros((n, n))
        H[:s, :s] = lyapunov(T[:s, :s])
        H[s:, s:] = lyapunov(T[s:, s:])
        Vinv = np.linalg.inv(U @ W)
        P = Vinv.T @ H @ Vinv
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        raise balls.NotProven("no Lyapunov candidate at the centre")
    return P


def _ends(spec: Spec, box: dict, scale=None):
    """The k-ends argument for a box with a stiffness interval [k_lo, k_hi] (docs/certify.md):
    (per end, k exact, in one velocity scale: Ar enclosed over the box's q, Ar at q's midpoint c
    and dAr/dq_j over the box per boxed joint, with q_j - c_j; the float Ar and dAr/dq_j at the
    box's centre, k's geometric centre; the scale). Ar is affine in k with k only in its lower
    left block Kr / omega (the loop proves Kr affine in k and Dr free of it, or refuses:
    balls.Loop.jet), so no k width enters any enclosure."""
    k_lo, k_hi = box["k"]
    qb, _ = _enclosure(spec, box["lower"], box["upper"], None)
    jets = [_loop(spec).jet(qb, balls.exact(k)) for k in (k_lo, k_hi)]
    u = (math.sqrt(k_lo * k_hi) - k_lo) / (k_hi - k_lo)  # where k's centre is, from k_lo to k_hi
    if scale is None:
        scale = _omega((1 - u) * balls.mid(jets[0][0]) + u * balls.mid(jets[1][0]))
    ends = []
    for Kr, Dr, (dims, dK, dD, (Kc, Dc)) in jets:
        ends.append(
            {
                "A": balls.scaled(Kr, Dr, scale),
                "Ac": balls.scaled(Kc, Dc, scale),
                "dA": {j: balls.scaled(a, b, scale, velocity=False) for j, a, b in zip(dims, dK, dD)},
                "dq": {j: qb[j, 0] - qb[j, 0].mid() for j in dims},  # c exactly as jet() takes it
            }
        )

    centre = (1 - u) * balls.mid(ends[0]["Ac"]) + u * balls.mid(ends[1]["Ac"])
    slopes = {
        j: (1 - u) * balls.mid(ends[0]["dA"][j]) + u * balls.mid(ends[1]["dA"][j]) for j in ends[0]["dA"]
    }
    return ends, centre, slopes, scale


def _at_end(spec: Spec, end: dict, P0: np.ndarray, dP: dict):
    """(P(q) = P0 + sum_j (q_j - c_j) dP_j over the box, and -(Ar^T P + P Ar) over the box) at one
    k-end, both ball matrices; the residual in the mean-value form H(c) + sum_j (q_j - c_j)
    dH/dq_j(box), dH/dq_j = -(Ar_j'^T P + P Ar_j' + Ar^T dP_j + dP_j Ar) (each factor enclosed
    over the box), each entry the narrower of that and the plain -(Ar^T P(q) + P(q) Ar)."""
    P = balls.from_numpy(P0)
    for j, dq in end["dq"].items():
        P = P + balls.from_numpy(dP[j]) * dq
    plain = _lyapunov(end["A"], P)
    if not end["dq"]:
        return P, plain
    centred = _lyapunov(end["Ac"], balls.from_numpy(P0))
    for j, dq in end["dq"].items():
        dPj = balls.from_numpy(dP[j])
        slope = _lyapunov(end["dA"][j], P) + _lyapunov(end["A"], dPj)
        centred = centred + slope * dq
    return P, balls.narrower(plain, centred)


def _q_slopes(P: np.ndarray, A: np.ndarray, slopes: dict) -> dict:
    """dP/dq_j for P(q) = P + sum_j (q_j - c_j) dP_j: the solution of A^T X + X A =
    -(A_j'^T P + P A_j'), so that dH/dq_j = 0 at the centre and H varies at second order in q
    (a constant P covers < 0.01 deg of theta2 against a 1e6 N/m wall); 0 where it has no finite
    solution. Floats: a proposal."""
    import scipy.linalg

    out = {}
    for j, dA in slopes.items():
        X = scipy.linalg.solve_continuous_lyapunov(A.T, -(dA.T @ P + P @ dA))
        X = 0.5 * (X + X.T)
        out[j] = X if np.all(np.isfinite(X)) else np.zeros_like(P)
    return out


def _pairs(P: np.ndarray, ends: list, box: dict, omega: float) -> list[tuple]:
    """Candidate P(k) for the k-ends argument, as (P at k_lo, P at k_hi), P(k) their linear
    interpolation, which differ only in the position block (z, z): the centre's P held
    constant, and the centre's P with the slope in k of an energy z^T Kz z + z'^T Lambda z'
    (Kz = -Lambda Kr, Lambda = P's velocity block / omega^2), which follows a stiff spring's
    rise in k (a constant P covers only a few % of k against a lightly damped wall mode).
    Floats: a proposal, the proof is :func:`_verify`'s."""
    r = len(P) // 2
    k_lo, k_hi = box["k"]
    k_c = math.sqrt(k_lo * k_hi)
    N1 = (balls.mid(ends[1]["Ac"]) - balls.mid(ends[0]["Ac"]))[r:, :r] / (k_hi - k_lo)  # d(Kr / omega)/dk
    X = -(P[r:, r:] @ N1) / omega
    D = np.zeros_like(P)
    D[:r, :r] = 0.5 * (X + X.T)
    return [(P, P), (P + (k_lo - k_c) * D, P + (k_hi - k_c) * D)]


def _inertia_seen(Ps) -> bool:
    """Floats: every P definite, or every P with a negative eigenvalue (no proof)."""
    lowest = [np.linalg.eigvalsh(P)[0] for P in Ps]
    return all(x > 0 for x in lowest) or all(x < 0 for x in lowest)


def _score(pair: tuple, ends: list) -> float:
    """How well a candidate pair does at the box's centre in floats (the smallest eigenvalue of
    the residuals at the two ends over P's size; -inf if P is neither definite nor indefinite
    throughout): the pair to try, no proof."""
    if not _inertia_seen(pair):
        return -math.inf
    mids = [balls.mid(end["Ac"]) for end in ends]
    worst = min(np.linalg.eigvalsh(-(a.T @ P + P @ a))[0] for a, P in zip(mids, pair))
    return worst / max(np.abs(P).max() for P in pair)


def _verify(spec: Spec, data, certificate) -> tuple[str, list]:
    """('stable' | 'unstable' | why not, the residuals). One ball matrix A (no k, or k as a ball)
    and one exact P: the residual > 0 and P > 0 (stable), or the residual > 0 and v^T P v < 0
    (unstable, pending the counterexample). The k-ends (:func:`_ends`) and (P at k_lo, P at
    k_hi, dP/dq_j): P(q, k) = P_end + sum_j (q_j - c_j) dP_j at each end, linear in k between,
    the two ends proven to differ only in the position block, where Ar's k-dependent block
    Kr / omega does not reach: then for each q, -(Ar^T P + P Ar) is affine in k, so its
    positive definiteness over the box at both ends holds between; P(q, k) > 0 (or v^T P v < 0)
    likewise from both ends."""
    if isinstance(data, list):
        P_lo, P_hi, dP = certificate
        Ps = (P_lo, P_hi, *dP.values())
    elif isinstance(certificate, tuple):  # the sampled loop's (P, its slopes)
        Ps = (certificate[0], *certificate[1].values())
    else:
        Ps = (certificate,)
    if not all(np.array_equal(P, P.T) and np.all(np.isfinite(P)) for P in Ps):
        return "the Lyapunov matrix is not symmetric", []
    if not isinstance(data, list):
        kind = LOOPS[spec.loop]
        residuals = [kind.residual(data, certificate)]
        Pq = [kind.lyapunov(data, certificate)]
    else:
        r = len(P_lo) // 2
        same = np.ones(P_lo.shape, dtype=bool)
        same[:r, :r] = False
        if not np.array_equal(P_lo[same], P_hi[same]):
            return "P at the two k-ends differs outside the position block", []
        if set(dP) != set(data[0]["dq"]):
            return "no dP/dq_j for each boxed joint", []
        Pq, residuals = zip(*(_at_end(spec, end, P, dP) for end, P in zip(data, (P_lo, P_hi))))
    if not all(balls.positive_definite(R) for R in residuals):
        return "the Lyapunov inequality is not proven over the whole box", residuals
    if all(balls.positive_definite(P) for P in Pq):
        return "stable", residuals
    if balls.negative_direction(*Pq):
        return "unstable", residuals
    return "the Lyapunov matrix is neither proven definite nor proven indefinite", residuals


def _attempt(spec: Spec, box: dict):
    """(the enclosures, the candidate certificate, the scale): with a stiffness interval, by its
    two ends where the loop type allows it (its residual bilinear in the matrix and P), else k
    as one ball."""
    kind = LOOPS[spec.loop]
    if box["k"] is not None and kind.ends and box["k"][0] < box["k"][1]:
        ends, centre, slopes, omega = _ends(spec, box)
        P = candidate(centre)  # the k-ends are the continuous residual's
        pair = max(_pairs(P, ends, box, omega), key=lambda p: _score(p, ends))
        return ends, (*pair, _q_slopes(P, centre, slopes)), omega
    A, omega = kind.matrix(spec, box["lower"], box["upper"], box["k"])
    return A, kind.candidate(A), omega


def _joint_of(spec: Spec, dP: dict) -> list:
    """dP/dq_j in the order of the boxed joints (zero for a joint without width)."""
    if not dP:
        return []
    n = len(next(iter(dP.values())))
    return [np.asarray(dP.get(j, np.zeros((n, n))), dtype=float).tolist() for j in spec.joints]


NOT_AT_CENTRE = (
    "the centre's poles were not proven unstable (Hurwitz: unstable at every point, or the count is constant)"
)


def _hurwitz_applies(spec: Spec, box: dict) -> bool:
    return spec.loop == "continuous" and len(_loop(spec).rows) <= hurwitz.MAX_ROWS


def _k_interval(box: dict) -> tuple:
    """The box's stiffness interval; free space (no spring: Kr1 = 0) as the point k = 1."""
    return (1.0, 1.0) if box["k"] is None else tuple(box["k"])


def _refuted(spec: Spec, box: dict, record: dict) -> bool:
    """Once a proof has shown that every point of the box is as unstable as its centre: mark the
    box unstable if the centre's poles are enclosed unstable (its counterexample)."""
    centre_q = _centre(spec, box)
    poles, unstable = poles_at(spec, centre_q, _k_centre(box))
    if unstable:
        record.update(status="unstable", counterexample=_counterexample(spec, centre_q, box, poles))
    return unstable


def _states(spec: Spec) -> int:
    """The sampled loop's state: dq, dq' and, with a delay, the torque held (NQ each)."""
    return (2 + spec.delay) * spec.arm.nq


def _mobius_applies(spec: Spec) -> bool:
    """The sampled loop's state is small enough for the Moebius map's Hurwitz test."""
    return spec.loop == "sampled" and _states(spec) <= hurwitz.MAX_ORDER


def _mobius_worth_it(Phi, wide: bool) -> bool:
    """Whether a box of a loop with more than MOBIUS_FIRST states, whose Stein test failed, is
    worth the Moebius test's second at N = 9: at the minimum width, or where the centre looks
    unstable in floats (the Stein test refutes a box only where P's slopes hold). Floats choose
    only which proof to try."""
    return not wide or (Phi is not None and np.max(np.abs(np.linalg.eigvals(balls.mid(Phi.centre)))) > 1)


def _sampled_model(spec: Spec, box: dict, scale=None):
    qb, kb = _enclosure(spec, box["lower"], box["upper"], box["k"])
    return _loop(spec).sampled_model(qb, kb, spec.period, spec.delay, scale)


def _by_mobius(spec: Spec, box: dict, record: dict, choose_axis: bool = True) -> str:
    """Decide a box of the sampled loop by the Hurwitz test of its Moebius-transformed
    characteristic polynomial, Phi in Taylor models (record updated with its status, or, with
    ``choose_axis``, the side to split: :func:`_model_axis`); or why not. Where Phi's model is
    not proven (NotProven), :func:`children` halves the widest side."""
    Phi, scale = _sampled_model(spec, box)
    verdict = hurwitz.decide_sampled(Phi)
    reason = verdict.reason
    if verdict.status == "stable":
        record.update(status="stable", P={"method": "hurwitz"}, omega=list(scale), rows=_loop(spec).rows)
    elif verdict.status in ("unstable", "constant") and not _refuted(spec, box, record):
        reason = NOT_AT_CENTRE
    if "status" not in record and choose_axis:
        record.update(axis=_model_axis(spec, box, Phi))
    return reason


def _model_axis(spec: Spec, box: dict, Phi) -> int:
    """Of the sides wider than the minimum width, the one whose terms in Phi's model (its slope
    times the offset, and the curvature of the pairs it is in) are widest, summed over Phi's
    entries: the variable that most of the enclosure's width comes from. A heuristic: never a
    status."""
    widths = spec.widths(box)
    boxed = [d for d, (lo, hi) in enumerate(zip(box["lower"], box["upper"])) if hi > lo]
    if box["k"] is not None and box["k"][1] > box["k"][0]:
        boxed.append(len(spec.joints))  # k - k_c: the variable after the boxed joints
    size = dict.fromkeys(boxed, 0.0)
    magnitude = lambda X: float(np.abs(balls.mid(X)).sum() + balls.radius(X).sum())  # noqa: E731
    for position, d in enumerate(boxed):
        size[d] += magnitude(Phi.slopes[position]) * balls._up(Phi.box.deltas[position].abs_upper())
    for (a, b), H, p in zip(Phi.box.pairs, Phi.curvature, Phi.box.products):
        share = magnitude(H) * balls._up(p.abs_upper())
        size[boxed[a]] += share / 2
        size[boxed[b]] += share / 2
    wide = [d for d in boxed if widths[d] > spec.min_width]
    return max(wide, key=size.get) if wide else int(np.argmax(widths))


def _by_hurwitz(spec: Spec, box: dict, record: dict) -> str:
    """Decide the box by the Hurwitz test (record updated with its status, or with the side to
    split: :func:`_hurwitz_split`); or why not."""
    qb, _ = _enclosure(spec, box["lower"], box["upper"], None)
    try:
        verdict = hurwitz.decide(_loop(spec), qb, *_k_interval(box))
    except balls.NotProven:
        _hurwitz_split(spec, box, record, None)
        raise
    reason = verdict.reason
    if verdict.status == "stable":
        record.update(status="stable", P={"method": "hurwitz"}, rows=_loop(spec).rows)
    elif verdict.status in ("unstable", "constant") and not _refuted(spec, box, record):
        reason = NOT_AT_CENTRE
    if "status" not in record:
        _hurwitz_split(spec, box, record, verdict.k_split)
    return reason


def _by_lyapunov(spec: Spec, box: dict, record: dict) -> tuple[str, tuple]:
    """Decide the box by a Lyapunov matrix (record updated with its status); (why not, or "";
    (the enclosures, the certificate, the scale) for the choice of the side to split)."""
    data, certificate, omega = _attempt(spec, box)
    verdict, _ = _verify(spec, data, certificate)
    if verdict == "stable":
        if isinstance(data, list):
            P_lo, P_hi, dP = certificate
            P = {"k_lo": P_lo.tolist(), "k_hi": P_hi.tolist(), "dq": _joint_of(spec, dP)}
        elif isinstance(certificate, tuple):
            P = {
                "P": certificate[0].tolist(),
                "slopes": [[v, d.tolist()] for v, d in certificate[1].items()],
            }
        else:
            P = certificate.tolist()
        record.update(status="stable", P=P, omega=omega, rows=_loop(spec).rows)
    elif verdict == "unstable" and not _refuted(spec, box, record):
        verdict = "the centre's poles were not isolated"
    return ("" if "status" in record else verdict), (data, certificate, omega)


def decide(spec: Spec, box: dict, proofs: tuple = PROOFS) -> dict:
    """The status of one box: stable, unstable, split (wider than the minimum width and neither)
    or undecided; with the certificate or the counterexample. ``proofs``: those allowed (the
    Hurwitz test where it applies, else the Lyapunov matrix)."""
    start = time.perf_counter()
    record = {"id": box["id"], "lower": box["lower"], "upper": box["upper"], "k": box["k"]}
    reason, tried = "", (None, None, None)
    wide = max(spec.widths(box) or [0.0]) > spec.min_width
    by_hurwitz = "hurwitz" in proofs and _hurwitz_applies(spec, box)
    mobius = "hurwitz" in proofs and _mobius_applies(spec)
    mobius_first = mobius and _states(spec) <= MOBIUS_FIRST
    try:
        if by_hurwitz:
            reason = _by_hurwitz(spec, box, record)
        elif mobius_first:
            reason = _by_mobius(spec, box, record)
        else:
            reason, tried = _by_lyapunov(spec, box, record)
            if "status" not in record and mobius and _mobius_worth_it(tried[0], wide):
                also = _by_mobius(spec, box, record, choose_axis=False)
                reason = "; ".join(x for x in (reason, also) if x)
    except balls.NotProven as exc:
        reason = str(exc)
    if by_hurwitz and "status" not in record:
        wide = "axis" in record  # _hurwitz_split's choice
    if "status" not in record:
        if wide:
            if not (by_hurwitz or mobius_first):
                record.update(axis=_axis(spec, box, *tried))
            record.update(status="split")
            if reason:  # why it was not decided at its width: the report counts them
                record["reason"] = reason
        else:
            record.update(status="undecided", reason=reason)
            centre = _centre(spec, box)
            try:
                poles, unstable = poles_at(spec, centre, _k_centre(box))
            except balls.NotProven:
                poles, unstable = None, False
            if unstable:  # a verified counterexample inside the undecided box
                record["counterexample"] = _counterexample(spec, centre, box, poles)
    record["seconds"] = time.perf_counter() - start
    return record


def _hurwitz_split(spec: Spec, box: dict, record: dict, k_split: tuple[float, float] | None) -> None:
    """Where a box the Hurwitz test did not decide is cut (``axis`` and ``at`` in the record, or
    neither: undecided). The test proves the sign over k itself, piece by piece, so k is cut
    only at ``k_split``'s stiffness, where one side passed every condition (that side is then
    certified as a box of its own), and only while k is wider than the minimum width; but where
    that side is less than K_CUT_SHARE of the interval and q is wider than the minimum width, q's
    widest side is halved instead (cutting k would certify a sliver at a time: the Panda's
    lightly damped contact mode at soft k crept by 1/64 of log k per box). A box that no piece
    of k passes and whose q is at the minimum width is undecided at any k width: halving k would
    not change what failed (q's width, or a margin of zero at some k). A heuristic: never a
    status."""
    widths = spec.widths(box)
    n = len(spec.joints)
    q_wide = n and max(widths[:n]) > spec.min_width
    if k_split is not None and box["k"] is not None and widths[n] > spec.min_width:
        at, share = k_split
        if share >= K_CUT_SHARE or not q_wide:
            record.update(axis=n, at=at)
            return
    if q_wide:
        record.update(axis=int(np.argmax(widths[:n])))


def _axis(spec: Spec, box: dict, data, certificate, omega) -> int:
    """The side to split. With the k-ends argument: k when the candidate already fails in floats
    at the box's centre in q, at either k-end (its P(k) does not reach across k), else the
    widest side of q (also when no candidate was reached: what fails then is q's, a rank or an
    inverse). Otherwise, of the sides wider than the minimum width, the one whose collapse to
    its midpoint leaves the narrowest Lyapunov residual (with the box's candidate), so that a
    side that hardly matters is not halved for nothing; the widest normalized side when there
    is one side, or no candidate. A heuristic only: it decides where to cut, never a status."""
    widths = spec.widths(box)
    wide = [d for d, w in enumerate(widths) if w > spec.min_width]
    k_axis = len(spec.joints)
    if box["k"] is not None and LOOPS[spec.loop].ends and len(wide) > 1:
        if k_axis in wide and isinstance(data, list) and not _score(certificate[:2], data) > 0:
            return k_axis
        return max((d for d in wide if d != k_axis), key=lambda d: widths[d], default=k_axis)
    if len(wide) == 1 or certificate is None:
        return int(np.argmax(widths))
    if isinstance(data, balls.Sampled):  # its slopes say each side's share of the residual's width
        return _sampled_axis(spec, data, certificate, wide)
    best, axis = math.inf, wide[0]
    kind = LOOPS[spec.loop]
    for d in wide:
        lower, upper, k = list(box["lower"]), list(box["upper"]), None if box["k"] is None else list(box["k"])
        if d < len(spec.joints):
            lower[d] = upper[d] = 0.5 * (lower[d] + upper[d])
        else:
            k[0] = k[1] = math.sqrt(k[0] * k[1])
        try:
            size = float(
                balls.radius(kind.residual(kind.matrix(spec, lower, upper, k, omega)[0], certificate)).sum()
            )
        except balls.NotProven:
            continue
        if size < best:
            best, axis = size, d
    return axis


def _sampled_axis(spec: Spec, data, certificate, wide: list) -> int:
    """Of the sides ``wide``, the one whose term (x - c) dR/dx of the centred residual
    (:func:`_stein_terms`) is widest: what the same test chose by re-enclosing the box with each
    side collapsed, at a third of the cost of a box. A heuristic: never a status."""
    axes = {j: d for d, j in enumerate(spec.joints)} | {"k": len(spec.joints)}
    best, axis = -1.0, wide[0]
    for variable, term in _stein_terms(data, certificate)[2]:
        size = float(balls.radius(term).sum())
        if axes[variable] in wide and size > best:
            best, axis = size, axes[variable]
    return axis


def explore(spec: Spec, box: dict, seconds: float, count: int) -> tuple[list[dict], list[dict]]:
    """One Dask task: decide ``box`` and, breadth first, the halves of every split box, until
    ``seconds`` have passed or ``count`` boxes were decided (a task is worth its overhead).
    Returns (the records, in the order decided; the boxes still to do)."""
    start = time.perf_counter()
    records, todo = [], deque([box])
    while todo and len(records) < count and (not records or time.perf_counter() - start < seconds):
        record = decide(spec, todo.popleft())
        records.append(record)
        if record["status"] == "split":
            todo.extend(children(spec, record))
    return records, list(todo)


def _centre(spec: Spec, box: dict) -> np.ndarray:
    q = np.array(spec.at, dtype=float)
    for j, lo, hi in zip(spec.joints, box["lower"], box["upper"]):
        q[j] = 0.5 * (lo + hi)
    return q


def _k_centre(box: dict):
    return None if box["k"] is None else math.sqrt(box["k"][0] * box["k"][1])


def _counterexample(spec, centre, box, poles) -> dict:
    return {"q": centre.tolist(), "k": _k_centre(box), "poles": poles}


def recheck(spec: Spec, record: dict, P=None) -> bool:
    """Re-verify a stable box's certificate (or another P) from scratch: True only if P > 0 and
    the Lyapunov inequality hold over the whole box, by the same argument as :func:`decide`.
    With a stiffness interval, at its two ends: ``P`` is then {"k_lo", "k_hi", "dq"} (P at each
    end at the box's midpoint in q, and dP/dq_j per boxed joint), or one matrix held constant.
    The sampled loop's ``P`` is {"P", "slopes"} (P at the box's midpoint, and [variable, dP/dx]
    per boxed joint index or "k"), or one matrix held constant. ``{"method": "hurwitz"}``: the
    Hurwitz test of the box (:mod:`hybridgen.analysis.hurwitz`) is run again."""
    P = record["P"] if P is None else P
    kind = LOOPS[spec.loop]
    box = {"lower": record["lower"], "upper": record["upper"], "k": record["k"]}
    if isinstance(P, dict) and P.get("method") == "hurwitz":
        try:
            if spec.loop == "sampled":
                if not _mobius_applies(spec):
                    return False
                return hurwitz.decide_sampled(_sampled_model(spec, box)[0]).status == "stable"
            if not _hurwitz_applies(spec, box):
                return False
            qb, _ = _enclosure(spec, box["lower"], box["upper"], None)
            return hurwitz.decide(_loop(spec), qb, *_k_interval(box)).status == "stable"
        except balls.NotProven:
            return False
    try:
        if box["k"] is not None and kind.ends and box["k"][0] < box["k"][1]:
            data = _ends(spec, box, float(record["omega"]))[0]
            if not isinstance(P, dict):
                P = {"k_lo": P, "k_hi": P, "dq": [np.zeros(np.shape(P))] * len(spec.joints)}
            dP = {j: np.array(x, dtype=float) for j, x in zip(spec.joints, P["dq"]) if j in data[0]["dq"]}
            certificate = (np.array(P["k_lo"], dtype=float), np.array(P["k_hi"], dtype=float), dP)
        else:
            scale = record["omega"]  # the sampled loop's is (omega, sigma)
            scale = tuple(scale) if isinstance(scale, (list, tuple)) else float(scale)
            data = kind.matrix(spec, box["lower"], box["upper"], box["k"], scale)[0]
            if isinstance(P, dict):  # the sampled loop's: P at the centre and its slopes
                slopes = {v: np.array(d, dtype=float) for v, d in P["slopes"]}
                certificate = (np.array(P["P"], dtype=float), slopes)
            elif spec.loop == "sampled":  # one matrix: held constant over the box
                certificate = (np.array(P, dtype=float), {})
            else:
                certificate = np.array(P, dtype=float)
    except balls.NotProven:
        return False
    return _verify(spec, data, certificate)[0] == "stable"


# ------------------------------------------------------------------ the journal
class JournalError(ValueError):
    """A journal of other arguments where this run would write its own."""


@dataclass
class Journal:
    """Append-only JSON lines: a header with the arguments' key, then one record per finished
    box, each flushed and synced before the next is taken. A last line cut short by an interrupt
    is dropped on reading."""

    path: Path
    key: str
    records: dict = field(default_factory=dict)

    def load(self) -> dict:
        if not self.path.exists():
            return self.records
        raw = self.path.read_bytes()
        good = raw[: raw.rfind(b"\n") + 1]  # a partial last line is dropped...
        if len(good) != len(raw):
            with open(self.path, "r+b") as f:  # ...and cut off, so the next record starts a line
                f.truncate(len(good))
        lines = good.decode().splitlines()
        if not lines:
            return self.records
        header = json.loads(lines[0])
        if header.get("key") != self.key:
            raise JournalError(
                f"{self.path} is the journal of another certify run (other arguments); "
                "remove it or rerun with the arguments it was made with"
            )
        for line in lines[1:]:
            record = json.loads(line)
            self.records[record["id"]] = record
        return self.records

    def append(self, record: dict) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with open(self.path, "a") as f:
            if new:
                f.write(json.dumps({"journal": f"hybridgen {__version__} certify", "key": self.key}) + "\n")
            f.write(json.dumps(record) + "\n")
            f.flush()
            os.fsync(f.fileno())
        self.records[record["id"]] = record


# ------------------------------------------------------------------ branch and bound on Dask
def client_for(scheduler: str | None, workers: int):
    """A dask.distributed Client: of the scheduler at ADDRESS, or of a new LocalCluster of
    ``workers`` single-threaded processes on the loopback address. Returns (client, cluster or
    None)."""
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise balls.MissingDependency(f"hybridgen certify needs {balls.INSTALL}") from None
    if scheduler:
        return Client(scheduler, timeout="20s"), None
    # A terminal's Ctrl-C reaches the whole process group: workers that took it printed their
    # KeyboardInterrupt tracebacks, and Dask its warnings of the tasks cancelled on close, after
    # the command's one line. The workers start with SIGINT ignored (inherited through fork and
    # exec, and Python keeps it), so only this process takes it, says what was kept and closes
    # them. A Ctrl-C during the start (about a second) is lost: blocking it instead did not hold it.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        cluster = LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            # CRITICAL: a worker's heartbeat racing the shutdown after a Ctrl-C logs a
            # CommClosedError traceback at ERROR after the one-line message; a task's own error
            # reaches this process through its future, and a lost worker as KilledWorker, so
            # nothing the user needs is in those logs
            silence_logs=logging.CRITICAL,
        )
    finally:
        signal.signal(signal.SIGINT, previous)
    return Client(cluster), cluster


def run(
    spec: Spec,
    client,
    journal: Journal,
    progress=None,
    max_boxes: int | None = None,
    time_limit: float | None = None,
    on_record=None,
) -> dict:
    """Branch and bound from the journal's state: every box not yet in it is a Dask task; each
    result is journaled as it arrives, then its halves (if split) join the queue. Returns the
    leaves (decided, undecided and not reached) and the counts of this run."""
    from dask.distributed import as_completed

    balls.require()
    start = time.perf_counter()
    records = journal.load()
    leaves, queue, stack = [], deque(), [spec.root()]
    while stack:  # the journal's tree: what is decided, what is still to do
        box = stack.pop()
        record = records.get(box["id"])
        if record is None:
            queue.append(box)
        elif record["status"] == "split":
            stack.extend(reversed(children(spec, record)))
        else:
            leaves.append(record)
    resumed = len(records)
    workers = max(1, len(client.scheduler_info().get("workers", {})))
    pending = as_completed()
    evaluated = in_flight = reserved = 0
    counts = {}  # future key -> boxes it may decide
    done_volume = sum(spec.volume(r) for r in leaves)

    def budget() -> int:
        """Boxes a new task may still decide (--max-boxes), 0 when the run must stop."""
        if time_limit is not None and time.perf_counter() - start >= time_limit:
            return 0
        if max_boxes is None:
            return TASK_BOXES
        return max(0, min(TASK_BOXES, max_boxes - len(records) - reserved))

    def feed():
        nonlocal in_flight, reserved
        while queue and in_flight < workers + 1 and budget() > 0:
            box, n = queue.popleft(), budget()
            key = f"certify-{spec.key()[:12]}-{box['id']}"
            pending.add(client.submit(explore, spec, box, TASK_SECONDS, n, pure=False, key=key))
            counts[key] = n
            in_flight, reserved = in_flight + 1, reserved + n

    feed()
    for future in pending:
        batch, todo = future.result()
        in_flight, reserved = in_flight - 1, reserved - counts.pop(future.key)
        for record in batch:
            evaluated += 1
            journal.append(record)
            if on_record is not None:
                on_record(record)
            if record["status"] != "split":
                leaves.append(record)
                done_volume += spec.volume(record)
        queue.extend(todo)
        if progress is not None:
            progress("certify", done_volume, f"{len(records)} boxes, {len(leaves)} leaves")
        feed()
    if progress is not None:  # the leaves' volumes sum to 1 only up to rounding: say 1 when done
        stopped = f", stopped: {len(queue)} boxes not reached" if queue else ""
        detail = f"{len(records)} boxes, {len(leaves)} leaves{stopped}"
        progress("certify", done_volume if queue else 1.0, detail, last=True)
    for box in queue:  # not reached within --max-boxes / --time-limit
        leaves.append({**box, "status": "undecided", "reason": "not reached (--max-boxes or --time-limit)"})
    split = Counter(r.get("reason", "") for r in records.values() if r.get("status") == "split")
    return {
        "leaves": sorted(leaves, key=lambda r: (r["lower"], r["k"] or [])),
        "split": dict(split.most_common()),
        "evaluated": evaluated,
        "resumed": resumed,
        "seconds": time.perf_counter() - start,
        "workers": workers,
    }


# ------------------------------------------------------------------ results
STATUSES = ("stable", "unstable", "undecided")


def fractions(spec: Spec, leaves: list[dict]) -> dict:
    """Fraction of the box (normalized coordinates) of each status."""
    out = dict.fromkeys(STATUSES, 0.0)
    for leaf in leaves:
        out[leaf["status"]] += spec.volume(leaf)
    return out


def intervals(spec: Spec, leaves: list[dict]) -> list[tuple[str, float, float]]:
    """For one boxed joint and no k: the leaves merged into runs of one status, (status, lo, hi)."""
    runs = []
    for leaf in sorted(leaves, key=lambda r: r["lower"][0]):
        lo, hi = leaf["lower"][0], leaf["upper"][0]
        if runs and runs[-1][0] == leaf["status"] and runs[-1][2] == lo:
            runs[-1] = (leaf["status"], runs[-1][1], hi)
        else:
            runs.append((leaf["status"], lo, hi))
    return runs


def covered(spec: Spec, leaves: list[dict], status: str, lo: float, hi: float) -> float:
    """Fraction of [lo, hi] of the first boxed joint covered by leaves of ``status`` (1-D boxes)."""
    total = 0.0
    for leaf in leaves:
        if leaf["status"] == status:
            total += max(0.0, min(hi, leaf["upper"][0]) - max(lo, leaf["lower"][0]))
    return total / (hi - lo)


def _unit(spec: Spec, j: int) -> tuple[float, str]:
    return (180.0 / math.pi, "deg") if spec.arm.joints[j].revolute else (1.0, "m")


def joint_label(arm, j: int) -> str:
    """Joint j as --box and --at name it, qN from 1, with the arm file's name for it where it
    gives one (a URDF's joint name): 'q2 (FR_thigh_joint)', so the report, the figure and the
    refusals say which joint."""
    return f"q{j + 1}" + (f" ({arm.joints[j].name})" if arm.joints[j].name else "")


def _gains(values) -> str:
    """[400, 40, ...] to 6 significant digits, as tune's report gives them (certify.json has them
    exact): a tuned gain's 17 made the line hundreds of characters long."""
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def _selected(spec: Spec) -> str:
    """The position-controlled task rows (S's ones), as the report and the figure name them."""
    return " ".join(r for r, s in zip(spec.arm.task, spec.S) if s) or "none"


def _held(spec: Spec) -> str:
    """The joints not boxed, at their --at values: 'q1 (shoulder) = 0 deg, ...'."""
    return ", ".join(
        f"{joint_label(spec.arm, j)} = {spec.at[j] * _unit(spec, j)[0]:.6g} {_unit(spec, j)[1]}"
        for j in range(spec.arm.nq)
        if j not in spec.joints
    )


def _meaning(spec: Spec) -> str:
    if spec.loop == "sampled":
        loop = (
            f"sampled-data loop at that equilibrium, at {spec.rate:g} Hz with delay {spec.delay} (the "
            "library's poles_sampled: zero-order hold, held gravity, no filter, kd = ki = 0), has every "
            "eigenvalue inside the unit circle, in joint coordinates with nothing removed (there is no "
            "structural mode: the Jacobian rows it acts on are proven square and invertible over the "
            "box), proven "
        )
        stein = (
            "by P(x), affine over the box and > 0 at its centre, with P(x) - Phi(x)^T P(x) Phi(x) > 0 "
            "verified in ball arithmetic over the whole box"
        )
        mobius = (
            "by the Routh-Hurwitz (Lienard-Chipart) conditions on q(w) = det(w (I + Phi) - (Phi - I)), "
            "whose roots are the eigenvalues z mapped by w = (z - 1) / (z + 1) (the unit disc onto the "
            "left half plane), enclosed over the whole box with Phi in Taylor models"
        )
        if _mobius_applies(spec):
            loop += (mobius if _states(spec) <= MOBIUS_FIRST else f"{stein}, or {mobius}") + "."
            refuted = (
                "(a coefficient or a Hurwitz determinant of q proven < 0, which puts an eigenvalue outside "
                "the unit circle at every point; or det(I - Phi), det(I + Phi) and q's Hurwitz determinant "
                "Delta_(N-1), or a part of q(i w) of one sign, proven nonzero: no eigenvalue crosses the "
                "unit circle in the box"
                + ("" if _states(spec) <= MOBIUS_FIRST else "; or Stein's inertia theorem")
                + ") with a verified counterexample (|z| > 1)"
            )
        else:
            loop += stein + "."
            refuted = "(Stein's inertia theorem) with a verified counterexample (|z| > 1)"
    elif len(_loop(spec).rows) <= hurwitz.MAX_ROWS:
        loop = (
            "frozen closed loop at that equilibrium has all its poles but the structural zeros in the "
            "open left half plane (its controlled coordinates are locally exponentially stable), proven "
            "by the Routh-Hurwitz (Lienard-Chipart) conditions on its characteristic polynomial, "
            "enclosed in ball arithmetic over the whole box (and every k of its interval)."
        )
        refuted = (
            "(a coefficient or a Hurwitz determinant of the characteristic polynomial proven < 0, which "
            "puts a pole in the right half plane at every point; or its constant coefficient proven "
            "nonzero, and its Hurwitz determinant Delta_(n-1) too or a part of p(i w) of one sign: no "
            "pole crosses the imaginary axis in the box) with a verified counterexample"
        )
    else:
        loop = (
            "frozen closed loop at that equilibrium has all its poles but the structural zeros in the "
            "open left half plane (its controlled coordinates are locally exponentially stable), proven "
            "by a Lyapunov matrix verified in ball arithmetic over the whole box."
        )
        refuted = "(inertia theorem) with a verified counterexample"
    return (
        f"Certified means: for every configuration in a stable box (and every k of its interval), the {loop} "
        f"It says nothing of motion through the box. Unstable boxes are proven unstable at every point "
        f"{refuted} at the centre. No floating-point tolerance enters a decision."
    )


def report(spec: Spec, result: dict, hashes: dict, wall: float) -> str:
    leaves = result["leaves"]
    share = fractions(spec, leaves)
    arm = spec.arm
    sel = _selected(spec)
    box = ", ".join(
        f"{joint_label(spec.arm, j)} in [{lo * _unit(spec, j)[0]:.6g}, {hi * _unit(spec, j)[0]:.6g}] "
        f"{_unit(spec, j)[1]}"
        for j, lo, hi in zip(spec.joints, spec.lower, spec.upper)
    )
    held = _held(spec)
    lines = [
        f"# hybridgen certify: {arm.name}, {spec.formulation}, position-controlled rows: {sel}",
        "",
        f"Box: {box}" + (f"; held: {held}" if held else ""),
        (
            f"Contact: K_e = k diag(1 - S), k in [{spec.stiffness[0]:g}, {spec.stiffness[1]:g}] N/m, "
            f"kf = {_gains(spec.kf)}"
            if spec.stiffness
            else "Free space (no contact)."
        ),
        f"Gains: kp = {_gains(spec.kp)}, kv = {_gains(spec.kv)}; "
        f"minimum normalized width {spec.min_width:g}.",
        "",
        _meaning(spec),
        "",
        "| status | fraction of the box (normalized coordinates) |",
        "|---|---|",
        *(f"| {s} | {100 * share[s]:.3f} % |" for s in STATUSES),
        "",
        f"Boxes: {len(leaves)} leaves; {result['evaluated']} evaluated in this run, {result['resumed']} "
        f"from the journal; {result['workers']} Dask worker(s); branch and bound {result['seconds']:.1f} s; "
        f"wall time {wall:.1f} s.",
    ]
    # 'undecided' is two answers: the proof failed at the minimum width, or the search stopped
    why = Counter(leaf["reason"] for leaf in leaves if leaf["status"] == "undecided")
    if why:
        counts = "; ".join(f"{n} {reason}" for reason, n in why.most_common())
        lines.append(f"Undecided boxes: {counts}.")
    split = result.get("split") or {}
    if split and share["stable"] == share["unstable"] == 0.0:
        # nothing decided: 'not reached' alone reads as 'give it more time', when the proof
        # failed on every box at every width tried
        counts = "; ".join(f"{n}: {reason or 'no reason recorded'}" for reason, n in split.items())
        lines.append(
            f"No box was decided: {sum(split.values())} were evaluated and split, none proven at "
            f"its width ({counts}). "
            "More time splits further; where the enclosures are too wide at any width tried, a "
            "smaller --box or fewer boxed joints is what can help (hybridgen docs certify)."
        )
    if len(spec.joints) == 1 and spec.stiffness is None:
        scale, unit = _unit(spec, spec.joints[0])
        lines += ["", f"Along {joint_label(spec.arm, spec.joints[0])}, {unit}:", ""]
        for status, lo, hi in intervals(spec, leaves):
            lines.append(f"- {status:9s} [{lo * scale:.4f}, {hi * scale:.4f}]")
    examples = [leaf for leaf in leaves if "counterexample" in leaf]
    inside = [leaf for leaf in examples if leaf["status"] == "undecided"]  # they bracket a crossing
    if examples:
        lines += [
            "",
            f"Counterexamples (verified unstable poles): {len(examples)}; those in undecided boxes, "
            "then the first five others:",
            "",
        ]
        for leaf in inside + [leaf for leaf in examples if leaf["status"] != "undecided"][:5]:
            c = leaf["counterexample"]
            worst = max(c["poles"], key=lambda p: p[0] if spec.loop != "sampled" else math.hypot(p[0], p[1]))
            where = ", ".join(
                f"{joint_label(spec.arm, j)} = {c['q'][j] * _unit(spec, j)[0]:.6g}" for j in spec.joints
            )
            lines.append(
                f"- {where}"
                + (f", k = {c['k']:.6g}" if c["k"] else "")
                + f" ({leaf['status']} box): pole {worst[0]:.6g} {worst[1]:+.6g}j (+/- {worst[2]:.1e})"
                + (f"; the C library: {leaf['library_margin']:.6g}" if "library_margin" in leaf else "")
                + (
                    f", |z| = {math.hypot(worst[0], worst[1]):.9g}; the C library's radius: "
                    f"{leaf['library_radius']:.9g}"
                    if "library_radius" in leaf
                    else ""
                )
            )
    lines += ["", "Hashes (sha256):", ""] + [f"- {name}: {value}" for name, value in hashes.items()]
    return "\n".join(lines) + "\n"


COLOURS = {"stable": "#3a9a4a", "unstable": "#c8453a", "undecided": "#b0b0b0"}


def figure(spec: Spec, leaves: list[dict], path: Path) -> Path:
    """The certified map: boxes coloured by status over the first one or two dimensions (boxed
    joints, then log10 k); more dimensions are projected (boxes drawn translucent over each other)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch, Rectangle

    def axis(d, box):
        if d < len(spec.joints):
            s = _unit(spec, spec.joints[d])[0]
            return box["lower"][d] * s, box["upper"][d] * s
        return math.log10(box["k"][0]), math.log10(box["k"][1])

    def label(d):
        if d < len(spec.joints):
            return f"{joint_label(spec.arm, spec.joints[d])}, {_unit(spec, spec.joints[d])[1]}"
        return "log10 k (N/m)"

    dims = spec.dims()
    root = spec.root()
    zoom = None  # 1-D: a window on the first undecided run, within the root box
    runs = [r for r in intervals(spec, leaves) if r[0] == "undecided"] if dims == 1 else []
    if runs:
        scale = _unit(spec, spec.joints[0])[0]
        lo, hi = runs[0][1] * scale, runs[0][2] * scale
        pad = max(5 * (hi - lo), 0.5)
        x0, x1 = axis(0, root)
        window = (max(lo - pad, x0), min(hi + pad, x1))
        # a wide run (a budget's unreached box) padded would show the whole map again, or more:
        # the second panel only where it narrows the view (the sliver at a crossing)
        zoom = (lo, hi, window) if window[1] - window[0] < x1 - x0 else None
    fig, axes = plt.subplots(2 if zoom else 1, 1, figsize=(8, 4.8 if zoom else (3.2 if dims == 1 else 6)))
    axes = list(np.atleast_1d(axes))
    alpha = 1.0 if dims <= 2 else 0.3
    for n, ax in enumerate(axes):
        for leaf in leaves:
            x0, x1 = axis(0, leaf)
            y0, y1 = axis(1, leaf) if dims >= 2 else (0.0, 1.0)
            ax.add_patch(
                Rectangle((x0, y0), x1 - x0, y1 - y0, color=COLOURS[leaf["status"]], alpha=alpha, lw=0)
            )
        ax.set_xlim(*axis(0, root))
        ax.set_ylim(*(axis(1, root) if dims >= 2 else (0, 1)))
        ax.set_xlabel(label(0))
        if dims >= 2:
            ax.set_ylabel(label(1))
        else:
            ax.set_yticks([])
        if n == 1:
            lo, hi, window = zoom
            ax.set_xlim(*window)
            ax.set_title(f"zoom: undecided [{lo:.3f}, {hi:.3f}]", fontsize=9)
    axes[0].legend(
        handles=[Patch(color=COLOURS[s], label=s) for s in STATUSES], loc="upper right", fontsize=8
    )
    # the second line says which loop the map is of: the same box certifies differently for
    # another selection, another --at or in contact
    held = _held(spec)
    where = (
        f"position rows: {_selected(spec)}"
        + (f"; held: {held}" if held else "")
        + (f"; k in [{spec.stiffness[0]:g}, {spec.stiffness[1]:g}] N/m" if spec.stiffness else "; free space")
        + (f"; sampled at {spec.rate:g} Hz, delay {spec.delay}" if spec.loop == "sampled" else "")
    )
    axes[0].set_title(
        f"{spec.arm.name}, {spec.formulation}: certified map"
        + (" (projection)" if dims > 2 else "")
        + "\n"
        + textwrap.fill(where, 90),
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
