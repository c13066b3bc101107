"""P_eigvals, the project's own eigenvalue routine, against LAPACK (numpy) and closed forms.

Tolerance per eigenvalue: both routines are backward stable, so each computed eigenvalue
is exact for A + E with |E| ~ n eps |A|_F, and moves by at most about kappa_i |E|, with
kappa_i = |x_i| |y_i| / |y_i^H x_i| its condition number (x_i, y_i right and left
eigenvectors). We allow 100 n eps |A|_F kappa_i (computed from numpy's eigenvectors of the
unbalanced matrix, which over- rather than under-estimates the error of a balanced solver).
Defective eigenvalues (Jordan blocks of size k) have kappa = inf; there the error is
(eps |A|)^(1/k) and the tolerance is 10 times that.
"""

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from conftest import BUNDLED, sample_q

EPS = np.finfo(float).eps


def pairing(got, want):
    """Indices into ``want`` pairing it optimally with ``got`` (as multisets)."""
    rows, cols = linear_sum_assignment(np.abs(got[:, None] - want[None, :]))
    order = np.empty(len(got), dtype=int)
    order[rows] = cols
    return order


def match(got, want):
    return want[pairing(got, want)]


def condition_numbers(A):
    w, X = np.linalg.eig(A)
    Y = np.linalg.inv(X)
    return w, np.linalg.norm(X, axis=0) * np.linalg.norm(Y, axis=1)


def eig_c(lib, A):
    re, im = lib.eigvals(A)
    for k in range(len(re)):  # complex pairs: conjugate, adjacent, +imag first
        if im[k] > 0:
            assert re[k + 1] == re[k] and im[k + 1] == -im[k]
        if im[k] < 0:
            assert k > 0 and im[k - 1] == -im[k]
    return re + 1j * im


def check_against_numpy(lib, A):
    got = eig_c(lib, A)
    want, kappa = condition_numbers(A)
    order = pairing(got, want)
    tol = 100 * len(A) * EPS * np.linalg.norm(A) * kappa[order]
    err = np.abs(got - want[order])
    assert np.all(err <= tol), f"errors {err} > {tol}\n{A}"


@pytest.mark.parametrize("name", BUNDLED)
def test_random_matrices(compiled, name):
    arm, lib = compiled(name)
    n = 2 * arm.nq
    rng = np.random.default_rng(42)
    for _ in range(10_000):
        scale = 10.0 ** rng.uniform(-3, 3)
        check_against_numpy(lib, scale * rng.normal(size=(n, n)))


@pytest.mark.parametrize("name", BUNDLED)
def test_closed_loop_matrices(compiled, name):
    arm, lib = compiled(name)
    rng = np.random.default_rng(8)
    for _ in range(300):
        q = sample_q(arm, rng)
        S = np.diag(rng.integers(0, 2, arm.nt).astype(float))
        S[0, 0] = 1.0  # at least one position-controlled row, so the matrix is not trivial
        kp, kv = rng.uniform(10, 1000, arm.nq), rng.uniform(1, 100, arm.nq)
        A = lib.closed_loop(q, S, kp, kv, "min_norm")
        got = eig_c(lib, A)
        # The structural zeros form 2x2 Jordan blocks: error up to ~sqrt(eps |A|).
        want = match(got, np.linalg.eigvals(A).astype(complex))
        tol = 10 * np.sqrt(EPS * np.linalg.norm(A)) * max(1.0, np.linalg.norm(A)) ** 0.5
        assert np.all(np.abs(got - want) <= tol)


def hard_cases(n, rng):
    """(name, matrix, exact eigenvalues or None for numpy, Jordan block size)."""
    yield "zero", np.zeros((n, n)), np.zeros(n), 1
    yield "identity", np.eye(n), np.ones(n), 1
    d = rng.normal(size=n)
    yield "upper triangular", np.triu(rng.normal(size=(n, n)), 1) + np.diag(d), d, 1
    yield "lower triangular", np.tril(rng.normal(size=(n, n)), -1) + np.diag(d), d, 1
    yield "hessenberg", np.triu(rng.normal(size=(n, n)), -1), None, 1
    jordan = 2.0 * np.eye(n) + np.diag(np.ones(n - 1), 1)
    yield "one Jordan block", jordan, 2.0 * np.ones(n), n
    pair = np.kron(np.eye(n // 2), np.array([[0.0, 1.0], [0.0, 0.0]]))
    yield "2x2 Jordan blocks", pair, np.zeros(n), 2
    roots = np.arange(1, n + 1, dtype=float)
    companion = np.diag(np.ones(n - 1), -1)
    companion[:, -1] = -np.poly(roots)[1:][::-1]
    yield "companion of (x-1)...(x-n)", companion, roots, 1
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    clustered = Q @ np.diag(1.0 + 1e-9 * np.arange(n)) @ Q.T
    yield "clustered", clustered, None, 1
    graded = (
        rng.normal(size=(n, n)) * np.logspace(0, -2 * (n - 1), n)[:, None] * np.logspace(0, 1.5 * (n - 1), n)
    )
    yield "graded", graded, None, 1
    rotation = np.zeros((n, n))
    for k in range(0, n, 2):
        rotation[k : k + 2, k : k + 2] = [[0.0, -(k + 1.0)], [k + 1.0, 0.0]]
    yield (
        "pure imaginary pairs",
        rotation,
        np.concatenate([[1j * (k + 1), -1j * (k + 1)] for k in range(0, n, 2)]),
        1,
    )
    yield "cyclic permutation", np.roll(np.eye(n), 1, axis=0), np.exp(2j * np.pi * np.arange(n) / n), 1


@pytest.mark.parametrize("name", BUNDLED)
def test_hard_cases(compiled, name):
    arm, lib = compiled(name)
    n = 2 * arm.nq
    for label, A, exact, block in hard_cases(n, np.random.default_rng(3)):
        got = eig_c(lib, A)
        if exact is None:
            check_against_numpy(lib, A)
            continue
        want = match(got, np.asarray(exact, dtype=complex))
        if block > 1:
            tol = 10 * (EPS * max(1.0, np.linalg.norm(A))) ** (1.0 / block)
        else:
            _, kappa = condition_numbers(A) if np.all(np.isfinite(A)) else (None, None)
            tol = 100 * n * EPS * max(1.0, np.linalg.norm(A)) * np.max(kappa)
        assert np.all(np.abs(got - want) <= tol), f"{label}: {got} vs {want}, tol {tol}"


def test_nonfinite_input_is_refused(compiled):
    from hybridgen import HybridgenError

    arm, lib = compiled("an_hollerbach_2r")
    A = np.eye(4)
    A[1, 2] = np.inf
    with pytest.raises(HybridgenError, match="ERR_NONFINITE"):
        lib.eigvals(A)
