"""The second-order Taylor models of hybridgen.analysis.taylor against the C library: the models
of J and M walked through the generator's graphs, M^-1, the noise variables, and a box of the
Panda in contact (all seven joints, every k of a decade range) certified by the Hurwitz test
on them, with the library's poles as the independent evidence."""

from __future__ import annotations

import math
import os

import numpy as np
import pytest

try:  # the test extra installs it; only a hand-made environment may lack it (CI must not)
    import flint
except ImportError as exc:
    if os.environ.get("CI"):
        raise
    pytest.skip(f"{exc}: pip install 'hybridgen[certify]'", allow_module_level=True)

from conftest import ROOT, model_at, shared_codegen  # noqa: E402
from hybridgen import load  # noqa: E402
from hybridgen.analysis import balls, certify, hurwitz, taylor  # noqa: E402
from hybridgen.arm import armfile  # noqa: E402

DEG = math.pi / 180
POSE = np.array([0.0, -20.0, 0.0, -120.0, 0.0, 100.0, 45.0]) * DEG  # the Panda's working pose
# The library computes J, M and the closed loop in double precision by other orders of operations:
# a few hundred flops on matrices of condition <= 1e3 (M's is 500), so its error is below
# 1e3 * 300 * 2.2e-16 ~ 7e-11 of the largest entry; 1e-9 of it is that with room, and far
# below a model's radius at a point of these boxes (~1e-6 of it and more).
ROUNDING = 1e-9


@pytest.fixture(scope="module")
def panda(compiled):
    return compiled("panda")


@pytest.fixture(scope="module")
def panda_xyz(tmp_path_factory):
    """The Panda with the translational task x, y, z (the bundled arm file, its task line
    changed), and its compiled library."""
    text = (ROOT / "arms" / "panda.yaml").read_text()
    text = text.replace("task: [x, y, z, rx, ry, rz]", "task: [x, y, z]").replace(
        "name: panda\n", "name: panda_xyz\n"
    )
    path = tmp_path_factory.mktemp("arm") / "panda_xyz.yaml"
    path.write_text(text)
    return armfile.load(path), load(shared_codegen(tmp_path_factory, path))


def _box(half_width: float):
    q = balls.matrix([[balls.interval(x - half_width, x + half_width)] for x in POSE])
    return q, taylor.box_of(q)


def _points(rng, half_width, n):
    return [POSE + rng.uniform(-half_width, half_width, POSE.size) for _ in range(n)]


def test_models_of_the_graphs_contain_the_library_at_every_point(panda):
    """The models of J (6 x 7) and M (7 x 7) over a box of +-1 deg in all seven joints, walked
    through the generator's CasADi graphs: at 20 random points, the model's value there contains
    the C library's jacobian and inertia (widened by ROUNDING), and its radius (the third-order
    remainder of the whole box) is below 1e-3 of the matrix's largest entry, so that containment
    says something; after the noise variables replace the radii, the same holds with the noise
    left anywhere in [-1, 1]."""
    arm, lib = panda
    loop = balls.loop(arm, "min_norm", np.eye(6), [400.0] * 7, [40.0] * 7)
    _, (dims, centre, box) = _box(DEG)
    J = taylor.Model.of_kernel(loop.programs["jacobian"], centre, dims, box)
    M = taylor.Model.of_kernel(loop.programs["inertia"], centre, dims, box)
    lifted = taylor.models_with_noise([J, M])
    rng = np.random.default_rng(3)
    for q in _points(rng, DEG, 20):
        for model, noisy, reference in ((J, lifted[0], lib.jacobian(q)), (M, lifted[1], lib.inertia(q))):
            scale = np.abs(reference).max()
            for value in (model_at(model, q - centre), model_at(noisy, q - centre)):
                assert balls.contains(value, reference, ROUNDING * scale).all()
            assert balls.radius(model_at(model, q - centre)).max() < 1e-3 * scale


def test_inverse_model_contains_the_inverse(panda):
    """M^-1 over the +-1 deg box (cond(M) ~ 500): at 20 random points it contains numpy's inverse
    of the library's M (backward stable: error <= cond * 1e-15 of its largest entry, inside
    1e-9 of it)."""
    arm, lib = panda
    loop = balls.loop(arm, "min_norm", np.eye(6), [400.0] * 7, [40.0] * 7)
    _, (dims, centre, box) = _box(DEG)
    (M,) = taylor.models_with_noise([taylor.Model.of_kernel(loop.programs["inertia"], centre, dims, box)])
    Mi = M.inverse()
    rng = np.random.default_rng(5)
    for q in _points(rng, DEG, 20):
        reference = np.linalg.inv(lib.inertia(q))
        assert balls.contains(model_at(Mi, q - centre), reference, ROUNDING * np.abs(reference).max()).all()


def test_inverse_refuses_a_box_with_a_singular_matrix(compiled):
    """The paper's arm's J is singular at theta2 = 0 (det J = l1 l2 sin theta2): over a box
    across it the inverse is refused (NotProven); over theta2 in [10, 12] deg it is proven and
    contains numpy's inverse of the library's J at 7 points (cond(J) < 20 there)."""
    arm, lib = compiled("an_hollerbach_2r")
    loop = balls.loop(arm, "original", np.diag([0.0, 1.0]), [1.0, 1.0], [1.0, 1.0])

    def model(lo, hi):
        q = balls.matrix([[balls.exact(0.0)], [balls.interval(lo * DEG, hi * DEG)]])
        dims, centre, box = taylor.box_of(q)
        return taylor.Model.of_kernel(loop.programs["jacobian"], centre, dims, box), centre, dims

    with pytest.raises(balls.NotProven):
        model(-1.0, 1.0)[0].inverse()
    J, centre, dims = model(10.0, 12.0)
    Ji = J.inverse()
    for t in np.linspace(10.0, 12.0, 7) * DEG:
        q = np.array([0.0, t])
        reference = np.linalg.inv(lib.jacobian(q))
        assert balls.contains(
            model_at(Ji, (q - centre)[dims]), reference, ROUNDING * np.abs(reference).max()
        ).all()


