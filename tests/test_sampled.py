"""The sampled-data loop in contact (poles_sampled, templates/runtime/sampled.c and zoh.c):
the zero-order hold against scipy's matrix exponential, the C against the numpy/scipy reference
hybridgen.evidence.sampled (built another way: finite-difference G, full-torque ZOH by scipy, the
controller as a discrete state-space), the structure (its poles and structural poles together
are the eigenvalues of the loop in joint coordinates with nothing removed), the limit T -> 0
(exp(s T) of poles_contact's poles), and the arguments.

Tolerances are bounds of the form (constant) x (unit roundoff) x (condition), the condition
measured on the reference: an eigenvalue z of a matrix A moves by at most kappa(z) |dA|_2 to
first order (kappa = |x| |y| / |y^H x|, x and y its right and left eigenvectors)."""

import zlib

import numpy as np
import pytest
import scipy.linalg as sl
from test_runtime import Runtime, compile_configuration

import conftest
from conftest import ROOT
from hybridgen.arm import armfile
from hybridgen.evidence import sampled, verify
from hybridgen.kit import contract
from hybridgen.kit.codegen import codegen
from hybridgen.library.loader import HybridgenError

EPS = {"double": float(np.finfo(np.float64).eps) / 2, "float": float(np.finfo(np.float32).eps) / 2}
DTYPE = {"double": np.float64, "float": np.float32}
FORMULATIONS = contract.LABELS
PAPER = dict(S=np.diag([0.0, 1.0]), kp=np.array([2500.0, 400.0]), kv=np.array([300.0, 30.0]), kf=np.ones(2))


@pytest.fixture(scope="module")
def float_libs(tmp_path_factory):
    """The redundant planar arm in float: gravity, an uncontrolled subspace, structural poles
    (one float build: codegen is the expensive part of this file)."""
    out = tmp_path_factory.mktemp("sampled-float")
    names = ("planar_3r",)
    return {
        name: conftest.load(codegen(ROOT / "arms" / f"{name}.yaml", out / name, "float")) for name in names
    }


def library(compiled, float_libs, name, real):
    arm = armfile.load(ROOT / "arms" / f"{name}.yaml")
    return arm, (compiled(name)[1] if real == "double" else float_libs[name])


# ---------------------------------------------------------------- the zero-order hold


def zoh_scalings(X: np.ndarray) -> int:
    """An upper bound on zoh.c's squarings: those that bring |X|_1 under THETA = 4 by steps
    of 4 (zoh.c counts on the balanced X, whose norm is not larger on these matrices)."""
    norm = np.linalg.norm(X, 1)
    return max(0, int(np.ceil(np.log(norm / 4) / np.log(4)))) if norm > 0 else 0


def stiffness(rng, r: int, kind: str) -> np.ndarray:
    """A reduced plant's K (1/s^2): "spd" Q diag(1..1e9) Q^T; "inertia" M^-1 K_s, M SPD with
    eigenvalues 1e-3..10 (kg m^2: the Panda's wrist to its shoulder), K_s symmetric with both
    signs: a spring's positive stiffness 1e-1..1e7, gravity's negative -1e-1..-1e3 N m/rad; "held"
    the same with a non-symmetric part N, |N|_2 = 10 % of |K_s|_2 (the held J^T f_des term of
    d(g + J^T f_des)/dq). These are what sampled.c passes: M^-1 times a (nearly) symmetric
    stiffness, whose balanced exponential is well conditioned (the bound below); a general
    non-normal K is not a plant and can have kappa_exp far above |A_bal|."""
    Q = np.linalg.qr(rng.normal(size=(r, r)))[0]
    if kind == "spd":
        return Q @ np.diag(10 ** rng.uniform(0, 9, r)) @ Q.T
    W = np.linalg.qr(rng.normal(size=(r, r)))[0]
    M = Q @ np.diag(10 ** rng.uniform(-3, 1, r)) @ Q.T
    spring, gravity = 10 ** rng.uniform(-1, 7, r), -(10 ** rng.uniform(-1, 3, r))
    Ks = W @ np.diag(np.where(rng.random(r) < 0.5, spring, gravity)) @ W.T
    if kind == "held":
        N = rng.normal(size=(r, r))
        Ks = Ks + 0.1 * np.linalg.norm(Ks, 2) / np.linalg.norm(N, 2) * N
    return np.linalg.solve(M, Ks)


