"""hybridgen certify (gen/analysis/balls.py, gen/analysis/certify.py, gen/cli/certify.py): the ball
enclosures contain the C library's values, a box known stable is certified and one known unstable
refuted with a verified counterexample, a perturbed certificate is rejected, an interrupted run
resumes from its journal, and the Dask scheduler path runs against a loopback scheduler."""

from __future__ import annotations

import hashlib
import json
import logging
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

try:  # the test extra installs them; only a hand-made environment may lack them (CI must not)
    import dask.distributed  # noqa: F401
    import flint
except ImportError as exc:
    if os.environ.get("CI"):
        raise
    pytest.skip(f"{exc}: pip install 'hybridgen[certify]'", allow_module_level=True)

from conftest import ROOT, copy_sources, model_at  # noqa: E402
from hybridgen import load  # noqa: E402
from hybridgen.analysis import balls, certify, hurwitz, paper, taylor  # noqa: E402
from hybridgen.cli import certify as cli_certify  # noqa: E402
from hybridgen.cli.app import main  # noqa: E402
from hybridgen.kit import build  # noqa: E402

ARM = "an_hollerbach_2r"
S = (0.0, 1.0)
DEG = math.pi / 180
# The C library computes the same matrices in double precision by another order of operations
# (an SVD or an elimination for P, M's Cholesky factor): a few hundred flops on matrices of
# condition <= 1e3 here, so its error is below 1e3 * 300 * 2.2e-16 ~ 7e-11 of the largest entry;
# 1e-9 of it is that bound with room, and far below the width of any box tested (>= 1e-3 of it).
ROUNDING = 1e-9


NO_VARIABLES = taylor.Box.of([])  # the box of a point: models of it are exact numbers


def _exact(c) -> "taylor.Scalar":
    """A number as a model of no variables (the Hurwitz test's coefficients of a thin box)."""
    return taylor.Scalar.constant(float(c), NO_VARIABLES)


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """A compiled copy of generated/an_hollerbach_2r for the command's --library."""
    out = copy_sources(ROOT / "generated" / ARM, tmp_path_factory.mktemp("lib"))
    build.compile_library(out, ARM)
    return out


@pytest.fixture(scope="module")
def lib2r(folder):
    from hybridgen.arm import armfile

    return armfile.load(ROOT / "arms" / f"{ARM}.yaml"), load(folder)


@pytest.fixture(scope="module")
def fresh(tmp_path_factory, folder):
    """An uninterrupted run on a LocalCluster: (its boxes, its certify.json)."""
    out = tmp_path_factory.mktemp("fresh") / "out"
    assert _run(out, folder) == 0
    return _leaves(out)


def _spec(arm, formulation, lower=1.0, upper=179.0, stiffness=None, min_width=2.0**-10):
    return certify.Spec(
        arm,
        formulation,
        S,
        tuple(paper.KP),
        tuple(paper.KV),
        (0.0, 0.0),
        (1,),
        (lower * DEG,),
        (upper * DEG,),
        (0.0, 0.0),
        stiffness,
        min_width,
    )


def _q_box(lo, hi):
    return balls.matrix([[balls.exact(0.0)], [balls.interval(lo, hi)]])


# ------------------------------------------------------------------ enclosures
@pytest.mark.parametrize("formulation", ["original", "min_norm"])
@pytest.mark.parametrize("contact", [False, True])
def test_enclosures_contain_the_library(lib2r, formulation, contact):
    """Over a 2-degree box of theta2 (and k in [1e4, 1.1e4]), the ball state matrix contains the C
    library's closed_loop (closed_loop_contact) at 20 random points, widened by ROUNDING; at a
    point the balls are thin (radius < 1e-12 of the largest entry), so containment says something."""
    arm, lib = lib2r
    Sm, kf = np.diag(S), np.array([1.0, 0.0])
    spring = np.diag([1.0, 0.0]) if contact else None
    loop = balls.loop(arm, formulation, Sm, paper.KP, paper.KV, kf, spring)
    lo, hi = 100 * DEG, 102 * DEG
    k_lo, k_hi = 1e4, 1.1e4
    A_box = loop.state_matrix(_q_box(lo, hi), balls.interval(k_lo, k_hi) if contact else None)
    rng = np.random.default_rng(1)
    for t, k in zip(rng.uniform(lo, hi, 20), rng.uniform(k_lo, k_hi, 20)):
        q = np.array([0.0, t])
        if contact:
            A = lib.closed_loop_contact(q, Sm, paper.KP, paper.KV, kf, np.diag([k, 0.0]), formulation)
        else:
            A = lib.closed_loop(q, Sm, paper.KP, paper.KV, formulation)
        slack = ROUNDING * np.abs(A).max()
        assert balls.contains(A_box, A, slack).all()
        A_point = loop.state_matrix(q, balls.exact(k) if contact else None)
        assert balls.radius(A_point).max() < 1e-12 * np.abs(A).max()
        assert balls.contains(A_point, A, slack).all()


@pytest.mark.parametrize("formulation", ["original", "min_norm"])
def test_reduced_loop_has_the_library_poles_and_is_contained(lib2r, formulation):
    """The reduced matrix at a point has the library's non-structural poles (eigenvalues agree to
    1e-9 of the largest: both are well separated here); over a box its centred enclosure contains
    the point matrices at 20 random points (the enclosure's own soundness, mean-value form
    included)."""
    arm, lib = lib2r
    loop = balls.loop(arm, formulation, np.diag(S), paper.KP, paper.KV)
    lo, hi = 60 * DEG, 61 * DEG
    Kb, Db = loop.reduced(_q_box(lo, hi))
    for t in np.random.default_rng(2).uniform(lo, hi, 20):
        q = np.array([0.0, t])
        Kr, Dr = loop.reduced(q)
        A = balls.mid(balls.scaled(Kr, Dr, 1.0))
        re, im, n_structural, _ = lib.poles(q, np.diag(S), paper.KP, paper.KV, formulation)
        mine = np.sort_complex(np.linalg.eigvals(A))
        theirs = np.sort_complex((re + 1j * im)[: 4 - n_structural])
        assert np.allclose(mine, theirs, rtol=0, atol=1e-9 * np.abs(theirs).max())
        assert balls.contains(Kb, balls.mid(Kr)).all() and balls.contains(Db, balls.mid(Dr)).all()


def test_singular_jacobian_is_not_proven():
    """theta2 = 0 (J singular) inside the box: ORIGINAL's J^-1 and MIN_NORM's rank cannot be proven."""
    from hybridgen.arm import armfile

    arm = armfile.load(ROOT / "arms" / f"{ARM}.yaml")
    for formulation in ("original", "min_norm"):
        loop = balls.loop(arm, formulation, np.diag([1.0, 1.0]), paper.KP, paper.KV)
        with pytest.raises(balls.NotProven):
            loop.reduced(_q_box(-1 * DEG, 1 * DEG))


# ------------------------------------------------------------------ proofs
def _reference_margins(lib, lo, hi, formulation):
    return [
        lib.poles(np.array([0.0, t]), np.diag(S), paper.KP, paper.KV, formulation)[3]
        for t in np.linspace(lo, hi, 41)
    ]


def test_box_known_stable_is_certified(lib2r):
    """theta2 in [100, 102] deg, ORIGINAL: the library's margin is < -5 1/s at 41 points across it
    (independent evidence that it is stable) and the box is certified by the Hurwitz test, and by
    a Lyapunov matrix alone, each record rechecking."""
    arm, lib = lib2r
    assert max(_reference_margins(lib, 100 * DEG, 102 * DEG, "original")) < -5
    spec = _spec(arm, "original")
    box = {"id": "t", "lower": [100 * DEG], "upper": [102 * DEG], "k": None}
    record = certify.decide(spec, box)
    assert record["status"] == "stable" and record["P"] == {"method": "hurwitz"}
    assert certify.recheck(spec, record)
    record = certify.decide(spec, box, proofs=("lyapunov",))
    assert record["status"] == "stable"
    assert certify.recheck(spec, record)
    assert np.all(np.linalg.eigvalsh(np.array(record["P"])) > 0)


def test_box_known_unstable_is_refuted_with_a_verified_counterexample(lib2r):
    """theta2 in [60, 61] deg, ORIGINAL (the paper: unstable below ~79.68 deg): refuted; the
    counterexample's largest pole is the library's margin there, within its enclosure radius plus
    ROUNDING of the largest pole."""
    arm, lib = lib2r
    assert min(_reference_margins(lib, 60 * DEG, 61 * DEG, "original")) > 5
    spec = _spec(arm, "original")
    record = certify.decide(spec, {"id": "t", "lower": [60 * DEG], "upper": [61 * DEG], "k": None})
    assert record["status"] == "unstable"
    c = record["counterexample"]
    worst = max(c["poles"], key=lambda p: p[0])
    margin = lib.poles(np.array(c["q"]), np.diag(S), paper.KP, paper.KV, "original")[3]
    assert worst[0] - worst[2] > 0  # the enclosure lies in the right half plane
    assert abs(worst[0] - margin) <= worst[2] + ROUNDING * max(abs(p[0]) for p in c["poles"])


def test_wall_box_known_stable_is_certified(lib2r):
    """In contact (K_e = k diag(1, 0), the wall normal to x), MIN_NORM, theta2 in [60, 60.2] deg,
    k in [1e3, 1.01e3] N/m: the library's contact margin is < -3 1/s at 5 x 5 points of the box
    (docs/contact.md: about -4.2 at 60 deg) and the box is certified, its P rechecked."""
    arm, lib = lib2r
    kf = np.zeros(2)
    margins = [
        lib.poles_contact(
            np.array([0.0, t]), np.diag(S), paper.KP, paper.KV, kf, np.diag([k, 0.0]), "min_norm"
        )[3]
        for t in np.linspace(60 * DEG, 60.2 * DEG, 5)
        for k in np.linspace(1e3, 1.01e3, 5)
    ]
    assert max(margins) < -3
    spec = _spec(arm, "min_norm", stiffness=(1e3, 1e6))
    box = {"id": "t", "lower": [60 * DEG], "upper": [60.2 * DEG], "k": [1e3, 1.01e3]}
    record = certify.decide(spec, box)
    assert record["status"] == "stable" and certify.recheck(spec, record)


