"""The C runtime (templates/runtime/) on its own, at every size, in double and float.

tests/runtime/harness.c includes the runtime files with the configuration that
``hybridgen.kit.emit.runtime_header`` renders for a stand-in arm "rt" of NQ joints and NT task rows,
and exports thin wrappers; each configuration (NQ, NT, real) is one translation unit, compiled
with gen/kit/build.py's strict and optimization flags (warning-free), all of them once per session,
two at a time. Expected values come from LAPACK (numpy, scipy) or closed forms.

Sizes. The projection maps work on B, the k selected rows of J (NT x NQ): k x n means B of
k rows and n = NQ columns. The builds NT = 12, NQ = n (n = 1..12) with a selection S of every
rank k = 0..12 give MIN_NORM and DAMPED every k x n up to 12 x 12; ORIGINAL uses all of J
(B = J), so its shape is NT x NQ: those builds give 12 x n (tall), the builds NT = NQ = n the
square case (J^-1 S, ERR_SINGULAR), and NQ = 12, NT = m (m = 1..11) the wide one (m x 12, the
redundant arm). That is the border and the diagonal of the 12 x 12 grid, plus two of an odd NT
above NQ (NQ x NT = 2 x 5, 3 x 7: an odd k > NQ is factorised with a zero row, NT + 1 rows in
all, maps.c's QR_ROWS), 36 configurations per precision (72 builds) instead of 144 (288): every
path of the code (wide and tall QR, the per-k copies of qr_map up to MINDIM, the SVD path) at
every size it takes, in about a quarter of the build time. The builds NT = 12 give Cholesky at NQ = 1..12 and
eigenvalues_of_state_matrix at n = 2 NQ = 2..24 (the others leave cholesky.c and eigen.c out:
they depend on NQ alone); eigenvalues_of_order (run-time n = 1..24), the Jacobi SVD and pinv
(run-time m x n up to 12 x 12) run in the NQ = NT = 12 build.

Tolerances are written beside each check: u is the unit roundoff of the precision under test,
d the largest dimension, kappa the relevant condition number, and each bound is a perturbation
bound for a backward stable computation (backward error C d u |A|), with C = 10 to cover the
constants of both the runtime and the LAPACK reference. Random cases whose answer a cutoff
decides (a singular value within a factor 100 of RANK_RTOL sigma_max, sigma within 5% of the
damping threshold) are left out: either answer would be right there.
"""

from __future__ import annotations

import ctypes
import math
import subprocess
import types
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import linear_sum_assignment
from scipy.spatial.transform import Rotation

from hybridgen.arm import armfile
from hybridgen.base.resources import template_dir
from hybridgen.kit import build, contract, emit

ROOT = Path(__file__).resolve().parent.parent
HARNESS = Path(__file__).resolve().parent / "runtime" / "harness.c"
REALS = ("double", "float")
DTYPE = {"double": np.float64, "float": np.float32}
ORIGINAL, MIN_NORM, DAMPED = (f.value for f in (contract.ORIGINAL, contract.MIN_NORM, contract.DAMPED))
CODES = {name: value for name, value, _ in contract.ERROR_CODES}
OK, ERR_BAD_SELECTION, ERR_SINGULAR = CODES["OK"], CODES["ERR_BAD_SELECTION"], CODES["ERR_SINGULAR"]
UNDAMPED = 1  # damped_apply_map's answer when lambda = 0 (maps.c)
LAMBDA_MAX, THRESHOLD = armfile.Damping().lambda_max, armfile.Damping().threshold  # an arm file's defaults
C = 10  # the constant of every backward error bound below (see the module docstring)

SIZES = range(1, 13)
CONFIGS = sorted(
    {(n, 12) for n in SIZES} | {(n, n) for n in SIZES} | {(12, m) for m in SIZES} | {(2, 5), (3, 7)}
)


def unit_roundoff(real: str) -> float:
    return float(np.finfo(DTYPE[real]).eps) / 2


def numerics(real: str) -> dict:
    return contract.NUMERICS[real]


# ---------------------------------------------------------------- building the harness


def stand_in_arm(nq: int, nt: int):
    """The attributes of an Arm that emit.manifest reads, for an arm of nq joints and nt task rows
    (task rows cycle through the 6 rows of the twist when nt > 6: only pose.c reads them)."""
    ns = types.SimpleNamespace
    joints = tuple(
        ns(name=f"j{i}", type="revolute", limits=None, effort=None, velocity=None) for i in range(nq)
    )
    return ns(
        name="rt",
        sha256="0" * 64,
        convention="standard",
        nq=nq,
        nt=nt,
        task=tuple(f"row{i}" for i in range(nt)),
        task_indices=tuple(i % 6 for i in range(nt)),
        joints=joints,
        damping=ns(lambda_max=LAMBDA_MAX, threshold=THRESHOLD),
        base=ns(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)),
        tool=ns(xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0)),
        source=None,  # no file: the header says "from an arm file with sha256 ..."
    )