def zoh_reference(K: np.ndarray, T: float) -> np.ndarray:
    """[Phi, Gamma] (2r x 3r) in 30-digit arithmetic (mpmath) by another method than zoh.c's:
    the eigendecomposition X = -K T^2 = V diag(lambda) V^-1 and the closed forms, w = sqrt(lambda),
    C = cosh w, S = sinh(w) / w, X S = w sinh w, D = (cosh w - 1) / w^2. scipy's expm is not
    the reference: on these matrices its own error reaches 1e-12 where zoh.c's is 4e-15
    (checked in 30 digits)."""
    import mpmath as mp

    with mp.workdps(30):
        r = len(K)
        lam, V = mp.eig(mp.matrix((-K * T * T).tolist()))
        Vi = mp.inverse(V)
        w = [mp.sqrt(x) for x in lam]
        series = {
            "C": [mp.cosh(x) for x in w],
            "S": [mp.sinh(x) / x if x != 0 else mp.mpf(1) for x in w],
            "XS": [x * mp.sinh(x) for x in w],
            "D": [(mp.cosh(x) - 1) / x**2 if x != 0 else mp.mpf(1) / 2 for x in w],
        }
        f = {k: np.array((V * mp.diag(v) * Vi).apply(mp.re).tolist(), dtype=float) for k, v in series.items()}
    E = np.zeros((2 * r, 3 * r))
    E[:r, :r] = E[r:, r : 2 * r] = f["C"]
    E[:r, r : 2 * r] = E[r:, 2 * r :] = T * f["S"]
    E[r:, :r] = f["XS"] / T
    E[:r, 2 * r :] = T * T * f["D"]
    return E


@pytest.mark.parametrize("real", ["double", "float"])
def test_zero_order_hold(tmp_path, real):
    """zero_order_hold (zoh.c: [Phi, Gamma] from series in X = -K T^2) against the exponential
    of the block matrix A = [[0, I, 0], [-K, 0, I], [0, 0, 0]] T (double: in 30 digits,
    zoh_reference; float: scipy's expm), r = 1..7 (NQ = 7), K of three kinds
    (stiffness()) and T in 1e-4..1e-2 s (|A T|_1 up to ~1e7). Error measured in the balanced
    coordinates D^-1 E D of that matrix (scipy's matrix_balance), where the blocks' entries are
    comparable. Bound: scaling and squaring has a forward error of about (J + s) u
    kappa_exp(A) (Higham 2005, sec. 3; J the series' degree, s the squarings), kappa_exp ~
    |A_bal|_1 for these balanced matrices (M^-1 times a nearly symmetric stiffness); a factor 10
    on (J + s) for the products and sums. Measured: the worst error is 4 % of it in double, 6 % in float."""
    library, messages, flags = compile_configuration(tmp_path / "rt", 7, 12, real)
    assert flags == "strict", messages
    rt = Runtime(library, 7, 12, real)
    rng = np.random.default_rng(7)
    u, J = EPS[real], (11 if real == "double" else 7)
    worst = 0.0
    for trial in range(60):
        r, kind = int(rng.integers(1, 8)), ("spd", "inertia", "held")[trial % 3]
        K = rt.real_array(stiffness(rng, r, kind)).astype(float)  # what the C sees
        T = float(rt.dtype(10 ** rng.uniform(-4, -2)))
        n = 3 * r
        A = np.zeros((n, n))
        A[:r, r : 2 * r], A[r : 2 * r, :r], A[r : 2 * r, 2 * r :] = T * np.eye(r), -K * T, T * np.eye(r)
        Kc = np.zeros((7, 7), rt.dtype)
        Kc[:r, :r] = K
        E = np.zeros((2 * r, n), rt.dtype)
        assert rt.call("zero_order_hold", Kc, r, rt.real_array([T]), E) == 0, (trial, kind)
        expected = zoh_reference(K, T) if real == "double" else sl.expm(A)[: 2 * r]
        balanced, (d, _) = sl.matrix_balance(A, permute=False, separate=True)
        D = d[: 2 * r, None] / d[None, :]
        error = np.linalg.norm((E - expected) / D) / np.linalg.norm(expected / D)
        norm = np.linalg.norm(balanced, 1)
        bound = 10 * (J + zoh_scalings(-K * T * T)) * u * max(1.0, norm)
        worst = max(worst, error / bound)
        assert error <= bound, (trial, kind, r, norm, error, bound)
    print(f"zero_order_hold {real}: worst error / bound {worst:.2g}")