KF_WALL = (1.0, 0.0)  # the wall's force gain on the x row, as docs/contact.md's wall runs use


def _wall_spec(arm, formulation):
    return certify.Spec(
        arm,
        formulation,
        S,
        tuple(paper.KP),
        tuple(paper.KV),
        KF_WALL,
        (1,),
        (1 * DEG,),
        (179 * DEG,),
        (0.0, 0.0),
        (1e3, 1e6),
    )


def _wall_margins(lib, formulation, lo, hi, k_lo, k_hi):
    """The C library's contact margin (largest real part, 1/s) on a 5 x 5 grid of the box, k
    geometric: the independent evidence of a box's status."""
    return [
        lib.poles_contact(
            np.array([0.0, t]),
            np.diag(S),
            paper.KP,
            paper.KV,
            np.array(KF_WALL),
            np.diag([k, 0.0]),
            formulation,
        )[3]
        for t in np.linspace(lo, hi, 5)
        for k in np.geomspace(k_lo, k_hi, 5)
    ]


def test_stiffness_interval_is_decided_at_its_two_ends(lib2r):
    """MIN_NORM against the wall, theta2 in [60, 60.1] deg, k in [1e3, 3e3] N/m (kf = 1): the
    library's margin is < -3 1/s on a grid of the box (docs/contact.md: about -3.6 at 60 deg).
    k taken as one ball, the box is not decided (Ar's enclosure is as wide as the spring's
    rise, with the best candidate at its midpoint); taken at its two ends it is certified, with
    a P(q, k) that rechecks. A P whose two ends differ outside the position block (one ulp of
    the velocity block) is rejected by the structure check, and the centre's P held constant,
    which numpy at the box's centre shows violating the Lyapunov inequality at k = 3e3, is
    rejected."""
    arm, lib = lib2r
    lo, hi, k = 60 * DEG, 60.1 * DEG, [1e3, 3e3]
    assert max(_wall_margins(lib, "min_norm", lo, hi, *k)) < -3
    spec = _wall_spec(arm, "min_norm")
    kind = certify.LOOPS["continuous"]
    A_ball, _ = kind.matrix(spec, [lo], [hi], k)
    P_ball = certify.candidate(balls.mid(A_ball))
    assert not balls.positive_definite(kind.residual(A_ball, P_ball))
    box = {"id": "t", "lower": [lo], "upper": [hi], "k": k}
    record = certify.decide(spec, box, proofs=("lyapunov",))
    assert record["status"] == "stable" and certify.recheck(spec, record)
    P = record["P"]
    P_lo, P_hi = np.array(P["k_lo"]), np.array(P["k_hi"])
    assert not np.array_equal(P_lo, P_hi) and np.array_equal(P_lo[2:, :], P_hi[2:, :])
    off = P_hi.copy()
    off[3, 3] = np.nextafter(off[3, 3], np.inf)
    assert not certify.recheck(spec, record, {**P, "k_hi": off.tolist()})
    # the centre's P, constant: by numpy at the box's centre in q and k = 3e3, a violation
    _, (P_c, _, _), _ = certify._attempt(spec, box)
    Kr, Dr = certify._loop(spec).reduced(np.array([0.0, 0.5 * (lo + hi)]), balls.exact(3e3))
    A_hi = balls.mid(balls.scaled(Kr, Dr, record["omega"]))
    assert np.linalg.eigvalsh(-(A_hi.T @ P_c + P_c @ A_hi))[0] < -0.1
    assert not certify.recheck(spec, record, P_c)
    # the argument itself: between the ends (numpy at 50 random points of the box), P(q, k) and
    # -(Ar^T P + P Ar) are positive definite (a check of the proof's algebra, not part of it)
    c = float(balls.interval(lo, hi).mid())
    rng = np.random.default_rng(3)
    for t, kk in zip(rng.uniform(lo, hi, 50), rng.uniform(*k, 50)):
        u = (kk - k[0]) / (k[1] - k[0])
        Pk = (1 - u) * P_lo + u * P_hi + (t - c) * np.array(P["dq"][0])
        Kr, Dr = certify._loop(spec).reduced(np.array([0.0, t]), balls.exact(kk))
        A = balls.mid(balls.scaled(Kr, Dr, record["omega"]))
        assert np.linalg.eigvalsh(Pk)[0] > 0 and np.linalg.eigvalsh(-(A.T @ Pk + Pk @ A))[0] > 0


def test_original_wall_box_is_refuted_with_a_verified_counterexample(lib2r):
    """ORIGINAL against the wall, theta2 in [60, 60.1] deg, k in [1e3, 3e3] N/m: the library's
    margin is > 5 1/s on a grid of the box (docs/contact.md: unstable for 0 < theta2 < 90 deg,
    ~20 1/s at 60 deg); refuted at both k-ends, the counterexample's largest pole the library's
    margin there within its enclosure radius plus ROUNDING of the largest pole."""
    arm, lib = lib2r
    lo, hi, k = 60 * DEG, 60.1 * DEG, [1e3, 3e3]
    assert min(_wall_margins(lib, "original", lo, hi, *k)) > 5
    spec = _wall_spec(arm, "original")
    record = certify.decide(spec, {"id": "t", "lower": [lo], "upper": [hi], "k": k})
    assert record["status"] == "unstable"
    c = record["counterexample"]
    assert k[0] < c["k"] < k[1]
    worst = max(c["poles"], key=lambda p: p[0])
    Ke = np.diag([c["k"], 0.0])
    margin = lib.poles_contact(
        np.array(c["q"]), np.diag(S), paper.KP, paper.KV, np.array(KF_WALL), Ke, "original"
    )[3]
    assert worst[0] - worst[2] > 0
    assert abs(worst[0] - margin) <= worst[2] + ROUNDING * max(abs(p[0]) for p in c["poles"])


def _characteristic_at(parts_of, q_point, k):
    """The Hurwitz module's coefficients b_1 .. b_n at one point: each sum_j G_j k^j, G_j enclosed
    over the box (its Taylor model's enclosure), k exact."""
    b = hurwitz.characteristic(parts_of)
    out = []
    for coefficient in b[1:]:
        total = balls.exact(0.0)
        for power, scalar in coefficient.items():
            total = total + scalar.enclosure() * balls.exact(k) ** power
        out.append(total)
    return out


@pytest.mark.parametrize("formulation", ["min_norm", "original"])
def test_hurwitz_polynomial_contains_the_library(lib2r, formulation):
    """The characteristic polynomial det(s I - Ar) that the Hurwitz test encloses over the box
    theta2 in [60, 61] deg, as a polynomial in k, contains at 20 random points of the box and
    k in [1e3, 1e6] the coefficients numpy computes from the C library's closed_loop_contact
    (np.poly of its eigenvalues; the wall has no structural poles). numpy's coefficient m is a
    sum of products of m eigenvalues, each rounded to ~1e-13 relative after the eigenvalues'
    own backward error (the matrix's entries <= 1e6 and well scaled here): 1e-9 of the sum of
    those products' magnitudes bounds its error with room."""
    arm, lib = lib2r
    spec = _wall_spec(arm, formulation)
    lo, hi = 60 * DEG, 61 * DEG
    parts_of = certify._loop(spec).parts_in_k(_q_box(lo, hi))
    rng = np.random.default_rng(7)
    for t, k in zip(rng.uniform(lo, hi, 20), np.exp(rng.uniform(math.log(1e3), math.log(1e6), 20))):
        A = lib.closed_loop_contact(
            np.array([0.0, t]),
            np.diag(S),
            paper.KP,
            paper.KV,
            np.array(KF_WALL),
            np.diag([k, 0.0]),
            formulation,
        )
        values = np.linalg.eigvals(A)
        numpy_b, scale = np.real(np.poly(values))[1:], np.poly(-np.abs(values))[1:]
        # the enclosure is over the whole box, so it holds at each point t inside it
        enclosed = _characteristic_at(parts_of, t, k)
        for ball, value, size in zip(enclosed, numpy_b, scale):
            assert (ball + flint.arb(0, ROUNDING * size)).contains(flint.arb(value))


def test_hurwitz_criterion_matches_the_roots():
    """The Lienard-Chipart test as the module builds it (its Hurwitz determinants) on 300 random
    real polynomials of degree 4 and 6 (thin coefficients, exact): proven stable exactly when
    numpy's roots all have Re < 0, away from the boundary (|max Re| > 1e-6 of the roots' size),
    and proven unstable (a coefficient or a Hurwitz determinant proven < 0) otherwise; and
    Orlando's formula, Delta_(n-1) = +- prod_(i<j) (l_i + l_j), holds."""
    rng = np.random.default_rng(11)
    for trial in range(300):
        n = 4 if trial % 2 else 6
        roots = []
        while len(roots) < n:
            re = rng.normal(-0.3, 1.0)
            if len(roots) + 2 <= n and rng.random() < 0.6:
                im = abs(rng.normal(0, 2.0))
                roots += [complex(re, im), complex(re, -im)]
            else:
                roots.append(complex(re, 0.0))
        coeffs = np.real(np.poly(roots))
        b = [{0: _exact(c)} for c in coeffs]
        worst = max(r.real for r in roots)
        if abs(worst) < 1e-6 * max(1.0, max(abs(r) for r in roots)):
            continue
        conditions = [b[m][0] for m in range(1, n + 1)] + [
            hurwitz.hurwitz_determinant(b, m)[0] for m in range(n - 1, 2, -2)
        ]
        proven = all(bool(c.enclosure() > 0) for c in conditions)
        assert proven == (worst < 0), (roots, [c.enclosure() for c in conditions])
        # unstable: one of those proven < 0 (each is >= 0 where every root has Re <= 0)
        assert hurwitz._verdict(b, 1.0, 1.0).status == ("stable" if worst < 0 else "unstable"), roots
        orlando = np.prod([roots[i] + roots[j] for i in range(n) for j in range(i + 1, n)]).real
        last = float(hurwitz.hurwitz_determinant(b, n - 1)[0].enclosure().mid())
        assert abs(abs(last) - abs(orlando)) <= 1e-9 * max(1.0, abs(orlando))