class Runtime:
    """One compiled configuration; each method calls one rt_test_* wrapper of harness.c."""

    def __init__(self, path: Path, nq: int, nt: int, real: str):
        self.dll = ctypes.CDLL(str(path))
        self.nq, self.nt, self.real, self.dtype = nq, nt, real, DTYPE[real]
        self.u = unit_roundoff(real)
        for name in ("nq", "nt", "real_size"):
            getattr(self.dll, f"rt_test_{name}").restype = ctypes.c_int
        assert (self.dll.rt_test_nq(), self.dll.rt_test_nt()) == (nq, nt)
        assert self.dll.rt_test_real_size() == np.dtype(self.dtype).itemsize

    def real_array(self, a) -> np.ndarray:
        return np.ascontiguousarray(a, dtype=self.dtype)

    def call(self, name: str, *args) -> int:
        converted = []
        for a in args:
            if isinstance(a, np.ndarray):
                assert a.flags.c_contiguous and a.dtype in (self.dtype, np.int32)
                converted.append(a.ctypes.data_as(ctypes.c_void_p))
            else:
                converted.append(ctypes.c_int(a))
        function = getattr(self.dll, f"rt_test_{name}")
        function.restype = ctypes.c_int
        return function(*converted)

    def eigenvalues_of_order(self, A):
        n = len(A)
        a, re, im = self.real_array(A).copy(), np.zeros(n, self.dtype), np.zeros(n, self.dtype)
        return self.call("eigenvalues_of_order", a, n, re, im), re, im

    def eigenvalues_of_state_matrix(self, A):
        assert len(A) == 2 * self.nq
        n = len(A)
        a, re, im = self.real_array(A).copy(), np.zeros(n, self.dtype), np.zeros(n, self.dtype)
        return self.call("eigenvalues_of_state_matrix", a, re, im), re, im

    def cholesky(self, M):
        L = self.real_array(M).copy()
        return self.call("cholesky", L), np.tril(L)

    def cholesky_solve(self, L, b):
        x = np.zeros(self.nq, self.dtype)
        self.call("cholesky_solve", self.real_array(L), self.real_array(b), x)
        return x

    def jacobi_svd(self, A):
        m, n = A.shape
        U, V, norm2 = np.zeros((m, n), self.dtype), np.zeros((n, n), self.dtype), np.zeros(n, self.dtype)
        return self.call("jacobi_svd", self.real_array(A), m, n, U, V, norm2), U, V, norm2

    def pinv(self, A):
        m, n = A.shape
        Ap, rank = np.full((n, m), np.nan, self.dtype), np.zeros(1, np.int32)
        return self.call("pinv", self.real_array(A), m, n, Ap, rank), Ap, int(rank[0])

    def _map(self, name, J, S, *formulation):
        P = np.full((self.nq, self.nt), np.nan, self.dtype)
        return self.call(name, self.real_array(J), self.real_array(S), *formulation, P), P

    def projection_map(self, J, S, formulation):
        return self._map("projection_map", J, S, formulation)

    def qr_map(self, J, S, formulation):
        return self._map("qr_map", J, S, formulation)

    def svd_projection_map(self, J, S, formulation):
        return self._map("svd_projection_map", J, S, formulation)

    def damped_map(self, J, S):
        return self._map("damped_map", J, S)

    def apply_map(self, J, S, formulation, X):
        Y = np.full((self.nq, X.shape[1]), np.nan, self.dtype)
        status = self.call(
            "apply_map",
            self.real_array(J),
            self.real_array(S),
            formulation,
            self.real_array(X),
            X.shape[1],
            Y,
        )
        return status, Y

    def rotation_log(self, R):
        w = np.zeros(3, self.dtype)
        self.call("rotation_log", self.real_array(R), w)
        return w


def compile_configuration(folder: Path, nq: int, nt: int, real: str) -> tuple[Path, str, str]:
    """(library, the strict build's compiler messages, ``flags`` it was finally built with).
    A configuration that the strict flags reject is built again with its warnings not fatal, so
    that its numerics are still tested (test_builds_warning_free reports the rejection)."""
    folder.mkdir(parents=True)
    header, config = emit.runtime_header(emit.manifest(stand_in_arm(nq, nt), [], real))
    # Cholesky and the eigenvalues depend on NQ alone: built only where NT = 12.
    only_maps = [] if nt == 12 else ["-DRT_TEST_MAPS_ONLY=1"]
    (folder / "rt.h").write_text(header)
    (folder / "hg_config.h").write_text(config)
    library = folder / "librt.so"
    command = [
        build.compiler(),
        *build.STRICT_FLAGS,
        *build.CODEGEN_FLAGS,
        "-fPIC",
        "-shared",
        *only_maps,
        "-I",
        str(folder),
        "-I",
        str(template_dir("runtime")),
        "-o",
        str(library),
        str(HARNESS),
        "-lm",
    ]
    strict = subprocess.run(command, capture_output=True, text=True)
    if strict.returncode == 0:
        return library, strict.stderr, "strict"
    relaxed = subprocess.run([*command[:-1], "-Wno-error", "-lm"], capture_output=True, text=True)
    assert relaxed.returncode == 0, relaxed.stderr
    return library, strict.stderr, "-Wno-error"


@pytest.fixture(scope="session")
def builds(tmp_path_factory):
    """(nq, nt, real) -> (Runtime, strict compiler messages, flags): every configuration, compiled
    once per session, two at a time (the machine's two cores)."""
    top = tmp_path_factory.mktemp("runtime")
    keys = [(nq, nt, real) for nq, nt in CONFIGS for real in REALS]
    with ThreadPoolExecutor(max_workers=2) as pool:
        results = list(pool.map(lambda key: compile_configuration(top / "{}x{}_{}".format(*key), *key), keys))
    return {
        key: (Runtime(library, *key), messages, flags)
        for key, (library, messages, flags) in zip(keys, results)
    }


@pytest.fixture(scope="session")
def runtime(builds):
    return lambda nq, nt, real: builds[nq, nt, real][0]


def config_params(configs):
    return [pytest.param(nq, nt, real, id=f"{nq}x{nt}-{real}") for nq, nt in configs for real in REALS]


@pytest.mark.parametrize("nq, nt, real", config_params(CONFIGS))
def test_builds_warning_free(builds, nq, nt, real):
    """The runtime at this size compiles under gen/kit/build.py's strict flags with no message (at
    NT = 1 GCC's -Warray-bounds once rejected maps.c: see selected_count there)."""
    _, messages, flags = builds[nq, nt, real]
    assert flags == "strict" and messages == "", messages


# ---------------------------------------------------------------- eigenvalues


def pairing(got, want):
    """Indices into ``want`` pairing it optimally with ``got`` (as multisets)."""
    rows, cols = linear_sum_assignment(np.abs(got[:, None] - want[None, :]))
    order = np.empty(len(got), dtype=int)
    order[rows] = cols
    return order


def check_layout(status, re, im):
    """OK, and complex pairs conjugate and adjacent, +imag first; real ones with im exactly 0."""
    assert status == OK
    k = 0
    while k < len(re):
        if im[k] == 0:
            k += 1
            continue
        assert im[k] > 0 and k + 1 < len(re), f"pair at {k} not +imag first: {im}"
        assert re[k + 1] == re[k] and im[k + 1] == -im[k], f"pair at {k} not conjugate: {re} {im}"
        k += 2
    return re.astype(np.float64) + 1j * im.astype(np.float64)