# ---------------------------------------------------------------- against the reference


def kappa(A: np.ndarray, z: complex) -> float:
    """Condition number of A's eigenvalue nearest z."""
    w, left, right = sl.eig(A, left=True, right=True)
    i = int(np.argmin(np.abs(w - z)))
    x, y = right[:, i], left[:, i]
    return float(np.linalg.norm(x) * np.linalg.norm(y) / abs(np.vdot(y, x)))


def random_case(arm, lib, rng, formulation, delay, remedies):
    """A random configuration, S (0/1 diagonal or rotated), gains, a spring k F with k in
    [1e2, 1e7] N/m, T in [1e-4, 1e-2] s, f_des in the force rows; inputs rounded to the library's
    precision, so the reference sees what the C sees."""

    def r(x):
        return np.asarray(x, dtype=lib.dtype).astype(float)

    case = verify.random_case(arm, rng, lib.dtype)
    S = case["S"]
    F = np.eye(arm.nt) - S
    k, T = 10 ** rng.uniform(2, 7), r(10 ** rng.uniform(-4, -2))
    extra = {}
    if remedies:
        extra = dict(kd=case["kd"], ki=case["ki"], tau_f=float(r(10 ** rng.uniform(-4, -2))))
    extra["f_des"] = r(F @ (10 * rng.normal(size=arm.nt)))
    args = (case["q"], S, case["kp"], case["kv"], case["kf"], r(k * F), formulation, float(T), delay)
    return args, extra, (k, float(T))


@pytest.mark.parametrize(
    "name, real",
    [(n, "double") for n in conftest.BUNDLED] + [("planar_3r", "float")],
)
def test_against_reference(compiled, float_libs, name, real):
    """Every formulation, delay 0 and 1, remedies off and on, random configurations: the C's
    poles and radius against the reference's. Bound per pole: kappa(z) eta |A|_2 + eta, with
    eta = 1e-9 in double (the reference's finite-difference G, relative error ~1e-10, and the
    reference's expm and zoh.c, (m + s) u kappa_exp ~ 1e-11, with margin) and 1e4 u in float
    (the library's own rounding through the kernels, the zero-order hold (s + J ~ 30 steps,
    kappa_exp up to ~100) and the QR iteration)."""
    arm, lib = library(compiled, float_libs, name, real)
    rng = np.random.default_rng(zlib.crc32(f"{name} {real}".encode()))
    rcond = contract.NUMERICS[real]["rank_rtol"]
    eta = 1e-9 if real == "double" else 1e4 * EPS[real]
    checked = 0
    for trial in range(4 if real == "double" else 6):
        for formulation in FORMULATIONS:
            for delay in (0, 1):
                remedies = (trial + delay) % 2 == 1
                args, extra, (k, T) = random_case(arm, lib, rng, formulation, delay, remedies)
                try:
                    re, im, n_poles, n_structural, radius = lib.poles_sampled(*args, **extra)
                except HybridgenError as e:  # ORIGINAL at a singular square J: refused by both
                    assert e.name == "ERR_SINGULAR" and formulation == "original", e
                    continue
                expected = sampled.sampled_loop(arm, *args, rcond, **extra)
                A = expected["loop"]
                label = f"{name} {formulation} delay {delay} remedies {remedies} k {k:.3g} T {T:.3g}"
                assert n_poles == len(expected["poles"]), label
                assert n_structural == len(expected["structural"]), label
                scale = eta * max(1.0, np.linalg.norm(A, 2))
                z = re[:n_poles] + 1j * im[:n_poles]
                for p in expected["poles"]:  # every reference pole has a C pole within its bound
                    bound = kappa(A, p) * scale + eta
                    assert np.min(np.abs(z - p)) <= bound, (label, p, bound)
                top = expected["poles"][np.argmax(np.abs(expected["poles"]))]
                assert abs(radius - expected["radius"]) <= kappa(A, top) * scale + eta, label
                assert radius == pytest.approx(np.max(np.abs(z)), rel=4 * EPS[real])
                structural = np.sort_complex(
                    re[n_poles : n_poles + n_structural] + 1j * im[n_poles:][:n_structural]
                )
                assert np.allclose(
                    structural, np.sort_complex(expected["structural"]), atol=1e3 * EPS[real]
                ), label
                checked += 1
    assert checked >= 20