@pytest.mark.parametrize(
    "coefficients, constant",
    [
        ([1, 2, -2, -8, -8], True),  # roots 2, -2, -1 +- i: Delta_3 = 0, the odd part -8 - 2 x of one sign
        ([1, 4, 7, 16, 12], False),  # roots +-2i, -1, -3: on the axis, Delta_3 = 0, both parts change sign
    ],
)
def test_constant_count_needs_no_root_on_the_axis(coefficients, constant):
    """The refutation's premise (no root crosses the imaginary axis in the box) at a polynomial
    whose Delta_3 is 0: accepted for a real pair +-2 (the odd part of p(i w) has no positive
    root), refused for a pair on the axis, whose coefficients and Hurwitz determinants are all
    >= 0: not refuted at all. Exact thin coefficients."""
    b = [{0: _exact(c)} for c in coefficients]
    assert not hurwitz.hurwitz_determinant(b, 3)  # exactly 0: no term left
    assert hurwitz._one_signed_part(b, 1.0, 1.0) == constant
    assert (hurwitz._verdict(b, 1.0, 1.0).status != "") == constant


def test_hurwitz_certifies_the_whole_stiffness_interval(lib2r):
    """MIN_NORM against the wall, theta2 in [60, 61] deg, every k in [1e3, 1e6] N/m at once: the
    library's margin is < -0.1 1/s on a 5 x 5 grid of the box (docs/certify.md: the wall mode's
    damping is 3-11 1/s); certified by the Hurwitz test, and the record rechecks. The same
    record moved onto theta2 = 90 deg, where the library's margin is 0 (the wall mode undamped,
    the Done-when's zero-margin sliver), is rejected, and a box around 90 deg is not certified."""
    arm, lib = lib2r
    lo, hi, k = 60 * DEG, 61 * DEG, [1e3, 1e6]
    assert max(_wall_margins(lib, "min_norm", lo, hi, *k)) < -0.1
    spec = _wall_spec(arm, "min_norm")
    record = certify.decide(spec, {"id": "t", "lower": [lo], "upper": [hi], "k": k})
    assert record["status"] == "stable" and record["P"] == {"method": "hurwitz"}
    assert certify.recheck(spec, record)
    at_90 = [
        lib.poles_contact(
            np.array([0.0, 90 * DEG]),
            np.diag(S),
            paper.KP,
            paper.KV,
            np.array(KF_WALL),
            np.diag([kk, 0.0]),
            "min_norm",
        )[3]
        for kk in (1e3, 1e6)
    ]
    assert min(at_90) > -1e-9
    moved = {**record, "lower": [89.9 * DEG], "upper": [90.1 * DEG]}
    assert not certify.recheck(spec, moved)
    assert certify.decide(spec, {"id": "t", **moved})["status"] != "stable"


def test_hurwitz_refutes_an_unstable_box_with_a_verified_counterexample(lib2r):
    """ORIGINAL against the wall, theta2 in [60, 61] deg, k in [1e3, 1e6] N/m: the library's
    margin is > 1 1/s on a grid of the box (unstable below 90 deg); the Hurwitz test proves one
    of its quantities < 0 over the box, so every point has a pole with a positive real part,
    and the centre is a verified counterexample: refuted, the counterexample's largest pole the
    library's margin within its enclosure radius plus ROUNDING."""
    arm, lib = lib2r
    lo, hi, k = 60 * DEG, 61 * DEG, [1e3, 1e6]
    assert min(_wall_margins(lib, "original", lo, hi, *k)) > 1
    spec = _wall_spec(arm, "original")
    verdict = hurwitz.decide(certify._loop(spec), _q_box(lo, hi), *k)
    assert verdict.status == "unstable" and "proven < 0" in verdict.reason
    record = certify.decide(spec, {"id": "t", "lower": [lo], "upper": [hi], "k": k})
    assert record["status"] == "unstable"
    c = record["counterexample"]
    worst = max(c["poles"], key=lambda p: p[0])
    margin = lib.poles_contact(
        np.array(c["q"]),
        np.diag(S),
        paper.KP,
        paper.KV,
        np.array(KF_WALL),
        np.diag([c["k"], 0.0]),
        "original",
    )[3]
    assert worst[0] - worst[2] > 0
    assert abs(worst[0] - margin) <= worst[2] + ROUNDING * max(abs(p[0]) for p in c["poles"])


WALL_MIN_WIDTH = 2.0**-14  # 0.011 deg of theta2 by 0.04 % of log10 k: docs/certify.md's wall run


def test_wall_min_norm_certified_but_for_the_zero_margin_sliver(lib2r, folder, tmp_path):
    """Issue 23's Done-when on the wall, through the command: MIN_NORM against the wall normal to
    x, k in [1e3, 1e6] N/m, theta2 in [1, 179] deg, at docs/certify.md's minimum width. Every box
    is decided but those within 0.05 deg of theta2 = 90 deg, where the library's margin is 0 (the
    wall mode undamped); nothing is refuted (the library's margin is < 0 everywhere else, so a
    refuted box would be wrong); the stable boxes hold only margins < 0 at 100 random points
    (the independent evidence; a point within 0.05 deg of 90 deg is left out, its margin is
    within rounding of 0)."""
    arm, lib = lib2r
    out = tmp_path / "wall"
    status = main(
        [
            "certify", ARM, "--formulation", "min_norm", "--box", "q2=1deg:179deg",
            "--stiffness", "1e3:1e6", "--kf", "1,0", "--min-width", str(WALL_MIN_WIDTH),
            "--workers", "1", "--library", str(folder), "--out", str(out),
        ]
    )  # fmt: skip
    assert status == 0
    boxes = json.loads((out / "certify.json").read_text())["boxes"]
    assert {b["status"] for b in boxes} <= {"stable", "undecided"}
    for b in boxes:
        if b["status"] == "undecided":
            assert 89.95 * DEG <= b["lower"][0] and b["upper"][0] <= 90.05 * DEG, b
    stable, KF = [b for b in boxes if b["status"] == "stable"], np.array(KF_WALL)
    rng = np.random.default_rng(13)
    for b in rng.choice(stable, 100):
        t = rng.uniform(b["lower"][0], b["upper"][0])
        k = math.exp(rng.uniform(math.log(b["k"][0]), math.log(b["k"][1])))
        if abs(t - 90 * DEG) > 0.05 * DEG:
            Ke = np.diag([k, 0.0])
            margin = lib.poles_contact(
                np.array([0.0, t]), np.diag(S), paper.KP, paper.KV, KF, Ke, "min_norm"
            )[3]
            assert margin < 0, (t / DEG, k, margin)
    share = [
        (b["upper"][0] - b["lower"][0]) / (178 * DEG) * math.log(b["k"][1] / b["k"][0]) / math.log(1e3)
        for b in boxes
        if b["status"] == "undecided"
    ]
    assert sum(share) < 1e-3  # the sliver: 0.1 deg of 178


def test_hurwitz_cuts_k_where_its_proof_stops(lib2r):
    """A contact box the Hurwitz test does not decide is cut at the stiffness where one side
    passed every condition: MIN_NORM, theta2 in [178.3046875, 179] deg (0.7 deg wide, by the
    stretched arm: at the stiff end of k in [1e3, 1e6] N/m the test needs a narrower box), is
    split in k at a cut
    inside the interval, and one side of it is then certified; a box of the minimum width
    in theta2 across 90 deg (margin 0 at every k) that no piece of k passes is undecided
    without halving k, whose width is not what failed."""
    arm, _ = lib2r
    spec = _wall_spec(arm, "min_norm")
    from dataclasses import replace

    spec = replace(spec, min_width=WALL_MIN_WIDTH)
    box = {"id": "t", "lower": [178.3046875 * DEG], "upper": [179 * DEG], "k": [1e3, 1e6]}
    record = certify.decide(spec, box)
    assert record["status"] == "split" and record["axis"] == 1 and 1e3 < record["at"] < 1e6
    low, high = certify.children(spec, record)
    assert low["k"] == [1e3, record["at"]] and high["k"] == [record["at"], 1e6]
    assert "stable" in {certify.decide(spec, side)["status"] for side in (low, high)}
    width = 0.9 * 178 * DEG * WALL_MIN_WIDTH  # below the minimum width, whatever the rounding
    sliver = {"id": "t", "lower": [90 * DEG - width / 2], "upper": [90 * DEG + width / 2], "k": [1e3, 1e6]}
    assert certify.decide(spec, sliver)["status"] == "undecided"


@pytest.mark.parametrize(
    "share, q_width, axis",
    [(0.6, 0.01, 1), (0.1, 0.01, 0), (0.1, 2.0**-15, 1)],
)
def test_a_sliver_of_k_is_not_cut_off_while_q_can_be_halved(lib2r, share, q_width, axis):
    """Where the proven side of k is a sliver (below K_CUT_SHARE of log k), q is halved instead
    while it is wider than the minimum width: cutting k would certify one sliver per box (the
    Panda's soft-k contact mode crept by 1/64 of log k a box); at q's minimum width k is cut,
    and so it is where the proven side is most of the interval."""
    arm, _ = lib2r
    from dataclasses import replace

    spec = replace(_wall_spec(arm, "min_norm"), min_width=WALL_MIN_WIDTH)
    lo = 100 * DEG
    box = {"id": "t", "lower": [lo], "upper": [lo + q_width * 178 * DEG], "k": [1e3, 1e6]}
    record: dict = {}
    certify._hurwitz_split(spec, box, record, (2e3, share))
    assert share < certify.K_CUT_SHARE or axis == 1
    assert record["axis"] == axis and (record.get("at") == 2e3) == (axis == 1)