def eigen_bound(A, u):
    """LAPACK's eigenvalues of A and the error bound of each. Both routines balance A first, by
    exact scalings with powers of 2 (the runtime as EISPACK's balanc, LAPACK's gebal likewise:
    Parlett-Reinsch), and then reduce the balanced matrix B by backward stable steps: each
    computed eigenvalue is exact for B + E with |E|_F <= C n u |B|_F, and moves by at most
    kappa_i |E| to first order, kappa_i = 1 / |y_i^H x_i| (unit left and right eigenvectors of
    B). B is LAPACK's (scipy's matrix_balance, scaling only); the bound of the unbalanced A
    would be vacuous for a graded matrix (|A| kappa_A ~ 10^12 times larger)."""
    B = scipy.linalg.matrix_balance(A, permute=False)[0]
    w, vl, vr = scipy.linalg.eig(B, left=True, right=True)
    kappa = 1 / np.abs(np.sum(vl.conj() * vr, axis=0))
    return w, C * len(A) * u * np.linalg.norm(B) * kappa


def check_eigenvalues(status, re, im, A, u, label):
    got = check_layout(status, re, im)
    want, tol = eigen_bound(A, u)
    order = pairing(got, want)
    err = np.abs(got - want[order])
    assert np.all(err <= tol[order]), f"{label}: errors {err}\n  > tolerances {tol[order]}\n{A!r}"