def match(got: np.ndarray, expected: np.ndarray, tolerance: float) -> float:
    """Largest distance of a one-to-one greedy matching of two multisets of poles."""
    got, worst = list(got), 0.0
    for p in sorted(expected, key=lambda x: -abs(x)):
        i = int(np.argmin([abs(g - p) for g in got]))
        worst = max(worst, abs(got.pop(i) - p))
    return worst


@pytest.mark.parametrize("delay", [0, 1])
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_reduction_is_exact_without_held_gravity(compiled, formulation, delay):
    """On the paper's arm (no gravity) with f_des = 0, G = 0: the poles and structural poles
    together are the eigenvalues of the loop in joint coordinates with nothing removed. The
    spring acts on one force row only and kf = 0 on another row, so there is an uncontrolled
    subspace, unread filter states and an unexcited integral. The full loop's double
    eigenvalues at 1 are defective (Jordan blocks of order 2): eig returns them to
    ~sqrt(u |A|), hence the bound 10 sqrt(u |A|_2); the simple ones are far more accurate."""
    arm, lib = compiled("an_hollerbach_2r")
    S = np.diag([0.0, 0.0])  # both rows force-controlled
    Ke = np.diag([3e4, 0.0])  # the wall along x only: y is uncontrolled
    kf = np.array([1.0, 0.0])
    q = np.array([0.4, 1.1])
    extra = dict(kd=np.array([5.0, 0.0]), ki=np.array([3.0, 0.0]), tau_f=0.003)
    re, im, n_poles, n_structural, radius = lib.poles_sampled(
        q, S, PAPER["kp"], PAPER["kv"], kf, Ke, formulation, 1e-3, delay, **extra
    )
    full = sampled.full_loop(arm, q, S, PAPER["kp"], PAPER["kv"], kf, Ke, formulation, 1e-3, delay, 1e-10,
                             extra["kd"], extra["ki"], extra["tau_f"], np.zeros(2))  # fmt: skip
    assert n_poles + n_structural == len(full) and n_structural >= 2 + 1 + 1  # V_n, filter, integral
    got = re[: n_poles + n_structural] + 1j * im[: n_poles + n_structural]
    assert match(got, np.linalg.eigvals(full), 0) <= 10 * np.sqrt(EPS["double"] * np.linalg.norm(full, 2))
    assert np.all(got[n_poles : n_poles + 2] == 1)  # the uncontrolled subspace's, exactly


def test_held_gravity_moves_the_uncontrolled_poles(compiled):
    """planar_3r (gravity along -y, three joints, task x, y): its self-motion is uncontrolled. The
    controller's gravity, held over each period, leaves b'' = -Gu (b - b_k): structural poles 1
    and cos(sqrt(Gu) T), off z = 1 by ~Gu T^2 / 2 (closed form), not hidden."""
    arm, lib = compiled("planar_3r")
    q, S = np.array([0.3, 0.9, -0.6]), np.diag([1.0, 1.0])
    kp, kv = np.full(3, 400.0), np.full(3, 40.0)
    out = lib.poles_sampled(q, S, kp, kv, np.zeros(2), np.zeros((2, 2)), "min_norm", 1e-2, 0)
    re, im, n_poles, n_structural, _ = out
    assert n_structural == 2
    poles = np.sort(re[n_poles : n_poles + 2])
    expected = sampled.sampled_loop(
        arm, q, S, kp, kv, np.zeros(2), np.zeros((2, 2)), "min_norm", 1e-2, 0, 1e-10
    )
    assert np.allclose(np.sort(expected["structural"].real), poles, rtol=0, atol=1e-9)
    # 1, and one moved off it. The 1 is exact in exact arithmetic (the mode b = b_k feels no
    # force: C + T^2 D Gu = 1 for X = -Gu T^2), computed from entries of order 1 with a rounding
    # of a few u (2 eps measured); the moved one is ~Gu T^2 / 2 = 3e-3 off.
    u = np.finfo(np.float64).eps / 2
    assert np.min(np.abs(poles - 1)) <= 8 * u and np.max(np.abs(poles - 1)) > 1e-7