def test_stiffness_must_enter_affinely(lib2r, monkeypatch):
    """The k-ends argument needs Kc affine in k, checked on the graph: J^T Ke J passes, Ke Ke
    does not; and a loop whose contact_stiffness kernel takes K_e squared (a monkeypatched
    generator) is refused: its reduction raises NotProven and a box ends undecided, saying why."""
    import casadi as ca

    from hybridgen.symbolic import kernels

    q, Ke = ca.SX.sym("q", 2), ca.SX.sym("Ke", 2, 2)
    J = ca.vertcat(ca.horzcat(ca.cos(q[0]), ca.sin(q[1])), ca.horzcat(q[0] * q[1], 1))
    spring = np.diag([1.0, 0.0])
    linear = ca.Function("f", [q, Ke], [J.T @ Ke @ J], ["q", "Ke"], ["Kc"])
    square = ca.Function("f", [q, Ke], [J.T @ Ke @ Ke @ J], ["q", "Ke"], ["Kc"])
    assert balls.affine_in_k(linear, spring) and not balls.affine_in_k(square, spring)

    real = kernels.functions

    def squared(model):
        out = []
        for doc, f in real(model):
            if f.name() == "contact_stiffness":
                args = f.sx_in()
                Kc = f.call([*args[:3], args[3] @ args[3] / 1e3])
                f = ca.Function(f.name(), args, Kc, f.name_in(), f.name_out())
            out.append((doc, f))
        return out

    arm, _ = lib2r
    monkeypatch.setattr(kernels, "functions", squared)
    monkeypatch.setattr(certify, "_LOOPS", {})
    spec = _wall_spec(arm, "min_norm")
    assert not certify._loop(spec).affine
    with pytest.raises(balls.NotProven, match="affine"):
        certify._loop(spec).reduced(np.array([0.0, 60 * DEG]), balls.exact(1e3))
    from dataclasses import replace

    record = certify.decide(
        replace(spec, min_width=1.0),
        {"id": "t", "lower": [60 * DEG], "upper": [60.1 * DEG], "k": [1e3, 1.01e3]},
    )
    assert record["status"] == "undecided" and "affine" in record["reason"]


def test_perturbed_certificate_is_rejected(lib2r):
    """The stable box's P rechecks; P perturbed so that, by numpy at the box's centre, the Lyapunov
    residual has an eigenvalue < -0.1 (a clear violation, not a rounding one), is rejected; so are
    -P and a P made indefinite."""
    arm, _ = lib2r
    spec = _spec(arm, "original")
    box = {"id": "t", "lower": [100 * DEG], "upper": [102 * DEG], "k": None}
    record = certify.decide(spec, box, proofs=("lyapunov",))
    P = np.array(record["P"])
    loop = certify._loop(spec)
    Kr, Dr = loop.reduced(np.array([0.0, 101 * DEG]))
    Ac = balls.mid(balls.scaled(Kr, Dr, record["omega"]))
    X = np.zeros_like(P)
    X[0, 1] = X[1, 0] = 1.0
    s = 0.0
    while np.linalg.eigvalsh(-(Ac.T @ (P + s * X) + (P + s * X) @ Ac))[0] > -0.1:
        s += 0.01 * np.abs(P).max()
    perturbed = P + s * X
    assert certify.recheck(spec, record)
    assert not certify.recheck(spec, record, perturbed)
    assert not certify.recheck(spec, record, -P)
    values, vectors = np.linalg.eigh(P)
    indefinite = vectors @ np.diag([-values[0], values[1]]) @ vectors.T
    assert not certify.recheck(spec, record, 0.5 * (indefinite + indefinite.T))


# ------------------------------------------------------------------ the sampled-data loop
RATE, PERIOD = 1000.0, 1e-3


def _sampled_spec(arm, formulation, delay=1, min_width=2.0**-9):
    """The wall's spec (:func:`_wall_spec`), its loop sampled at RATE with ``delay``."""
    from dataclasses import replace

    return replace(_wall_spec(arm, formulation), min_width=min_width, loop="sampled", rate=RATE, delay=delay)


def _sampled_rates(lib, formulation, delay, lo, hi, k_lo, k_hi, n=5):
    """ln(radius) / T of the C library's poles_sampled (1/s) on an n x n grid of the box, k
    geometric, and its n_structural there (0: the loop has no uncontrolled subspace)."""
    out = []
    for t in np.linspace(lo, hi, n):
        for k in np.geomspace(k_lo, k_hi, n):
            r = lib.poles_sampled(
                np.array([0.0, t]),
                np.diag(S),
                paper.KP,
                paper.KV,
                np.array(KF_WALL),
                np.diag([k, 0.0]),
                formulation,
                PERIOD,
                delay,
            )
            out.append((math.log(r[4]) / PERIOD, r[3]))
    return out


def _full_loop(arm, formulation, q, k, delay, scale):
    """evidence.sampled's loop in joint coordinates (numpy and scipy's expm, nothing removed) in
    certify's coordinates (dq, dq' / omega, tau / sigma): a similarity by powers of 2, exact."""
    from hybridgen.evidence import sampled

    zeros = np.zeros(2)
    Phi = sampled.full_loop(
        arm,
        q,
        np.diag(S),
        paper.KP,
        paper.KV,
        np.array(KF_WALL),
        np.diag([k, 0.0]),
        formulation,
        PERIOD,
        delay,
        1e-12,
        zeros,
        zeros,
        0.0,
        zeros,
    )
    omega, sigma = scale
    d = np.array([1.0, 1.0, omega, omega] + [sigma, sigma] * delay)
    return Phi * d[None, :] / d[:, None]


@pytest.mark.parametrize("formulation", ["original", "min_norm"])
@pytest.mark.parametrize("delay", [0, 1])
def test_sampled_enclosure_contains_the_library(lib2r, formulation, delay):
    """Over theta2 in [100, 100.5] deg, k in [1e4, 1.01e4] N/m at 1 kHz, the ball Phi contains at
    10 random points the sampled loop in joint coordinates built another way
    (evidence.sampled.full_loop: scipy's expm of the full-torque hold), widened by ROUNDING of its
    largest entry, and so does its mean-value form Phi(c) + sum dPhi/dx(box) (x - c) alone; at
    each point the thin enclosure's eigenvalues (Arb) contain the C library's poles_sampled
    (n_structural 0 there: no uncontrolled subspace), widened by ROUNDING."""
    arm, lib = lib2r
    spec = _sampled_spec(arm, formulation, delay)
    lo, hi, k_lo, k_hi = 100 * DEG, 100.5 * DEG, 1e4, 1.01e4
    jet, scale = certify.LOOPS["sampled"].matrix(spec, [lo], [hi], [k_lo, k_hi])
    Phi_box = jet.value
    assert jet.variables == [1, "k"]
    centred = jet.centre  # the mean-value form alone: a wrong slope would leave the reference out
    for slope, delta in jet.slopes:
        centred = centred + slope * delta
    rng = np.random.default_rng(5)
    for t, k in zip(rng.uniform(lo, hi, 10), rng.uniform(k_lo, k_hi, 10)):
        q = np.array([0.0, t])
        reference = _full_loop(arm, formulation, q, k, delay, scale)
        slack = ROUNDING * np.abs(reference).max()
        assert balls.contains(Phi_box, reference, slack).all()
        assert balls.contains(centred, reference, slack).all()
        Phi = certify.LOOPS["sampled"].matrix(spec, [t], [t], [k, k], scale)[0].value
        assert balls.radius(Phi).max() < 1e-12 * np.abs(reference).max()
        assert balls.contains(Phi, reference, slack).all()
        re, im, n_poles, n_structural, _ = lib.poles_sampled(
            q,
            np.diag(S),
            paper.KP,
            paper.KV,
            np.array(KF_WALL),
            np.diag([k, 0.0]),
            formulation,
            PERIOD,
            delay,
        )
        assert n_structural == 0 and n_poles == len(reference)
        widen = flint.acb(flint.arb(0, ROUNDING), flint.arb(0, ROUNDING))
        values = [e + widen for e in flint.acb_mat(Phi).eig()]
        for z in re[:n_poles] + 1j * im[:n_poles]:
            assert any(e.contains(flint.acb(z.real, z.imag)) for e in values), z


@pytest.mark.parametrize("formulation", ["original", "min_norm"])
@pytest.mark.parametrize("delay", [0, 1])
def test_sampled_model_contains_the_reference(lib2r, formulation, delay):
    """Phi as a second-order Taylor model (balls.Loop.sampled_model: every kernel walked on
    models, the hold by taylor.Model.exp) over theta2 in [100, 102] deg, k in [1e4, 1.2e4] N/m
    at 1 kHz: its value at 10 random points (noise variables anywhere in [-1, 1]) contains
    evidence.sampled.full_loop there (scipy's expm of the full-torque hold) widened by ROUNDING
    of its largest entry, with a radius below 1e-2 of the enclosure's over the whole box (the
    model places Phi at a point far inside the box's spread: the claim has content; measured
    4e-3 at most), and so does that enclosure."""
    arm, _ = lib2r
    spec = _sampled_spec(arm, formulation, delay)
    lo, hi, k_lo, k_hi = 100 * DEG, 102 * DEG, 1e4, 1.2e4
    Phi, scale = certify._sampled_model(spec, {"lower": [lo], "upper": [hi], "k": [k_lo, k_hi]})
    enclosure = Phi.enclosure()
    t_c, k_c = (float(balls.interval(a, b).mid()) for a, b in ((lo, hi), (k_lo, k_hi)))
    rng = np.random.default_rng(7)
    for t, k in zip(rng.uniform(lo, hi, 10), rng.uniform(k_lo, k_hi, 10)):
        reference = _full_loop(arm, formulation, np.array([0.0, t]), k, delay, scale)
        slack = ROUNDING * np.abs(reference).max()
        value = model_at(Phi, [t - t_c, k - k_c])
        assert balls.contains(value, reference, slack).all()
        assert balls.radius(value).max() < 1e-2 * balls.radius(enclosure).max()
        assert balls.contains(enclosure, reference, slack).all()


def test_sampled_enclosure_holds_gravity(lib2r):
    """The 2R has no gravity; the PUMA 560 (S = I in free space: r = NQ, no structural mode) has,
    and its held gravity G enters Phi (the plant's -M^-1 G over the period, the controller's + G
    dq_k): over a box of +-1e-4 rad in joints 2 and 3 at 1 kHz, delay 0 and 1, the ball Phi
    contains evidence.sampled.full_loop (G by central differences: ~1e-10 relative) at 5 random
    points, widened by ROUNDING of its largest entry."""
    from hybridgen.arm import armfile
    from hybridgen.evidence import sampled

    arm = armfile.load(ROOT / "arms" / "puma560.yaml")
    nq, nt = arm.nq, arm.nt
    kp, kv, zeros = np.full(nq, 400.0), np.full(nq, 40.0), np.zeros(nt)
    loop = balls.loop(arm, "min_norm", np.eye(nt), kp, kv, zeros, None)
    c = np.array([0.1, -0.5, 0.8, 0.2, 0.6, -0.3])
    box = balls.matrix(
        [[balls.interval(x - 1e-4, x + 1e-4) if j in (1, 2) else balls.exact(x)] for j, x in enumerate(c)]
    )
    rng = np.random.default_rng(7)
    for delay in (0, 1):
        jet, (omega, sigma) = loop.sampled(box, None, PERIOD, delay)
        d = np.array([1.0] * nq + [omega] * nq + [sigma] * (nq * delay))
        for _ in range(5):
            q = c.copy()
            q[1:3] += rng.uniform(-1e-4, 1e-4, 2)
            reference = sampled.full_loop(
                arm,
                q,
                np.eye(nt),
                kp,
                kv,
                zeros,
                np.zeros((nt, nt)),
                "min_norm",
                PERIOD,
                delay,
                1e-12,
                zeros,
                zeros,
                0.0,
                zeros,
            )
            reference = reference * d[None, :] / d[:, None]
            assert balls.contains(jet.value, reference, ROUNDING * np.abs(reference).max()).all()