def _contact_spec(arm, half_width):
    return certify.Spec(
        arm,
        "min_norm",
        (1.0, 1.0, 0.0),
        (400.0,) * 7,
        (40.0,) * 7,
        (0.0, 0.0, 1.0),
        tuple(range(7)),
        tuple(POSE - half_width),
        tuple(POSE + half_width),
        tuple(POSE),
        (1e3, 1e5),
        2.0**-3,
    )


def _library_poles(lib, q, k):
    Ke = np.diag([0.0, 0.0, k])
    args = (q, np.diag([1.0, 1.0, 0.0]), np.full(7, 400.0), np.full(7, 40.0), np.array([0.0, 0.0, 1.0]), Ke)
    return lib.closed_loop_contact(*args, "min_norm"), lib.poles_contact(*args, "min_norm")[3]


def test_panda_in_contact_certified_over_seven_joints_and_a_decade_of_k(panda_xyz):
    """The Panda with the task x, y (position) and z (force, against a spring k in [1e3, 1e5]
    N/m, kf = 1), kp = 400, kv = 40: a box of +-0.25 deg in all seven joints around the working
    pose is certified by the Hurwitz test for every k at once. The evidence is the library's:
    its margin is < 0 at 30 random points of the box and k (the lightly damped contact mode
    keeps it above -0.4 1/s at soft k), and the characteristic polynomial the test encloses
    contains numpy's at those points, formed from the library's closed_loop_contact
    eigenvalues without the 8 structural zeros (double zeros, which numpy returns spread by
    sqrt(eps ||A||) ~ 1e-6: |lambda| < 1e-4 there, the others > 5 1/s;
    numpy's coefficient m is a sum of products of m eigenvalues, each rounded to ~1e-13 relative:
    1e-9 of the sum of their magnitudes bounds its error with room)."""
    arm, lib = panda_xyz
    half = 0.25 * DEG
    spec = _contact_spec(arm, half)
    rng = np.random.default_rng(9)
    q_box, _ = _box(half)
    parts = certify._loop(spec).parts_in_k(q_box)
    b = hurwitz.characteristic(parts)
    for q, k in zip(_points(rng, half, 30), np.exp(rng.uniform(math.log(1e3), math.log(1e5), 30))):
        A, margin = _library_poles(lib, q, k)
        assert margin < 0
        values = np.linalg.eigvals(A)
        moving = values[np.argsort(np.abs(values))][8:]
        assert np.abs(values[np.argsort(np.abs(values))][:8]).max() < 1e-4 < 5 < np.abs(moving).min()
        numpy_b, size = np.real(np.poly(moving))[1:], np.poly(-np.abs(moving))[1:]
        for coefficient, value, bound in zip(b[1:], numpy_b, size):
            enclosed = balls.exact(0.0)
            for power, scalar in coefficient.items():
                enclosed = enclosed + scalar.enclosure() * balls.exact(k) ** power
            assert (enclosed + flint.arb(0, ROUNDING * bound)).contains(flint.arb(value))
    record = certify.decide(spec, spec.root())
    assert record["status"] == "stable" and record["P"] == {"method": "hurwitz"}


def test_exponential_model_contains_scipy_at_every_point():
    """exp of a 6 x 6 matrix model over a box of two variables (X(d) = X0 + d1 X1 + d2 X2 +
    d1 d2 X3, ||X0||_inf ~ 3, so scaling and squaring is exercised), its last two rows exactly 0
    as the hold's augmented matrix's are: at 20 random points the model's value contains scipy's
    expm of X(d) (scaling and squaring with a Pade approximant, backward stable: error ~1e-15
    relative to exp(||X||) ~ 20 here, inside 1e-12), its radius there is below 1e-4 of the
    matrix (the second-order model of a box of +-0.01: the claim has content), and the last two
    rows are exactly [0, I] (an exactly zero row stays 0 in every power)."""
    scipy_linalg = pytest.importorskip("scipy.linalg")
    rng = np.random.default_rng(11)
    n, half = 6, 0.01
    X0, X1, X2, X3 = (rng.normal(size=(n, n)) for _ in range(4))
    for X in (X0, X1, X2, X3):
        X[4:] = 0
    box = taylor.Box.of([balls.interval(-half, half)] * 2)
    d1, d2 = (taylor.Scalar.variable(0.0, j, box) for j in range(2))
    entries = {}
    for i in range(n):
        for j in range(n):
            parts = [taylor.Scalar.constant(X0[i, j], box), d1.times(balls.exact(X1[i, j]))]
            parts += [d2.times(balls.exact(X2[i, j])), (d1 * d2).times(balls.exact(X3[i, j]))]
            entries[i, j] = parts[0] + parts[1] + parts[2] + parts[3]
    E = taylor.Model.of_entries(n, n, entries, box).exp()
    for d in rng.uniform(-half, half, (20, 2)):
        reference = scipy_linalg.expm(X0 + d[0] * X1 + d[1] * X2 + d[0] * d[1] * X3)
        value = model_at(E, d)
        scale = np.abs(reference).max()
        assert balls.contains(value, reference, 1e-12 * scale).all()
        assert balls.radius(value).max() < 1e-4 * scale
    bottom = E.block(4, 6, 0, 6)
    assert balls.radius(bottom.enclosure()).max() == 0
    assert np.array_equal(balls.mid(bottom.enclosure()), np.eye(n)[4:])