# ---------------------------------------------------------------- T -> 0


@pytest.mark.parametrize("name", ["an_hollerbach_2r", "panda"])
@pytest.mark.parametrize("formulation", FORMULATIONS)
def test_small_period_tends_to_the_continuous_poles(compiled, name, formulation):
    """Delay 0, remedies off: log(z) / T -> s, the poles of poles_contact, at first order in T
    (ZOH acts as a delay of T / 2 to first order), so the error halves with T: measured at
    T = 2e-6 and 1e-6, ratio in [1.8, 2.2] (the second-order term is ~T |s| smaller) or both
    errors below 1e-7 |s| (the rounding floor of log(z) / T)."""
    arm, lib = compiled(name)
    rng = np.random.default_rng(11)
    q = verify.sample_q(arm, rng)
    S = np.diag([0.0] + [1.0] * (arm.nt - 1))
    kp, kv, kf = rng.uniform(100, 1000, arm.nq), rng.uniform(10, 50, arm.nq), np.ones(arm.nt)
    Ke = np.diag([1e4] + [0.0] * (arm.nt - 1))
    re, im, n_structural, _ = lib.poles_contact(q, S, kp, kv, kf, Ke, formulation)
    s = (re + 1j * im)[: 2 * arm.nq - n_structural]
    errors = []
    for T in (2e-6, 1e-6):
        zr, zi, n_poles, _, _ = lib.poles_sampled(q, S, kp, kv, kf, Ke, formulation, T, 0)
        assert n_poles == len(s)
        errors.append(match(np.log(zr[:n_poles] + 1j * zi[:n_poles]) / T, s, 0))
    floor = 1e-7 * np.max(np.abs(s))
    assert (errors[1] < floor and errors[0] < floor) or 1.8 <= errors[0] / errors[1] <= 2.2, errors


# ---------------------------------------------------------------- the arguments


def test_arguments_and_batch(compiled):
    """The radius is the last return value; the remedies are keywords (zero = off); bad
    configuration is ERR_BAD_CONFIG, a NaN period ERR_NONFINITE; the batch form equals the
    single calls."""
    _, lib = compiled("an_hollerbach_2r")
    q, Ke = np.array([0.3, 1.2]), np.diag([1e5, 0.0])
    args = (q, PAPER["S"], PAPER["kp"], PAPER["kv"], PAPER["kf"], Ke, "min_norm")
    out = lib.poles_sampled(*args, 1e-3, 1)
    assert out[-1] == np.max(np.hypot(out[0], out[1])[: out[2]])
    assert lib.poles_sampled(*args, 1e-3, 1, kd=np.zeros(2), tau_f=0.0)[-1] == out[-1]
    assert lib.poles_sampled(*args, 1e-3, 1, kd=np.array([200.0, 0]))[-1] != out[-1]
    bad = [
        (0.0, 0, {}),
        (-1e-3, 0, {}),
        (1e-3, 2, {}),
        (1e-3, 0, {"tau_f": -1.0}),
        (1e-3, 0, {"kd": np.array([-1.0, 0])}),
        (1e-3, 0, {"ki": np.array([0, -1.0])}),
    ]
    for period, delay, extra in bad:
        with pytest.raises(HybridgenError, match="ERR_BAD_CONFIG"):
            lib.poles_sampled(*args, period, delay, **extra)
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        lib.poles_sampled(*args, float("nan"), 0)
    with pytest.raises(TypeError, match="keyword"):
        lib.poles_sampled(*args, 1e-3, 0, kx=np.zeros(2))
    qs = np.array([[0.3, 1.2], [0.5, 0.9], [0.1, 2.0]])
    batch = lib.poles_sampled_batch(qs, *args[1:], 1e-3, 1, kd=np.array([50.0, 0]))
    assert np.all(batch[-1] == 0)
    for i, qi in enumerate(qs):
        single = lib.poles_sampled(qi, *args[1:], 1e-3, 1, kd=np.array([50.0, 0]))
        for got, want in zip(batch[:-1], single):
            assert np.array_equal(got[i], want)