def test_sampled_box_known_stable_is_certified_and_a_perturbed_P_rejected(lib2r):
    """MIN_NORM against the wall at 1 kHz, delay 1, theta2 in [120, 121] deg, k in [1e4, 1.02e4]
    N/m: the library's rate ln(radius) / T is < -10 1/s on a grid of the box (docs/contact.md's
    table: -11.6 at 120 deg, 1e4), with no structural pole; the box is certified (in the
    mean-value form: the plain enclosure of Phi certified at most 0.125 deg with k held, or 5 %
    of k with q held, there) by the Stein test (the proof of loops too large for the Moebius
    map's) and its P rechecks. P perturbed so that, by numpy on evidence.sampled's loop at the
    box's centre, P - Phi^T P Phi has an eigenvalue < -0.1, is rejected; so is -P. The default
    proofs certify it by the Moebius map's Hurwitz test, which rechecks."""
    arm, lib = lib2r
    lo, hi, k = 120 * DEG, 121 * DEG, [1e4, 1.02e4]
    rates = _sampled_rates(lib, "min_norm", 1, lo, hi, *k)
    assert max(r for r, _ in rates) < -10 and all(n == 0 for _, n in rates)
    spec = _sampled_spec(arm, "min_norm")
    box = {"id": "t", "lower": [lo], "upper": [hi], "k": k}
    by_mobius = certify.decide(spec, box)
    assert by_mobius["status"] == "stable" and by_mobius["P"] == {"method": "hurwitz"}
    assert certify.recheck(spec, by_mobius)
    record = certify.decide(spec, box, proofs=("lyapunov",))
    assert record["status"] == "stable" and certify.recheck(spec, record)
    P = np.array(record["P"]["P"])  # at the box's centre, with its slopes in q and k
    Phi = _full_loop(
        arm, "min_norm", np.array([0.0, 0.5 * (lo + hi)]), math.sqrt(k[0] * k[1]), 1, record["omega"]
    )
    X = np.zeros_like(P)
    X[2, 3] = X[3, 2] = 1.0  # the velocity block
    s = 0.0
    while np.linalg.eigvalsh((P + s * X) - Phi.T @ (P + s * X) @ Phi)[0] > -0.1:
        s += 0.01 * np.abs(P).max()
    assert not certify.recheck(spec, record, {**record["P"], "P": (P + s * X).tolist()})
    assert not certify.recheck(spec, record, {**record["P"], "P": (-P).tolist()})
    assert not certify.recheck(spec, record, -P)


def _assert_verified_radius(lib, c, formulation):
    """The counterexample's largest |z| is enclosed above 1 and is the C library's radius there
    within twice its enclosure's radius plus ROUNDING."""
    size, bound = max((math.hypot(p[0], p[1]), p[2]) for p in c["poles"])
    Ke = np.diag([c["k"], 0.0])
    q, kf = np.array(c["q"]), np.array(KF_WALL)
    radius = lib.poles_sampled(q, np.diag(S), paper.KP, paper.KV, kf, Ke, formulation, PERIOD, 1)[4]
    assert size - 2 * bound > 1
    assert abs(size - radius) <= 2 * bound + ROUNDING


def test_sampled_box_known_unstable_is_refuted_with_a_verified_counterexample(lib2r):
    """ORIGINAL against the wall at 1 kHz, delay 1, theta2 in [60, 60.02] deg, k in [1e4, 1.002e4]
    N/m: the library's rate is > 20 1/s on a grid of the box (docs/contact.md: +23.8 at 60 deg,
    1e4); refuted, the counterexample's largest |z| enclosed above 1 and equal to the library's
    radius there within the enclosure's radius plus ROUNDING."""
    arm, lib = lib2r
    lo, hi, k = 60 * DEG, 60.02 * DEG, [1e4, 1.002e4]
    rates = _sampled_rates(lib, "original", 1, lo, hi, *k)
    assert min(r for r, _ in rates) > 20 and all(n == 0 for _, n in rates)
    spec = _sampled_spec(arm, "original")
    record = certify.decide(spec, {"id": "t", "lower": [lo], "upper": [hi], "k": k})
    assert record["status"] == "unstable"
    c = record["counterexample"]
    assert lo < c["q"][1] < hi and k[0] < c["k"] < k[1]
    _assert_verified_radius(lib, c, "original")


def _thin(Phi: np.ndarray):
    """Phi as a model of no variables: exact floats."""
    return taylor.Model.constant(Phi, NO_VARIABLES)


def test_mobius_test_matches_the_spectral_radius():
    """The sampled loop's Hurwitz test (the Moebius map of det(z I - Phi)) on 200 random real
    4 x 4, 6 x 6 and (one in ten) 9 x 9 (hurwitz.MAX_ORDER) matrices of known eigenvalues (thin
    balls): stable exactly when every eigenvalue is inside the unit circle, and where one is
    outside, proven unstable (a coefficient or a Hurwitz determinant of q proven < 0); away from
    the circle (| |z| - 1 | > 1e-3) and from z = -1 (|1 + z| > 0.05: q's leading coefficient
    det(I + Phi) = prod (1 + z), which a 9 x 9 expansion in floats cannot prove nonzero when it
    is far below its terms, as with 1 + z = 1e-3 at a random similarity's condition)."""
    rng = np.random.default_rng(5)
    for trial in range(200):
        n = hurwitz.MAX_ORDER if trial % 10 == 0 else (4 if trial % 2 else 6)
        values = []
        while len(values) < n:
            radius, angle = rng.uniform(0.2, 1.3), rng.uniform(0, math.pi)
            if len(values) + 2 <= n and rng.random() < 0.6:
                values += [radius * complex(math.cos(angle), math.sin(angle))] * 2
                values[-1] = values[-1].conjugate()
            else:
                values.append(radius * rng.choice([-1.0, 1.0]))
        if min(abs(abs(z) - 1) for z in values) < 1e-3 or min(abs(1 + z) for z in values) < 0.05:
            continue
        blocks = np.zeros((n, n))  # the real block-diagonal form, then a random similarity
        i = 0
        while i < n:
            z = values[i]
            if z.imag != 0:
                blocks[i : i + 2, i : i + 2] = [[z.real, z.imag], [-z.imag, z.real]]
                i += 2
            else:
                blocks[i, i] = z.real
                i += 1
        V = rng.normal(size=(n, n)) + 3 * np.eye(n)
        Phi = V @ blocks @ np.linalg.inv(V)
        verdict = hurwitz.decide_sampled(_thin(Phi))
        inside = max(abs(z) for z in values) < 1
        assert (verdict.status == "stable") == inside, (values, verdict)
        if not inside:
            assert verdict.status == "unstable", (values, verdict)


@pytest.mark.parametrize("formulation", ["original", "min_norm"])
def test_mobius_polynomial_contains_the_reference(lib2r, formulation):
    """Over theta2 in [100, 100.5] deg, k in [1e4, 1.01e4] N/m at 1 kHz, delay 1, the enclosed
    coefficients of q(w) = det(w (I + Phi) - (Phi - I)) contain, at 10 random points, numpy's:
    det(I + Phi) times np.poly of the eigenvalues mu of (I + Phi)^-1 (Phi - I), Phi the loop built
    another way (evidence.sampled.full_loop). The eigenvalues of I + Phi are near 2 here, so the
    reference is well conditioned: its coefficient m, a sum of products of m of the mu, is good
    to ~1e-12 of the sum of those products' magnitudes, and ROUNDING of that bounds it."""
    arm, _ = lib2r
    spec = _sampled_spec(arm, formulation, 1)
    lo, hi, k_lo, k_hi = 100 * DEG, 100.5 * DEG, 1e4, 1.01e4
    box = {"lower": [lo], "upper": [hi], "k": [k_lo, k_hi]}
    Phi_box, scale = certify._sampled_model(spec, box)
    enclosed = [x.enclosure() for x in hurwitz.mobius(Phi_box)]
    rng = np.random.default_rng(9)
    for t, k in zip(rng.uniform(lo, hi, 10), rng.uniform(k_lo, k_hi, 10)):
        Phi = _full_loop(arm, formulation, np.array([0.0, t]), k, 1, scale)
        eye = np.eye(len(Phi))
        mu = np.linalg.eigvals(np.linalg.solve(eye + Phi, Phi - eye))
        lead = np.linalg.det(eye + Phi)
        reference = lead * np.real(np.poly(mu))
        size = abs(lead) * np.poly(-np.abs(mu))
        for ball, value, bound in zip(enclosed, reference, size):
            assert (ball + flint.arb(0, ROUNDING * bound)).contains(flint.arb(value))


def test_sampled_wall_box_refuted_by_the_mobius_test(lib2r):
    """MIN_NORM against the wall at 1 kHz, delay 1, theta2 in [120, 121] deg, k in [1e5, 1.1e5]
    N/m: the library's rate is > 1 1/s on a grid of the box (docs/certify.md: MIN_NORM unstable
    over most of theta2 above ~1e5 N/m). The Stein test alone does not refute the box (P's slopes
    do not hold over 1 deg by 10 % of k); the Moebius map's Hurwitz test proves an eigenvalue
    outside the unit circle at every point of it, and the centre's largest |z|, enclosed above
    1, is the library's radius within the enclosure's radius plus ROUNDING."""
    arm, lib = lib2r
    lo, hi, k = 120 * DEG, 121 * DEG, [1e5, 1.1e5]
    rates = _sampled_rates(lib, "min_norm", 1, lo, hi, *k)
    assert min(r for r, _ in rates) > 1 and all(n == 0 for _, n in rates)
    spec = _sampled_spec(arm, "min_norm")
    box = {"id": "t", "lower": [lo], "upper": [hi], "k": k}
    assert certify.decide(spec, box, proofs=("lyapunov",))["status"] == "split"
    record = certify.decide(spec, box)
    assert record["status"] == "unstable"
    _assert_verified_radius(lib, record["counterexample"], "min_norm")