def random_matrices(n, rng, real):
    """(label, matrix) of the kinds whose eigenvalues are compared with LAPACK's, rounded to the
    precision under test (so LAPACK sees the very matrix the runtime does)."""
    span = 6 if real == "float" else 12  # decades of the graded entries, within range of real
    yield "random", rng.normal(size=(n, n))
    yield "random scaled", 10.0 ** rng.uniform(-3, 3) * rng.normal(size=(n, n))
    grading = np.logspace(-span / 2, span / 2, n)
    yield "graded similarity", rng.normal(size=(n, n)) * grading[:, None] / grading[None, :]
    yield "graded entries", rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-span / 2, span / 2, (n, n))
    pairs = rng.normal(size=n // 3) + 1j * rng.uniform(0.5, 2, n // 3)  # distinct roots: no Jordan block
    roots = np.concatenate([pairs, pairs.conj(), rng.normal(size=n - 2 * len(pairs))])
    companion = np.diag(np.ones(n - 1), -1)
    companion[:, -1] = -np.real(np.poly(roots))[1:][::-1]
    yield "companion", companion
    yield "hessenberg", np.triu(rng.normal(size=(n, n)), -1)
    pairs = np.zeros((n, n))
    for k in range(0, n - 1, 2):
        pairs[k : k + 2, k : k + 2] = [[rng.normal(), -(k + 1.0)], [k + 1.0, rng.normal()]]
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    yield "complex pairs, rotated", Q @ pairs @ Q.T


def exact_cases(n, rng):
    """(label, matrix, its exact eigenvalues, largest Jordan block): closed forms."""
    yield "zero", np.zeros((n, n)), np.zeros(n), 1
    d = np.round(rng.normal(size=n), 3)
    yield "upper triangular", np.triu(rng.normal(size=(n, n)), 1) + np.diag(d), d, 1
    graded = np.triu(rng.normal(size=(n, n)) * np.logspace(0, 6, n), 1)
    yield "upper triangular, graded", graded + np.diag(d), d, 1
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    for sizes in ([n], [n - n // 2, n // 2], [2] * (n // 2) + [1] * (n % 2), [3] * (n // 3) + [1] * (n % 3)):
        sizes = [m for m in sizes if m > 0]
        values = np.arange(len(sizes), dtype=float) * 2.0 - 1.0  # separated by 2
        blocks = [v * np.eye(m) + np.diag(np.ones(m - 1), 1) for v, m in zip(values, sizes)]
        block = scipy.linalg.block_diag(*blocks)
        exact = np.concatenate([np.full(m, v) for v, m in zip(values, sizes)])
        yield f"Jordan blocks {sizes}", block, exact, max(sizes)
        yield f"Jordan blocks {sizes}, rotated", Q @ block @ Q.T, exact, max(sizes)


def check_exact(status, re, im, A, exact, block, u, label):
    """Against the closed form. A triangular matrix (block 1, no rotation) deflates at once:
    every subdiagonal entry is 0, balancing scales by powers of 2 and keeps the diagonal, so the
    eigenvalues are the diagonal exactly (tolerance 0). Jordan blocks of size m: the perturbation
    of size |E| = C n u |A|_F (backward error) moves a defective eigenvalue by up to ~|E|^(1/m)
    (Lidskii; for J_m(0) + E the eigenvalues are the m-th roots of det E-terms): tolerance
    2 (C n u max(1, |A|_F))^(1/m), the factor 2 for the eigenvalue separation of 2."""
    got = check_layout(status, re, im)
    if block == 1 and not np.any(np.tril(A, -1)):
        exact = np.diag(A)  # as rounded to the precision under test
    want = np.asarray(exact, dtype=complex)[pairing(got, np.asarray(exact, dtype=complex))]
    if block == 1 and not np.any(np.tril(A, -1)):
        assert np.array_equal(got, want), f"{label}: {got} != {want}"
        return
    tol = 2 * (C * len(A) * u * max(1.0, np.linalg.norm(A))) ** (1.0 / block)
    err = np.abs(got - want)
    assert np.all(err <= tol), f"{label}: errors {err} > {tol}"


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("n", range(1, 25))
def test_eigenvalues_of_order(runtime, n, real):
    """eigenvalues_of_order at run-time order n (a build with NQ = 12: n <= NS = 24)."""
    lib = runtime(12, 12, real)
    rng = np.random.default_rng(1000 + n)
    for _ in range(5):
        for label, A in random_matrices(n, rng, real):
            A = lib.real_array(A).astype(np.float64)
            check_eigenvalues(*lib.eigenvalues_of_order(A), A, lib.u, label)
    for label, A, exact, block in exact_cases(n, rng):
        A = lib.real_array(A).astype(np.float64)
        check_exact(*lib.eigenvalues_of_order(A), A, exact, block, lib.u, label)


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("nq", SIZES)
def test_eigenvalues_of_state_matrix(runtime, nq, real):
    """eigenvalues_of_state_matrix, n = 2 NQ a compile-time constant, NQ = 1..12."""
    lib = runtime(nq, 12, real)
    n = 2 * nq
    rng = np.random.default_rng(2000 + n)
    for _ in range(5):
        for label, A in random_matrices(n, rng, real):
            A = lib.real_array(A).astype(np.float64)
            check_eigenvalues(*lib.eigenvalues_of_state_matrix(A), A, lib.u, label)
    for label, A, exact, block in exact_cases(n, rng):
        A = lib.real_array(A).astype(np.float64)
        check_exact(*lib.eigenvalues_of_state_matrix(A), A, exact, block, lib.u, label)


# ---------------------------------------------------------------- projection maps


def with_singular_values(rng, m, n, s):
    """An m x n matrix U diag(s) V^T with random orthonormal U, V (len(s) <= min(m, n))."""
    U = np.linalg.qr(rng.normal(size=(m, m)))[0][:, : len(s)]
    V = np.linalg.qr(rng.normal(size=(n, n)))[0][:, : len(s)]
    return (U * np.asarray(s, dtype=float)) @ V.T


def jacobians(rng, nt, nq, real):
    """(label, J): well and moderately conditioned (the QR fast path), ill-conditioned beyond
    QR_COND_MAX but inside the rank cutoff (the SVD path, every singular value kept),
    near-singular (a singular value below the damping threshold) and rank-deficient."""
    r = min(nt, nq)
    moderate, ill = (1e5, 1e9) if real == "double" else (30.0, 1e4)
    yield "well-conditioned", with_singular_values(rng, nt, nq, rng.uniform(0.5, 2, r))
    yield "moderately conditioned", with_singular_values(rng, nt, nq, np.geomspace(1, 1 / moderate, r))
    yield "ill-conditioned", with_singular_values(rng, nt, nq, np.geomspace(1, 1 / ill, r))
    yield "near-singular", with_singular_values(rng, nt, nq, np.r_[rng.uniform(0.5, 2, r - 1), 0.02])
    yield (
        "rank-deficient",
        with_singular_values(
            rng, nt, nq, np.r_[rng.uniform(0.5, 2, r - max(1, r // 2)), np.zeros(max(1, r // 2))]
        ),
    )
    yield "zero", np.zeros((nt, nq))


def selections(rng, nt):
    """(label, S, W): a 0/1 diagonal S of each rank k = 0..NT (random rows) and a rotated S =
    W W^T of each rank k = 1..NT (W random with orthonormal columns); S = W W^T either way."""
    for k in range(nt + 1):
        rows = np.sort(rng.choice(nt, k, replace=False))
        W = np.eye(nt)[:, rows]
        yield f"diagonal rank {k}", W @ W.T, W
    for k in range(1, nt + 1):
        W = np.linalg.qr(rng.normal(size=(nt, k)))[0]
        yield f"rotated rank {k}", W @ W.T, W


def basis(S):
    """W (orthonormal columns, S = W W^T) of a selection as rounded: its exact 0/1 diagonal
    rows, else the eigenvectors of eigenvalue ~1 (LAPACK's eigh)."""
    if not np.any(S - np.diag(np.diag(S))) and np.all((np.diag(S) == 0) | (np.diag(S) == 1)):
        return np.eye(len(S))[:, np.diag(S) == 1]
    values, vectors = np.linalg.eigh(0.5 * (S + S.T))
    return vectors[:, values > 0.5]


class Expected(types.SimpleNamespace):
    """The map of a formulation from numpy (status, P, tol) and what decides the path."""


def expected_map(J, S, formulation, real, u):
    """The map P (NQ x NT) from LAPACK, its status and its tolerance.

    ORIGINAL and MIN_NORM are pseudoinverses of B (B = J for ORIGINAL, P = J^+ S or J^-1 S;
    B = W^T J for MIN_NORM, P = B^+ W^T = (S J)^+) with the rank cutoff sigma > RANK_RTOL
    sigma_max. Wedin's bound |(B + E)^+ - B^+|_2 <= sqrt 2 |B^+|_2^2 |E|_2 (same rank) with the
    backward error |E| <= C d u |B| gives tol = C d u sigma_1 / sigma_r^2 (sigma_r the smallest
    kept), for the QR path too (Householder QR least squares is columnwise backward stable).
    DAMPED: P = sum_i f(sigma_i) v_i u_i^T W^T, f(s) = s / (s^2 + lambda^2), from LAPACK's SVD
    of B = W^T J; |f'| <= 1 / lambda^2 and the divided differences of f are <= 1 / lambda^2, so
    P moves by <= 2 |E| / lambda^2, and lambda^2 = lambda_max^2 (1 - (sigma / threshold)^2) by
    2 lambda_max^2 sigma |E| / threshold^2, times |dP / d lambda^2| <= 0.33 / lambda^3: tol =
    C d u |B| (2 / lambda^2 + lambda_max^2 sigma / (threshold^2 lambda^3))."""
    rtol = numerics(real)["rank_rtol"]
    nt, nq = J.shape
    d = max(nt, nq)
    W = basis(S)
    B = J if formulation == ORIGINAL else W.T @ J
    s = np.linalg.svd(B, compute_uv=False) if B.size else np.zeros(0)
    e = Expected(status=OK, B=B, sigma=s, damped=False, ambiguous=False)
    if formulation == DAMPED and W.shape[1] > 0:
        sigma = s.min()
        e.ambiguous = abs(sigma - THRESHOLD) < 0.05 * THRESHOLD  # lambda ~ 0: the schedule is too steep
        if sigma < THRESHOLD:
            lam2 = LAMBDA_MAX**2 * (1 - (sigma / THRESHOLD) ** 2)
            Ub, sb, Vbt = np.linalg.svd(B, full_matrices=False)
            e.P = (Vbt.T * (sb / (sb**2 + lam2))) @ Ub.T @ W.T
            e.tol = C * d * u * s.max() * (2 / lam2 + LAMBDA_MAX**2 * sigma / (THRESHOLD**2 * lam2**1.5))
            e.damped = True
            return e
    kept = s[s > rtol * s.max()] if s.size and s.max() > 0 else np.zeros(0)
    e.rank = len(kept)
    e.ambiguous |= bool(np.any((s > rtol * s.max() / 100) & (s < 100 * rtol * s.max()))) if s.size else False
    e.tol = C * d * u * kept[0] / kept[-1] ** 2 if len(kept) else C * d * u
    if formulation == ORIGINAL:
        if nt == nq and e.rank < nq:
            e.status, e.P = ERR_SINGULAR, np.zeros((nq, nt))
        else:
            e.P = np.linalg.pinv(J, rcond=rtol) @ S
    else:
        e.P = np.linalg.pinv(S @ J, rcond=rtol)
    return e


def qr_path_expected(e, real):
    """Whether the QR fast path must be taken (True), must not (False), or may (None): its
    condition bound |R|_F |R^-1|_F is >= cond(B) and <= min(k, NQ) cond(B) (1% for rounding)."""
    if e.B.shape[0] == 0:
        return True  # S = 0: P = 0 without a factorization
    limit = numerics(real)["qr_cond_max"]
    s = e.sigma
    cond = s.max() / s.min() if s.min() > 0 else np.inf
    if cond > 1.01 * limit:
        return False
    if 1.01 * len(s) * cond < limit:
        return True
    return None


def check_map(label, status, P, e):
    assert status == e.status, f"{label}: status {status}, expected {e.status}"
    err = np.linalg.norm(P.astype(np.float64) - e.P, 2) if P.size else 0.0
    assert err <= e.tol, f"{label}: |P - P_lapack|_2 = {err:.3g} > {e.tol:.3g}"


@pytest.mark.parametrize("nq, nt, real", config_params(CONFIGS))
def test_projection_maps(runtime, nq, nt, real):
    """projection_map (after check_selection), its QR path and SVD path alone, damped_apply_map
    and apply_map against numpy, for every selection rank and kind of J at this size."""
    lib = runtime(nq, nt, real)
    rng = np.random.default_rng(100 * nq + nt)
    checked = {ORIGINAL: 0, MIN_NORM: 0, DAMPED: 0}
    paths = set()
    for j_label, J in jacobians(rng, nt, nq, real):
        J = lib.real_array(J).astype(np.float64)
        for s_label, S, _ in selections(rng, nt):
            S = lib.real_array(S).astype(np.float64)
            X = rng.normal(size=(nt, 3))
            for formulation in (ORIGINAL, MIN_NORM, DAMPED):
                label = f"{j_label} J, {s_label} S, formulation {formulation}"
                e = expected_map(J, S, formulation, real, lib.u)
                if e.ambiguous:
                    continue  # a singular value within a factor 100 of a cutoff: either answer is right
                check_map(label, *lib.projection_map(J, S, formulation), e)
                status, Y = lib.apply_map(J, S, formulation, lib.real_array(X))
                check_map(
                    label + " (apply_map)",
                    status,
                    Y,
                    Expected(status=e.status, P=e.P @ X, tol=e.tol * np.linalg.norm(X, 2)),
                )
                checked[formulation] += 1
                if formulation == DAMPED:
                    status, P = lib.damped_map(J, S)
                    if e.damped:
                        check_map(label + " (damped_apply_map)", status, P, e)
                    else:
                        assert status == UNDAMPED and np.all(np.isnan(P)), f"{label}: lambda = 0, P untouched"
                    continue
                check_map(label + " (SVD path)", *lib.svd_projection_map(J, S, formulation), e)
                taken, P = lib.qr_map(J, S, formulation)
                want = qr_path_expected(e, real)
                assert want is None or taken == int(want), f"{label}: QR path taken {taken}, expected {want}"
                paths.add(taken)
                if taken:
                    check_map(label + " (QR path)", OK, P, e)
    assert paths == {0, 1} and min(checked.values()) > 0, (paths, checked)


@pytest.mark.parametrize("nq, nt, real", config_params([(nq, nt) for nq, nt in CONFIGS if nt > 1]))
def test_bad_selection(runtime, nq, nt, real):
    """S not symmetric, or not idempotent, beyond SELECTION_TOL: ERR_BAD_SELECTION."""
    lib = runtime(nq, nt, real)
    J = np.ones((nt, nq))
    asymmetric = np.eye(nt)
    asymmetric[0, 1] = 100 * numerics(real)["selection_tol"]
    for S in (asymmetric, 0.5 * np.eye(nt)):
        for formulation in (ORIGINAL, MIN_NORM, DAMPED):
            assert lib.projection_map(J, S, formulation)[0] == ERR_BAD_SELECTION


def damping_bound_cases(rng, k, nq):
    """(label, singular values of B, k x nq) straddling the damping threshold t, r = min(k, NQ) of
    them: "proven", 1 / |B^+|_F = (sum sigma^-2)^(-1/2) >= 2 t (all sigma >= 2 sqrt(r) t), and
    "proven, tight" (sigma_min slightly above t, the others 20 t: the bound 1.5% above t, proven
    where the rounding margin allows, e.g. in float at the Panda's 7 x 6, where it is 0.7%);
    "band", sigma_min >= 1.27 t but the bound 0.9 t (all sigma = 0.9 sqrt(r) t, r >= 2); "below",
    sigma_min = t / 2; "straddling", random sigma within a factor 1.5 of sqrt(r) t, on either side
    of both."""
    r = min(k, nq)
    yield "proven", 2 * np.sqrt(r) * THRESHOLD * rng.uniform(1, 4, r)
    others = np.full(r - 1, 20 * THRESHOLD)
    x = 1 / np.sqrt(1 / (1.015 * THRESHOLD) ** 2 - np.sum(others**-2.0))
    yield "proven, tight", np.r_[x, others]
    if r >= 2:
        yield "band", np.full(r, 0.9 * np.sqrt(r) * THRESHOLD)
    yield "below", np.r_[0.5 * THRESHOLD, rng.uniform(1, 2, r - 1)]
    for _ in range(3):
        yield "straddling", np.sqrt(r) * THRESHOLD * np.exp(rng.uniform(-0.4, 0.4, r))


@pytest.mark.parametrize("nq, nt, real", config_params(CONFIGS))
def test_damped_fast_path_decision(runtime, nq, nt, real):
    """DAMPED takes MIN_NORM's QR path (qr_map with DAMPED returns 1) only when the bound
    sigma_min >= 1 / |R^-1|_F = (sum sigma_i^-2)^(-1/2) proves sigma_min >= DAMPING_THRESHOLD:
    never when sigma_min < t (the proof) nor when that bound is < t (the decision is the
    bound's), always when the bound clears t by twice the runtime's rounding margin
    (singular_value_floor: (1 - gamma (2 kappa + 1)) / |B^+|_F, gamma = 8 MAXDIM MINDIM EPS,
    kappa = |B|_F |B^+|_F). Where it takes it, projection_map and apply_map give MIN_NORM's
    results bit for bit; where not, projection_map gives today's dispatch bit for bit
    (damped_apply_map's SVD, and MIN_NORM's map where that finds lambda = 0), whose agreement
    with LAPACK test_projection_maps checks. B = W^T J is built with the singular values of
    damping_bound_cases (for a rotated S, J = W B + (I - S) N), rounded to the precision; the
    expectations use the singular values of the rounded B (numpy, double)."""
    lib = runtime(nq, nt, real)
    rng = np.random.default_rng(7 * nq + 131 * nt)
    gamma = 8 * max(nq, nt) * min(nq, nt) * numerics(real)["eps"]
    cond_max = numerics(real)["qr_cond_max"]
    seen = {"proven": 0, "band": 0, "below": 0, "taken": 0, "not taken": 0}
    for s_label, S, W in selections(rng, nt):
        k = W.shape[1]
        if k == 0:
            continue
        for label, sigma in damping_bound_cases(rng, k, nq):
            B = with_singular_values(rng, k, nq, sigma)
            J = W @ B + (np.eye(nt) - W @ W.T) @ rng.normal(size=(nt, nq))
            J, S = lib.real_array(J).astype(np.float64), lib.real_array(S).astype(np.float64)
            s = np.linalg.svd(basis(S).T @ J, compute_uv=False)
            bound = 1 / np.sqrt(np.sum(s**-2.0))
            kappa = np.sqrt(np.sum(s**2)) / bound
            case = f"{s_label} S, {label} sigma {s}, bound {bound:.6g}"
            taken, P = lib.qr_map(J, S, DAMPED)
            assert taken in (0, 1), case
            if taken:
                seen["taken"] += 1
                assert s.min() >= THRESHOLD and bound >= THRESHOLD, case
            else:
                seen["not taken"] += 1
            if bound * (1 - 2 * gamma * (2 * kappa + 1)) >= THRESHOLD and 1.01 * kappa <= cond_max:
                assert taken == 1, case
                seen["proven"] += 1
            if label == "band":
                assert taken == 0, case
                seen["band"] += 1
            if label == "below":
                assert taken == 0, case
                seen["below"] += 1
            X = lib.real_array(rng.normal(size=(nt, 3)))
            status, P_damped = lib.projection_map(J, S, DAMPED)
            status_y, Y_damped = lib.apply_map(J, S, DAMPED, X)
            if taken:
                status_m, P_m = lib.projection_map(J, S, MIN_NORM)
                status_ym, Y_m = lib.apply_map(J, S, MIN_NORM, X)
                taken_m, P_qr = lib.qr_map(J, S, MIN_NORM)
                assert (status, status_y, status_m, status_ym, taken_m) == (OK, OK, OK, OK, 1), case
                assert np.array_equal(P, P_qr), case
                assert np.array_equal(P_damped, P_m) and np.array_equal(Y_damped, Y_m), case
                continue
            svd_status, P_svd = lib.damped_map(J, S)
            want = lib.projection_map(J, S, MIN_NORM) if svd_status == UNDAMPED else (svd_status, P_svd)
            assert status == want[0] and np.array_equal(P_damped, want[1]), case
    assert seen["proven"] and seen["below"] and seen["taken"] and seen["not taken"], seen
    assert seen["band"] or min(nt, nq) == 1, seen


# ---------------------------------------------------------------- Cholesky


def spd(rng, n, cond):
    """Q diag(geomspace(1, 1 / cond)) Q^T, Q random orthogonal."""
    Q = np.linalg.qr(rng.normal(size=(n, n)))[0]
    return (Q * np.geomspace(1, 1 / cond, n)) @ Q.T


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("nq", SIZES)
def test_cholesky(runtime, nq, real):
    """cholesky and cholesky_solve (NQ x NQ) against numpy. Bounds (Higham, Accuracy and
    Stability, Thm 10.3, 10.4): L L^T = M + dM with |dM| <= g |L| |L^T| componentwise,
    g = gamma_{n+1} = (n+1) u / (1 - (n+1) u), and || |L| |L^T| ||_F <= |L|_F^2 = trace M, so
    |L L^T - M|_F <= 2 g trace M (the factor 2 for forming L L^T in double); the solve is
    backward stable with gamma_{3n+1}, so |x - x_numpy| <= 2 gamma_{3n+1} trace(M) / |M|_2 cond(M) |x|
    to first order (the factor 2 for numpy's own error), and L moves by <= cond(M) |dM| / |M|
    |L|_2 (Sun 1991), against numpy's L likewise with a factor 2."""
    lib = runtime(nq, 12, real)
    u, n = lib.u, nq
    rng = np.random.default_rng(3000 + n)

    def gamma(k):
        return k * u / (1 - k * u)

    for cond in (1.0, 10.0, 1e6 if real == "double" else 1e3):
        for _ in range(5):
            M = lib.real_array(spd(rng, n, cond)).astype(np.float64)
            M = 0.5 * (M + M.T)  # symmetric as rounded (only the lower triangle is read anyway)
            status, L = lib.cholesky(M)
            assert status == OK, f"cond {cond}: status {status}"
            L = L.astype(np.float64)
            trace, norm, kappa = np.trace(M), np.linalg.norm(M, 2), np.linalg.cond(M)
            assert np.linalg.norm(L @ L.T - M) <= 2 * gamma(n + 1) * trace
            backward = 2 * gamma(n + 1) * trace  # |dM|_F
            tol = 2 * kappa * backward / norm * np.linalg.norm(L, 2)
            assert np.linalg.norm(L - np.linalg.cholesky(M)) <= tol
            b = rng.normal(size=n)
            b = lib.real_array(b).astype(np.float64)
            x = lib.cholesky_solve(lib.real_array(L), b).astype(np.float64)
            want = np.linalg.solve(M, b)
            tol = 2 * gamma(3 * n + 1) * trace / norm * kappa * np.linalg.norm(want)
            assert np.linalg.norm(x - want) <= tol


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("nq", SIZES)
def test_cholesky_singular(runtime, nq, real):
    """ERR_SINGULAR iff a pivot is <= PIVOT_RTOL max(diag M): closed forms (a diagonal M, whose
    pivots are its entries, exactly; M = L0 L0^T with L0 integer, unit diagonal but a last 0,
    whose elimination is exact and ends on a pivot of exactly 0; an indefinite M) and, where its
    rounding error is provably below the cutoff, a random positive semidefinite M = A A^T of rank
    n - 1: its last pivot is 0 in exact arithmetic and the computed one is within
    gamma_{n+1} trace(M) (1 + |M11^-1 m12|)^2 of it (the backward error, through the Schur
    complement of the leading block)."""
    lib = runtime(nq, 12, real)
    n, u, rtol = nq, lib.u, numerics(real)["pivot_rtol"]
    rng = np.random.default_rng(4000 + n)
    cases = ((100 * rtol, OK), (rtol / 100, ERR_SINGULAR), (0.0, ERR_SINGULAR), (-1.0, ERR_SINGULAR))
    for ratio, want in cases:
        M = np.diag(np.r_[np.ones(n - 1), ratio]) if n > 1 else np.array([[ratio]])
        if n > 1 or ratio <= 0:  # for n = 1 the scale is the entry itself: only <= 0 is singular
            assert lib.cholesky(M)[0] == want, f"last pivot {ratio}"
    if n == 1:
        assert lib.cholesky(np.array([[1e-30]]))[0] == OK
    L0 = np.tril(rng.integers(-2, 3, (n, n)), -1) + np.diag(np.r_[np.ones(n - 1), 0.0])
    assert lib.cholesky(L0 @ L0.T)[0] == ERR_SINGULAR
    for _ in range(5):
        A = rng.normal(size=(n, n - 1))
        M = lib.real_array(A @ A.T).astype(np.float64)
        M = 0.5 * (M + M.T)
        if n == 1:
            assert lib.cholesky(M)[0] == ERR_SINGULAR  # M = 0
            continue
        coupling = np.linalg.norm(np.linalg.solve(M[:-1, :-1], M[:-1, -1]))
        noise = (n + 1) * u * np.trace(M) * (1 + coupling) ** 2
        if noise < rtol * np.max(np.diag(M)):
            assert lib.cholesky(M)[0] == ERR_SINGULAR, f"rank {n - 1}"


# ---------------------------------------------------------------- Jacobi SVD and pinv


def svd_cases(rng, m, n, real):
    """(label, A): random, graded columns, rank-deficient, with a singular value 100 times above
    or 100 times below the rank cutoff (a clear answer from the cutoff rule), zero."""
    rtol = numerics(real)["rank_rtol"]
    r = min(m, n)
    yield "random", rng.normal(size=(m, n))
    yield "graded columns", rng.normal(size=(m, n)) * np.logspace(0, 4 if real == "float" else 8, n)
    deficient = np.r_[rng.uniform(0.5, 2, r - r // 2), np.zeros(r // 2)]
    yield "rank-deficient", with_singular_values(rng, m, n, deficient)
    yield "kept small sigma", with_singular_values(rng, m, n, np.r_[rng.uniform(0.5, 2, r - 1), 100 * rtol])
    if r > 1:
        yield "cut small sigma", with_singular_values(rng, m, n, np.r_[np.ones(r - 1), rtol / 100])
    yield "zero", np.zeros((m, n))


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("m", SIZES)
def test_jacobi_svd(runtime, m, real):
    """jacobi_svd for every m x n up to 12 x 12 against numpy.linalg.svd. Weyl: a backward
    stable SVD moves each singular value by <= |E|_2 <= C d u |A|_2; U = A V from the same
    rotations, so |A - U V^T|_F <= C d u |A|_F and |V^T V - I|_F <= C d u; the columns of U
    are orthogonal to within C d u of their norms (the stopping test is MAXDIM eps)."""
    lib = runtime(12, 12, real)
    u = lib.u
    rng = np.random.default_rng(5000 + m)
    for n in SIZES:
        d = max(m, n)
        for label, A in svd_cases(rng, m, n, real):
            A = lib.real_array(A).astype(np.float64)
            status, U, V, norm2 = lib.jacobi_svd(A)
            where = f"{label} {m} x {n}"
            assert status == OK, where
            U, V = U.astype(np.float64), V.astype(np.float64)
            sigma = np.sort(np.sqrt(norm2.astype(np.float64)))[::-1]
            want = np.linalg.svd(A, compute_uv=False)
            top = np.linalg.norm(A, 2)
            r = min(m, n)
            assert np.all(np.abs(sigma[:r] - want) <= C * d * u * top), f"{where}: {sigma} vs {want}"
            assert np.all(sigma[r:] <= C * d * u * top), f"{where}: more than min(m, n) nonzero"
            assert np.linalg.norm(A - U @ V.T) <= C * d * u * np.linalg.norm(A), where
            assert np.linalg.norm(V.T @ V - np.eye(n)) <= C * d * u, where
            norms = np.linalg.norm(U, axis=0)
            live = norms > C * d * u * max(top, np.finfo(np.float64).tiny)
            G = U[:, live].T @ U[:, live] / np.outer(norms[live], norms[live])
            assert np.all(np.abs(G - np.eye(live.sum())) <= C * d * u), where


@pytest.mark.parametrize("real", REALS)
@pytest.mark.parametrize("m", SIZES)
def test_pinv(runtime, m, real):
    """pinv for every m x n up to 12 x 12 against numpy.linalg.pinv with the same cutoff
    (sigma > RANK_RTOL sigma_max kept), and its rank; tolerance C d u sigma_1 / sigma_r^2
    (Wedin, as for the projection maps), sigma_r the smallest kept."""
    lib = runtime(12, 12, real)
    u, rtol = lib.u, numerics(real)["rank_rtol"]
    rng = np.random.default_rng(6000 + m)
    for n in SIZES:
        d = max(m, n)
        for label, A in svd_cases(rng, m, n, real):
            A = lib.real_array(A).astype(np.float64)
            s = np.linalg.svd(A, compute_uv=False)
            kept = s[s > rtol * s[0]] if s[0] > 0 else s[:0]
            status, Ap, rank = lib.pinv(A)
            where = f"{label} {m} x {n}"
            assert status == OK and rank == len(kept), f"{where}: status {status}, rank {rank} != {len(kept)}"
            tol = C * d * u * kept[0] / kept[-1] ** 2 if len(kept) else 0.0
            err = np.linalg.norm(Ap.astype(np.float64) - np.linalg.pinv(A, rcond=rtol), 2)
            assert err <= tol, f"{where}: error {err:.3g} > {tol:.3g}"


# ---------------------------------------------------------------- pose error


def random_rotations(rng):
    """Rotations of angles from 0 to just below pi (at pi the rotation vector's sign is free)."""
    axes = rng.normal(size=(40, 3))
    axes /= np.linalg.norm(axes, axis=1)[:, None]
    angles = np.r_[
        0.0,
        1e-9,
        1e-4,
        rng.uniform(0, np.pi, 31),
        np.pi / 2,
        3.0,
        np.pi - 1e-2,
        np.pi - 1e-4,
        np.pi - 1e-6,
        1.0,
    ]
    return [Rotation.from_rotvec(a * x) for a, x in zip(angles, axes)]


def angle_cases(rng):
    """(s, c) pairs, s >= 0, over every range of rotation_angle (pose.c): angles in [0, pi] at
    magnitudes 1e-3..1e3, the unit square of a rotation matrix's half trace and half skew norm,
    ratios s / |c| from 1e-300 to 1e300 (and subnormal s), and t = s / |c| at and beside each
    bound of the reduction (7/16, 11/16, 19/16, 39/16), on both sides of c = 0."""
    n = 100_000
    angle, r = rng.uniform(0, np.pi, n), 10 ** rng.uniform(-3, 3, n)
    s = [np.abs(r * np.sin(angle)), rng.uniform(0, 1, n), 10 ** rng.uniform(-300, 300, n)]
    c = [r * np.cos(angle), rng.uniform(-1, 1, n), rng.choice([-1, 1], n) * 10 ** rng.uniform(-300, 300, n)]
    s.append(np.full(4, 5e-324))
    c.append(np.array([1.0, -1.0, 1e-300, -1e-300]))
    bounds = np.array([7 / 16, 11 / 16, 19 / 16, 39 / 16])
    t = np.concatenate([np.nextafter(bounds, 0), bounds, np.nextafter(bounds, 4)])
    magnitude = 10 ** rng.uniform(-3, 3, (20, 1))
    s.append((t * magnitude).ravel())
    c.append(np.tile([1.0, -1.0], len(t) * 10) * magnitude.repeat(len(t), axis=1).ravel())
    return np.concatenate(s), np.concatenate(c)


def test_rotation_angle_against_libm(runtime):
    """rotation_angle, the double build's own atan2 (fdlibm's), within 2 ulp of libm's atan2
    (Python's math.atan2): fdlibm's atan is within 1 ulp, and the rounding of t = s / |c| adds
    up to 1 ulp where atan(t) lies just below a power of 2 and t above it. c = 0 and non-finite
    s or c go to libm: the same bits."""
    lib = runtime(6, 6, "double")
    s, c = angle_cases(np.random.default_rng(11))
    special_s = np.array([0.0, 0.0, 1.0, 0.0, 2.0, np.inf, np.inf, np.inf, 1.0, np.nan, 1.0])
    special_c = np.array([0.0, 1.0, 0.0, -1.0, -0.0, 1.0, np.inf, -np.inf, np.inf, 1.0, np.nan])
    s, c = np.r_[s, special_s], np.r_[c, special_c]
    got = np.zeros_like(s)
    lib.call("rotation_angle", s, c, got, len(s))
    want = np.array([math.atan2(a, b) for a, b in zip(s, c)])
    regular = len(s) - len(special_s)
    assert np.array_equal(got[regular:], want[regular:], equal_nan=True)
    got, want, s, c = got[:regular], want[:regular], s[:regular], c[:regular]
    ulps = np.abs(got - want) / np.spacing(np.abs(want))
    worst = int(np.argmax(ulps))
    assert ulps[worst] <= 2, f"atan2({s[worst]!r}, {c[worst]!r}): {got[worst]!r}, libm {want[worst]!r}"


@pytest.mark.parametrize("real", REALS)
def test_rotation_log_and_pose_error(runtime, real):
    """rotation_log against scipy's as_rotvec, and pose_error_of (NT = 6, every row of the twist)
    against its definition [p_des - p; log(R_des R^T)]. The logarithm is well conditioned on
    [0, pi) (axis from the skew part below 90 degrees, from the symmetric part, an eigenvector
    of gap 1 - cos >= 1, above): tol C u pi for rotation_log; in pose_error_of, C u 2 pi for the
    rotation rows (R_des R^T adds its own rounding) and C u 3 for the position rows (entries
    of |p| <= 1, a difference of two)."""
    lib = runtime(6, 6, real)
    rng = np.random.default_rng(7)
    tol = C * lib.u * np.pi
    for rotation in random_rotations(rng):
        R = lib.real_array(rotation.as_matrix()).astype(np.float64)
        want = Rotation.from_matrix(R).as_rotvec()
        assert np.linalg.norm(lib.rotation_log(R) - want) <= tol, f"angle {np.linalg.norm(want)}"
    for _ in range(20):
        T, T_des = np.eye(4), np.eye(4)
        T[:3, :3], T_des[:3, :3] = Rotation.random(2, random_state=rng.integers(1 << 30)).as_matrix()
        T[:3, 3], T_des[:3, 3] = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        T, T_des = lib.real_array(T), lib.real_array(T_des)
        xe = np.zeros(6, lib.dtype)
        lib.call("pose_error", T, T_des, xe)
        T, T_des = T.astype(np.float64), T_des.astype(np.float64)
        rotation = T_des[:3, :3] @ T[:3, :3].T
        if np.linalg.norm(Rotation.from_matrix(rotation).as_rotvec()) > np.pi - 1e-3:
            continue  # the sign of the rotation vector is free at pi
        want = np.r_[T_des[:3, 3] - T[:3, 3], Rotation.from_matrix(rotation).as_rotvec()]
        assert np.all(np.abs(xe - want) <= C * lib.u * np.r_[np.full(3, 3.0), np.full(3, 2 * np.pi)])