def test_sampled_wall_decided_but_along_its_boundary(lib2r, folder, tmp_path):
    """Issue 23's Done-when on the wall, for the loop as it runs, through the command: MIN_NORM
    against the wall at 1 kHz, delay 1, over a piece of docs/certify.md's box that the stability
    boundary crosses (theta2 in [125, 131] deg, k in [5e4, 2e5] N/m: the library's rate passes 0
    near 128 deg at 1e5), to the end at the minimum width 2^-5. The evidence is the library's
    rate ln(radius) / T of poles_sampled: at 3 random points of each stable box it is < 0, of
    each unstable box > 0; in each undecided box it changes sign on a 9 x 9 grid (theta2 even,
    k geometric) or comes within 0.1 1/s of 0 there (the boundary passes through the box or
    beside it); both statuses hold more than 40 % of the piece, undecided less than 5 %."""
    arm, lib = lib2r
    out = tmp_path / "sampled"
    status = main(
        [
            "certify", ARM, "--formulation", "min_norm", "--box", "q2=125deg:131deg",
            "--stiffness", "5e4:2e5", "--kf", "1,0", "--rate", str(RATE), "--delay", "1",
            "--min-width", "0.03125", "--workers", "1", "--library", str(folder), "--out", str(out),
        ]
    )  # fmt: skip
    assert status == 0
    summary = json.loads((out / "certify.json").read_text())

    def rates(box, n):
        return [
            r for r, _ in _sampled_rates(lib, "min_norm", 1, box["lower"][0], box["upper"][0], *box["k"], n=n)
        ]

    rng = np.random.default_rng(17)
    for box in summary["boxes"]:
        if box["status"] == "undecided":
            grid = rates(box, 9)
            assert min(grid) < 0 < max(grid) or min(abs(r) for r in grid) < 0.1, box
            continue
        for _ in range(3):
            t = rng.uniform(box["lower"][0], box["upper"][0])
            k = math.exp(rng.uniform(*np.log(box["k"])))
            (rate,) = rates({"lower": [t], "upper": [t], "k": [k, k]}, 1)
            assert (rate < 0) == (box["status"] == "stable"), (box, t / DEG, k, rate)
    shares = summary["fractions"]
    assert shares["stable"] > 0.4 and shares["unstable"] > 0.4 and shares["undecided"] < 0.05


ELBOW = """\
name: elbow3r
convention: standard
gravity: [0, 0, -9.81]
task: [x, y, z]
joints:
  - {type: revolute, a: 0, alpha: pi/2, d: 0.3, theta: 0, limits: [-pi, pi], mass: 2.0,
     com: [0, -0.15, 0], inertia: [0.02, 0.005, 0.02, 0, 0, 0]}
  - {type: revolute, a: 0.3, alpha: 0, d: 0, theta: 0, limits: [-pi, pi], mass: 1.5,
     com: [-0.15, 0, 0], inertia: [0.001, 0.012, 0.012, 0, 0, 0]}
  - {type: revolute, a: 0.25, alpha: 0, d: 0, theta: 0, limits: [-pi, pi], mass: 1.0,
     com: [-0.125, 0, 0], inertia: [0.001, 0.0055, 0.0055, 0, 0, 0]}
"""


@pytest.mark.parametrize("gains, status", [((400.0, 40.0), "stable"), ((20.0, 2.0), "unstable")])
def test_nine_state_sampled_loop_by_stein_then_mobius(tmp_path, gains, status):
    """A spatial 3-joint arm (not bundled) against a wall normal to x at 1 kHz, delay 1: nine
    states, beyond MOBIUS_FIRST, so the Stein test goes first and the Moebius test where it
    fails. q = (0.3 rad, q2 in [29, 29.1] deg, -1.2 rad), k in [1e4, 1.01e4] N/m, kf = 1 on x.
    The evidence is evidence.sampled.full_loop's spectral radius (numpy and scipy's expm) on a
    3 x 3 grid of the box: < 0.995 with kp = 400, kv = 40, certified by the Stein test (its P
    rechecks); > 1.005 with kp = 20, kv = 2, where the Stein test alone leaves the box and the
    Moebius test refutes it, the counterexample's largest |z| numpy's radius at the centre
    within the enclosure's radius plus ROUNDING."""
    from hybridgen.arm import armfile
    from hybridgen.evidence import sampled

    path = tmp_path / "elbow3r.yaml"
    path.write_text(ELBOW)
    arm = armfile.load(path)
    kp, kv = gains
    lo, hi, k = 29 * DEG, 29.1 * DEG, (1e4, 1.01e4)
    spec = certify.Spec(
        arm, "min_norm", (0.0, 1.0, 1.0), (kp,) * 3, (kv,) * 3, (1.0, 0.0, 0.0), (1,), (lo,), (hi,),
        (0.3, 0.0, -1.2), k, 2.0**-10, "sampled", RATE, 1,
    )  # fmt: skip
    zeros = np.zeros(3)

    def radius(t, kk):
        q = np.array([0.3, t, -1.2])
        args = (np.diag(spec.S), np.full(3, kp), np.full(3, kv), np.array(spec.kf), np.diag([kk, 0.0, 0.0]))
        Phi = sampled.full_loop(arm, q, *args, "min_norm", PERIOD, 1, 1e-12, zeros, zeros, 0.0, zeros)
        return max(abs(np.linalg.eigvals(Phi)))

    grid = [radius(t, kk) for t in np.linspace(lo, hi, 3) for kk in np.geomspace(*k, 3)]
    assert (max(grid) < 0.995) if status == "stable" else (min(grid) > 1.005)
    box = {"id": "t", **spec.root()}
    record = certify.decide(spec, box)
    assert record["status"] == status
    if status == "stable":
        assert set(record["P"]) == {"P", "slopes"} and certify.recheck(spec, record)
    else:
        assert certify.decide(spec, box, proofs=("lyapunov",))["status"] == "split"
        c = record["counterexample"]
        size, bound = max((math.hypot(p[0], p[1]), p[2]) for p in c["poles"])
        assert abs(size - radius(c["q"][1], c["k"])) <= 2 * bound + ROUNDING


def test_sampled_loop_with_a_structural_subspace_is_refused(lib2r, folder, tmp_path, capsys):
    """In free space with S = diag(0, 1) the loop acts on one of the 2R's two joint directions:
    the sampled loop has structural modes, whose removal is exact only where G V_n = 0, so
    certify refuses it in one line (exit 2) and never decides one of its boxes. --delay without
    --rate is refused too."""
    arm, _ = lib2r
    args = ["certify", ARM, "--formulation", "min_norm", "--box", "q2=100deg:101deg", "--rate", "1000"]
    assert main([*args, "--library", str(folder), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "2 structural modes" in err and "G V_n = 0" in err
    assert not (tmp_path / "o").exists()
    delay = ["certify", ARM, "--formulation", "min_norm", "--box", "q2=100deg:101deg", "--delay", "1"]
    assert main([*delay, "--library", str(folder), "--out", str(tmp_path / "o")]) == 2
    assert (
        capsys.readouterr().err
        == "hybridgen: error: --delay: give --rate too (the delay is of the sampled loop)\n"
    )
    spec = certify.Spec(
        arm,
        "min_norm",
        S,
        tuple(paper.KP),
        tuple(paper.KV),
        (0.0, 0.0),
        (1,),
        (100 * DEG,),
        (101 * DEG,),
        (0.0, 0.0),
        None,
        1.0,  # the root box is at the minimum width: decided or undecided, never split
        "sampled",
        RATE,
        1,
    )
    with pytest.raises(certify.Refused):
        certify.structural(spec)
    record = certify.decide(spec, {"id": "t", "lower": [100 * DEG], "upper": [101 * DEG], "k": None})
    assert record["status"] == "undecided" and "structural" in record["reason"]


def test_sampled_command_cross_checks_the_library(folder, tmp_path):
    """The command with --rate 1000 --delay 1 on the refuted box above: certify.json says the loop,
    rate and delay, and the counterexample carries the library's radius, equal to its largest
    enclosed |z| within the enclosure's radius plus ROUNDING."""
    out = tmp_path / "o"
    argv = ["certify", ARM, "--formulation", "original", "--box", "q2=60deg:60.02deg"]
    argv += ["--stiffness", "1e4:1.002e4", "--kf", "1,0", "--rate", "1000", "--delay", "1", "--workers", "1"]
    assert main([*argv, "--library", str(folder), "--out", str(out)]) == 0
    summary = json.loads((out / "certify.json").read_text())
    assert (summary["loop"], summary["rate"], summary["delay"]) == ("sampled", 1000.0, 1)
    (box,) = summary["boxes"]
    assert box["status"] == "unstable"
    size, bound = max((math.hypot(p[0], p[1]), p[2]) for p in box["counterexample"]["poles"])
    assert abs(size - box["library_radius"]) <= 2 * bound + ROUNDING


# ------------------------------------------------------------------ the command, Dask, the journal
def _run(out, folder, *extra):
    return main(
        [
            "certify",
            ARM,
            "--formulation",
            "original",
            "--box",
            "q2=70deg:90deg",
            "--min-width",
            str(2.0**-6),
            "--workers",
            "1",
            "--library",
            str(folder),
            "--out",
            str(out),
            *extra,
        ]
    )


def _leaves(out):
    spec = json.loads((out / "certify.json").read_text())
    return [(b["lower"], b["upper"], b["status"]) for b in spec["boxes"]], spec


def test_resume_after_an_interrupt(tmp_path, folder, fresh, monkeypatch, capsys):
    """An interrupt after 3 journaled boxes leaves no OUT, only the journal beside it; the same
    command then resumes (evaluating only the rest) and its boxes equal an uninterrupted run's.
    The boxes near the crossing: unstable below, stable above, an undecided sliver holding 79.68."""
    expected, summary = fresh
    total = summary["evaluated"]

    out = tmp_path / "out"
    real_run = certify.run

    def interrupted(*args, **kwargs):
        count = []

        def stop(record):
            count.append(record)
            if len(count) == 3:
                raise KeyboardInterrupt

        return real_run(*args, **kwargs, on_record=stop)

    monkeypatch.setattr(certify, "run", interrupted)
    assert _run(out, folder) == 130
    assert not out.exists()
    journal = tmp_path / ".out.certify-journal.jsonl"
    assert len(journal.read_text().splitlines()) == 1 + 3  # the header and 3 boxes
    monkeypatch.setattr(certify, "run", real_run)
    assert _run(out, folder) == 0
    got, summary = _leaves(out)
    assert got == expected
    assert summary["resumed"] == 3 and summary["evaluated"] == total - 3
    assert not journal.exists() and (out / "journal.jsonl").exists()
    assert {"report.md", "certify.json", "certify.png", "journal.jsonl", "manifest.json"} <= {
        p.name for p in out.iterdir()
    }
    sliver = [b for b in got if b[0][0] <= 79.68 * DEG <= b[1][0]]
    assert [b[2] for b in sliver] == ["undecided"]
    assert all(b[2] == "unstable" for b in got if b[1][0] < 79.5 * DEG)
    assert all(b[2] == "stable" for b in got if b[0][0] > 80.0 * DEG)
    # the report says why a box is undecided: here the proof, at the minimum width (new-user
    # pass 7, item 6: a Talos arm's '100 % undecided' did not say the time limit had stopped it)
    report = (out / "report.md").read_text()
    undecided = sum(b[2] == "undecided" for b in got)
    assert f"Undecided boxes: {undecided} " in report and "not reached" not in report


def test_report_says_the_search_stopped(tmp_path, folder, capsys):
    """--max-boxes 3: the boxes left in the queue are undecided, and the report says they were
    not reached, not that their proof failed; the progress's last line says so too (it stopped
    at whatever quarter was last printed). A finished run's last progress line is 100 %: the
    leaves' volumes sum to 1 only up to rounding (a HyQ leg's log ended at 75 %)."""
    out = tmp_path / "out"
    capsys.readouterr()
    assert _run(out, folder, "--max-boxes", "3") == 0
    report = (out / "report.md").read_text()
    assert "not reached (--max-boxes or --time-limit)" in report, report
    last = [line for line in capsys.readouterr().err.splitlines() if line.startswith("certify ")][-1]
    assert "stopped:" in last and "boxes not reached" in last, last
    assert _run(tmp_path / "whole", folder) == 0
    last = [line for line in capsys.readouterr().err.splitlines() if line.startswith("certify ")][-1]
    assert "100.0 %" in last and "stopped" not in last, last


def test_report_says_why_nothing_was_decided(tmp_path, folder):
    """New-user pass 13: certify on a 6-joint leg (kp = 100, S = I, a 0.1 rad box) split 5811
    boxes in 40 s and decided none; the report said only '5812 not reached (--max-boxes or
    --time-limit)', which reads as 'give it more time'. It now says why the evaluated boxes were
    split, as the journal records it for each. Here: the root box, across the crossing, alone."""
    out = tmp_path / "out"
    assert _run(out, folder, "--max-boxes", "1") == 0
    report = (out / "report.md").read_text()
    records = [json.loads(line) for line in (out / "journal.jsonl").read_text().splitlines()[1:]]
    assert [r["status"] for r in records] == ["split"] and records[0]["reason"], records
    why = f"(1: {records[0]['reason']})"
    assert f"No box was decided: 1 were evaluated and split, none proven at its width {why}" in report, report
    # a run that decides boxes does not say so
    assert _run(tmp_path / "whole", folder) == 0
    assert "No box was decided" not in (tmp_path / "whole" / "report.md").read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_scheduler_on_loopback(tmp_path, folder, fresh):
    """--scheduler ADDRESS: a `dask scheduler` and one `dask worker` on 127.0.0.1 (this test's own
    processes, ended by their ids; every server on 127.0.0.1) give the same boxes as the
    LocalCluster."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    scheduler = subprocess.Popen(
        [*dask, "--host", "127.0.0.1", "--port", str(port), "--dashboard-address", "127.0.0.1:0"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    worker = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "distributed.cli.dask_worker",
            address,
            "--nworkers",
            "1",
            "--nthreads",
            "1",
            "--host",
            "127.0.0.1",
            "--dashboard-address",
            "127.0.0.1:0",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        from dask.distributed import Client

        deadline = time.time() + 60
        while True:  # until the worker has joined
            try:
                with Client(address, timeout="5s") as client:
                    if client.scheduler_info()["workers"]:
                        break
            except OSError:
                pass
            assert time.time() < deadline, "the loopback scheduler did not start"
            time.sleep(0.5)
        assert _run(tmp_path / "remote", folder, "--scheduler", address) == 0
        assert _leaves(tmp_path / "remote")[0] == fresh[0]
    finally:
        for process in (worker, scheduler):
            process.terminate()
        for process in (worker, scheduler):
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()


def test_missing_dependencies_refused_in_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "flint", None)  # import flint raises ImportError
    assert (
        main(
            [
                "certify",
                ARM,
                "--formulation",
                "original",
                "--box",
                "q2=1deg:2deg",
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install" in err and "python-flint" in err
    assert not (tmp_path / "o").exists()


def test_report_names_the_joints_as_box_takes_them_and_as_the_arm_does(lib2r):
    """A URDF's joints (seen on a B1 leg): the report said only 'q2 in [...]; held: q1 = 0' and
    the figure's axes 'q2 (deg)', while stability's figure says 'q[1] FR_thigh_joint'; each joint
    is now --box's qN with the arm's name for it, as the refusals give it (one function); an arm
    file without names keeps qN alone. A mistyped name gets the nearest (pass 6: 'FR_thight_joint')."""
    from dataclasses import replace

    arm = lib2r[0]
    named = replace(arm, joints=tuple(replace(j, name=n) for j, n in zip(arm.joints, ("hip", "knee"))))
    leaf = {"id": "r", "lower": [1 * DEG], "upper": [179 * DEG], "k": None, "status": "stable"}
    result = {"leaves": [leaf], "evaluated": 1, "resumed": 0, "workers": 1, "seconds": 0.0}
    for each, box, held in (
        (named, "q2 (knee) in [1, 179] deg", "held: q1 (hip) = 0 deg"),
        (arm, "q2 in [", "q1 = 0"),
    ):
        text = certify.report(_spec(each, "min_norm"), result, {}, 0.0)
        assert f"Box: {box}" in text and held in text, text.splitlines()[2]
        assert "Along " + box.split(" in ")[0] + ", deg:" in text
    with pytest.raises(cli_certify.CertifyError, match="unknown joint 'kne'; did you mean 'knee'"):
        cli_certify.parse_box("kne=1deg:2deg", named)


def test_figure_title_says_which_loop(lib2r, tmp_path, monkeypatch):
    """Pass 10: certify.png's title gave the arm and formulation only, so two maps of the same box
    with another selection, another --at or in contact looked alike. Its second line now gives the
    position rows, the held joints and the contact."""
    from matplotlib.figure import Figure

    titles = []
    monkeypatch.setattr(Figure, "savefig", lambda fig, *a, **k: titles.append(fig.axes[0].get_title()))
    leaf = {"id": "r", "lower": [1 * DEG], "upper": [179 * DEG], "k": None, "status": "stable"}
    certify.figure(_spec(lib2r[0], "min_norm"), [leaf], tmp_path / "c.png")
    wall = dict(leaf, k=[1e3, 1e6])
    certify.figure(_spec(lib2r[0], "min_norm", stiffness=(1e3, 1e6)), [wall], tmp_path / "w.png")
    row = " ".join(r for r, s in zip(lib2r[0].task, S) if s)
    assert titles[0].splitlines()[1] == f"position rows: {row}; held: q1 = 0 deg; free space", titles
    assert titles[1].splitlines()[1].endswith("; k in [1000, 1e+06] N/m"), titles


def test_the_figure_zooms_in_never_out(lib2r, tmp_path, monkeypatch):
    """A 1-D map's second panel zooms on the first undecided run, padded by 5 widths: on a Bolt
    leg stopped by --time-limit the first run was an unreached 11 deg box at the root's end, and
    the "zoom" spanned -175..-52 deg around a -120..-30 deg map. The window now stays within the
    root box, and the panel is drawn only where it narrows the view."""
    import matplotlib.pyplot as plt

    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to read its axes

    def leaf(status, lo, hi):
        return {"id": f"{lo}", "lower": [lo * DEG], "upper": [hi * DEG], "k": None, "status": status}

    spec = _spec(lib2r[0], "min_norm")  # root [1, 179] deg
    for leaves, zoomed in (
        ([leaf("undecided", 1, 20), leaf("stable", 20, 179)], (1, 115)),  # 5 widths, cut at 1
        ([leaf("stable", 1, 79.6), leaf("undecided", 79.6, 79.8), leaf("unstable", 79.8, 179)], (78.6, 80.8)),
        ([leaf("undecided", 1, 179)], None),  # nothing to zoom on
    ):
        certify.figure(spec, leaves, tmp_path / "certify.png")
        axes = figures.pop().axes
        assert axes[0].get_xlim() == pytest.approx((1, 179))
        assert len(axes) == (1 if zoomed is None else 2)
        if zoomed is not None:
            assert axes[1].get_xlim() == pytest.approx(zoomed)


def test_default_out_is_per_arm(tmp_path, folder, monkeypatch, capsys):
    """build/certify/<name>, as stability's and tune's defaults: one build/certify for every arm
    let a second arm's run replace the first's certificate. A folder of the user's there is
    refused by name before any work (no cluster is started)."""
    monkeypatch.chdir(tmp_path)
    mine = tmp_path / "build" / "certify" / ARM
    mine.mkdir(parents=True)
    (mine / "notes.txt").write_text("mine")
    assert (
        main(
            ["certify", ARM, "--formulation", "min_norm", "--box", "q2=89deg:91deg", "--library", str(folder)]
        )
        == 2
    )
    refusal = capsys.readouterr().err.splitlines()[-1]  # after the 2R's one note on its planar inertias
    assert refusal.startswith(f"hybridgen: error: build/certify/{ARM}"), refusal
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]


def test_bad_box_refused_in_one_line(tmp_path, capsys):
    assert (
        main(
            [
                "certify",
                ARM,
                "--formulation",
                "original",
                "--box",
                "q9=1deg:2deg",
                "--out",
                str(tmp_path / "o"),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "unknown joint" in err and "q1 the header's q[0]" in err


def test_stiffness_on_no_force_row_refused_in_one_line(tmp_path, capsys):
    """--stiffness with every task row position-controlled: K_e = k diag(1 - S) = 0, so the
    "contact" run would be free space under another name (noticed at stop 36); refused, saying
    why, before any box."""
    args = ["certify", ARM, "--formulation", "min_norm", "--box", "q2=100deg:101deg"]
    args += ["--selection", "x,y", "--stiffness", "1e3:1e4", "--out", str(tmp_path / "o")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "K_e = k diag(1 - S) is 0" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "box, at, says",
    [
        # the Panda's joint 4 ranges over [-3.0718, -0.0698] (arms/panda.yaml): the default 0
        # is outside, and was certified there silently; said as the default, with its midpoint
        (
            "q1=0:0.1",
            "",
            "--at: q4 is not boxed and held at 0, the default, which is outside its "
            "joint limits -3.0718:-0.0698 rad (-176.001:-3.99925 deg): give it a value, e.g. --at q4=-1.5708",
        ),
        (
            "q1=0:0.1",
            "q4=0.5",
            "--at: q4 = 0.5 rad (28.6479 deg) is outside its joint limits -3.0718:-0.0698 rad "
            "(-176.001:-3.99925 deg)",
        ),
        # a joint both boxed and held, or named twice: one value was dropped without a word (pass 11,
        # a Kinova arm's --at 'q5=180deg,q2=3' with q2 boxed certified q2 over its box)
        (
            "q1=0:0.1",
            "q1=0.05,q4=-1",
            "--at: q1 is boxed by --box too: box it or hold it, not both",
        ),
        ("q1=0:0.1,q1=0.2:0.3", "q4=-1", "--box: q1 is given twice"),
        ("q1=0:0.1", "q4=-1,q4=-2", "--at: q4 is given twice"),
        # ';' as between --selection's selections (pass 15: a PR2 arm's tune --box 'a;b' was refused
        # as "expected a number ..., got '-0.6;l_wrist_flex_joint=...'")
        (
            "q1=0:0.1;q2=0:0.1",
            "q4=-1",
            "--box: joints are separated by commas (or give --box again), not ';' (which separates "
            "--selection's selections): got 'q1=0:0.1;q2=0:0.1'",
        ),
        (
            "q1=0:0.1",
            "q4=-1;q5=0",
            "--at: joints are separated by commas (or give --at again), not ';' (which separates "
            "--selection's selections): got 'q4=-1;q5=0'",
        ),
        # in rad and deg with the unit: a box typed in degrees was refused in bare rad
        (
            "q1=0:171.887deg",
            "q4=-1",
            "--box: q1 = 0:2.99999409138 rad (0:171.887 deg) is outside its joint limits -2.8973:2.8973 rad "
            "(-166.003:166.003 deg)",
        ),
    ],
)
def test_box_and_held_joints_within_the_limits(tmp_path, capsys, box, at, says):
    """certify refuses what tune refuses (one shared check), before any codegen."""
    out = tmp_path / "o"
    args = ["certify", "panda", "--formulation", "min_norm", "--selection", "x,y,z", "--box", box]
    assert main([*args, *(["--at", at] if at else []), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == f"hybridgen: error: {says}\n" and not out.exists()


def test_a_repeated_box_or_at_adds_its_joints(tmp_path, capsys):
    """--box and --at may be given again, each adding its joints, as a comma would (pass 15: a
    PR2 arm's tune with two --box options sampled only the second joint, without a word): the
    same joint in two of them is refused as given twice, which a dropped option could not be."""
    out = tmp_path / "o"
    args = ["certify", "panda", "--formulation", "min_norm", "--selection", "x,y,z", "--out", str(out)]
    assert main([*args, "--box", "q1=0:0.1", "--box", "q1=0.2:0.3", "--at", "q4=-1"]) == 2
    assert capsys.readouterr().err == "hybridgen: error: --box: q1 is given twice\n"
    assert main([*args, "--box", "q1=0:0.1", "--at", "q4=-1", "--at", "q4=-2"]) == 2
    assert capsys.readouterr().err == "hybridgen: error: --at: q4 is given twice\n" and not out.exists()
    from hybridgen.arm import armfile

    arm = armfile.load(ROOT / "arms" / "panda.yaml")
    box, q = cli_certify.parse_box_at(["q1=0:0.1", "q2=0.2:0.3"], ["q4=-1", "q6=1"], arm)
    assert box == {0: (0.0, 0.1), 1: (0.2, 0.3)} and (q[3], q[5]) == (-1.0, 1.0)


def test_box_at_a_urdf_limit_typed_in_degrees_is_the_limit():
    """A HyQ leg's knee is limited to [-2.44346095279, -0.349065850399] rad (the URDF's 12
    digits of -140 and -20 deg): 'q3=-140deg:-20deg' is that range, not refused as outside it
    (it was, as '-2.44346:-0.349066 is outside its joint limits -2.44346:-0.349066'); --at at a
    limit likewise. A bound beyond it by more than the rounding (0.001 deg = 1.7e-5 rad) is
    refused with digits that show the difference."""
    from hybridgen.arm import armfile

    text = (ROOT / "arms" / "planar_3r.yaml").read_text()
    knee = "limits: [-2.44346095279, -0.349065850399]"
    arm = armfile.parse(text.replace("limits: [-pi, pi]", knee).encode(), "leg.yaml")
    box, q = cli_certify.parse_box_at("q3=-140deg:-20deg", "q1=-20deg,q2=-140deg", arm)
    assert box == {2: (-2.44346095279, -0.349065850399)}
    assert q.tolist() == [-0.349065850399, -2.44346095279, 0.0]
    with pytest.raises(cli_certify.CertifyError) as refused:
        cli_certify.parse_box_at("q3=-140.001deg:-20deg", "q1=-1,q2=-1", arm)
    assert str(refused.value) == (
        "--box: q3 = -2.44347840608:-0.349065850399 rad (-140.001:-20 deg) is outside its joint limits "
        "-2.44346095279:-0.349065850399 rad (-140:-20 deg)"
    )
    # a prismatic joint's values in m (the Stanford arm's stroke, 12 to 50 inch)
    stanford = armfile.load(ROOT / "arms" / "stanford.yaml")
    with pytest.raises(cli_certify.CertifyError) as refused:
        cli_certify.parse_box_at("q1=0:0.1", "q3=0.2", stanford)
    assert str(refused.value) == "--at: q3 = 0.2 m is outside its joint limits 0.3048:1.27 m"


@pytest.mark.parametrize(
    "text, S",
    [
        ("y", (0.0, 1.0, 0.0)),
        ("x,z", (1.0, 0.0, 1.0)),
        ("y:x,z", (0.0, 1.0, 0.0)),
        ("x,z:y", (1.0, 0.0, 1.0)),
    ],
)
def test_selection_takes_tune_form(text, S):
    # tune's POS:FORCE form names the same S as the position rows alone (the force rows are
    # every other row): one --selection for both commands (issue 24, item 2; new-user pass 4)
    arm = type("Arm", (), {"name": "leg", "task": ("x", "y", "z")})
    assert cli_certify.parse_selection(text, arm) == S


@pytest.mark.parametrize("text, says", [("y:x", "every other row (x,z)"), ("y:q", "must be among x y z")])
def test_selection_with_a_wrong_force_part_is_refused(text, says):
    arm = type("Arm", (), {"name": "leg", "task": ("x", "y", "z")})
    with pytest.raises(cli_certify.CertifyError, match=re.escape(says)):
        cli_certify.parse_selection(text, arm)


def test_journal_of_other_code_is_not_resumed(lib2r, tmp_path, monkeypatch):
    """The key holds the deciding modules' source hash (computed here from the files), so a
    journal left by another version of the algorithm is refused, not silently resumed."""
    arm, _ = lib2r
    spec = _spec(arm, "original")
    digest = hashlib.sha256()
    for name in ("certify.py", "balls.py", "hurwitz.py", "taylor.py"):
        digest.update((Path(certify.__file__).parent / name).read_bytes())
    assert certify.algorithm() == digest.hexdigest()
    journal = certify.Journal(tmp_path / "j.jsonl", spec.key())
    journal.append({"id": "0", "status": "stable"})
    monkeypatch.setattr(certify, "algorithm", lambda: "edited")
    with pytest.raises(certify.JournalError, match="another certify run"):
        certify.Journal(tmp_path / "j.jsonl", spec.key()).load()
    assert certify.Journal(tmp_path / "j.jsonl", journal.key).load()["0"]["status"] == "stable"


def test_workers_leave_ctrl_c_to_the_command():
    """A terminal's Ctrl-C reaches every process of the group: the LocalCluster's workers ignore
    SIGINT and log only what is critical (they printed KeyboardInterrupt tracebacks and warnings
    of their cancelled tasks after the command's one line, new-user pass 7, item 3; then, at
    ERROR, a heartbeat's CommClosedError racing the shutdown, pass 12), and this process takes it
    again once they have started."""
    before = signal.getsignal(signal.SIGINT)
    client, cluster = certify.client_for(None, 1)
    try:
        assert set(client.run(_sigint_ignored).values()) == {True}
        levels = client.run(_stream_levels)  # what Dask's silence_logs sets: its StreamHandlers'
        assert all(level and set(level) == {logging.CRITICAL} for level in levels.values()), levels
        assert signal.getsignal(signal.SIGINT) is before
    finally:
        client.close()
        cluster.close()


def _stream_levels():
    handlers = logging.getLogger("distributed").handlers
    return [h.level for h in handlers if isinstance(h, logging.StreamHandler)]


def _sigint_ignored():
    return signal.getsignal(signal.SIGINT) is signal.SIG_IGN
