/*
 * closed_loop.c -- the request checks, the maps at a configuration, and the closed loop of
 * eq. 19: its state matrix, its poles by structure, and the bounds of eq. 13.
 */
#include "runtime.h"

/* The request is valid: a known formulation and a symmetric idempotent S (into sel). */
static int check_request(const real *S, int formulation, selection *sel)
{
  if ((unsigned)formulation >= (unsigned)HG_FORMULATIONS) return HG_ERR_BAD_FORMULATION;
  return check_selection(S, sel);
}

/* check_request for an S already read into sel (read_selection), where the caller tests S's
   finiteness only if it is not 0/1 diagonal (hybrid_step). */
static int check_read_request(int formulation, const selection *sel)
{
  if ((unsigned)formulation >= (unsigned)HG_FORMULATIONS) return HG_ERR_BAD_FORMULATION;
  return check_read_selection(sel);
}

/* P (NQ x NT): xe -> theta_es of the formulation, at q (request checked). */
static int selected_projection(const real *q, const selection *sel, int formulation, real *P)
{
  real J[NT * NQ];
  HG_KERNEL(jacobian)(q, J);
  return projection_map(J, sel, formulation, P);
}

/* T = P J (NQ x NQ): theta_e -> theta_es, eq. 17 (ORIGINAL), eq. 14 (MIN_NORM) or
   B^T (B B^T + lambda^2 I)^-1 B (DAMPED) (request checked). */
static NOINLINE int selected_map(const real *q, const selection *sel, int formulation, real *T)
{
  real J[NT * NQ];
  HG_KERNEL(jacobian)(q, J);
  return apply_map(J, sel, formulation, J, NQ, T);
}

/* M(q) factored in place as L L^T (ERR_SINGULAR if it is not positive definite). */
static NOINLINE int inertia_factor(const real *q, real *L)
{
  HG_KERNEL(inertia)(q, L);
  return cholesky(L);
}

/* A = [[0, I], [M^-1 K, M^-1 D]] from K and D held in A's top NQ rows (K the first NQ^2
   entries, D the next); L = chol(M). */
static void state_matrix_in_place(const real *L, real *A)
{
  real x[NQ];
  const real *const K = A, *const D = A + NQ * NQ;
  for (int j = 0; j < NQ; ++j) {
    for (int i = 0; i < NQ; ++i) x[i] = K[i * NQ + j];
    cholesky_solve(L, x, x);
    for (int i = 0; i < NQ; ++i) A[(NQ + i) * NS + j] = x[i];
    for (int i = 0; i < NQ; ++i) x[i] = D[i * NQ + j];
    cholesky_solve(L, x, x);
    for (int i = 0; i < NQ; ++i) A[(NQ + i) * NS + NQ + j] = x[i];
  }
  zero(A, NQ * NS);
  for (int i = 0; i < NQ; ++i) A[i * NS + NQ + i] = 1;
}

/* A = [[0, I], [M^-1 K, M^-1 D]], K and D from the CasADi closed-loop kernel; L = chol(M). */
static NOINLINE int closed_loop_matrix(const real *q, const selection *sel, const real *kp, const real *kv,
                                       int formulation, const real *L, real *A)
{
  real P[NQ * NT];
  real *const K = A, *const D = A + NQ * NQ; /* A's top NQ rows hold K and D until the end */
  zero(A, NS * NS);
  int status = selected_projection(q, sel, formulation, P);
  if (status != HG_OK) return status;
  HG_KERNEL(closed_loop)(q, P, kp, kv, K, D);
  state_matrix_in_place(L, A);
  return HG_OK;
}

/*
 * Closed-loop poles from the structure of eq. 19. With T = B C (B = the kept u_k of T's
 * SVD, C = the v_k^T, rank r), det(s^2 I + s M^-1 Kv T + M^-1 Kp T) =
 * s^(2(NQ - r)) det(s^2 I + s C M^-1 Kv B + C M^-1 Kp B): the 2(NQ - r) structural
 * zeros are exact, the rest are the eigenvalues of the 2r x 2r reduced system.
 * T is destroyed; L = chol(M).
 */
static NOINLINE int closed_loop_poles(real *T, const real *L, const real *kp, const real *kv, real *re,
                                      real *im, int *n_structural, real *margin)
{
  /* T is overwritten by U of its SVD; r <= min(NQ, NT), so the reduced system fits Ar. */
  real V[NQ * NQ], norm2[NQ], Ar[4 * MINDIM * MINDIM], x[NQ];
  real *const U = T;
  int keep[NQ], r = 0;
  int status = jacobi_svd(T, NQ, NQ, U, V, norm2);
  if (status != HG_OK) return status;
  for (int k = 0; k < NQ; ++k)
    if (kept(norm2, NQ, k)) keep[r++] = k;
  const int n = 2 * r;
  zero(Ar, 4 * MINDIM * MINDIM);
  for (int c = 0; c < r; ++c) Ar[c * n + r + c] = 1;
  for (int a = 0; a < r; ++a)
    for (int half = 0; half < 2; ++half) { /* half 0: -C M^-1 Kp B, half 1: -C M^-1 Kv B */
      const real *gain = half == 0 ? kp : kv;
      for (int i = 0; i < NQ; ++i) x[i] = gain[i] * U[i * NQ + keep[a]];
      cholesky_solve(L, x, x);
      for (int c = 0; c < r; ++c) {
        real dot = 0;
        for (int i = 0; i < NQ; ++i) dot += V[i * NQ + keep[c]] * x[i];
        Ar[(r + c) * n + half * r + a] = -dot;
      }
    }
  status = eigenvalues_of_order(Ar, n, re, im);
  if (status != HG_OK) return status;
  *n_structural = NS - n;
  for (int k = 0; k < n; ++k)
    if (k == 0 || re[k] > *margin) *margin = re[k];
  return HG_OK;
}

/* Extreme eigenvalues of (T + T^T)/2: eq. 13 holds for every theta_e iff lo >= 0, hi <= 1. */
static int condition_bounds(const real *q, const selection *sel, int formulation, real *lo, real *hi)
{
  real T[NQ * NQ], H[NQ * NQ], re[NQ], im[NQ];
  *lo = *hi = 0;
  int status = selected_map(q, sel, formulation, T);
  if (status != HG_OK) return status;
  for (int i = 0; i < NQ; ++i)
    for (int j = 0; j < NQ; ++j) H[i * NQ + j] = (real)0.5 * (T[i * NQ + j] + T[j * NQ + i]);
  /* H is symmetric, so its eigenvalues are real and well conditioned: the imaginary parts
     the general routine returns are rounding noise and are dropped. */
  status = eigenvalues_of_order(H, NQ, re, im);
  if (status != HG_OK) return status;
  *lo = *hi = re[0];
  for (int k = 1; k < NQ; ++k) {
    if (re[k] < *lo) *lo = re[k];
    if (re[k] > *hi) *hi = re[k];
  }
  return HG_OK;
}

/* Common exit: a result that overflowed is reported, never returned. */
static int finish(int status, real *out, int n)
{
  if (status == HG_OK && !all_finite(out, n)) status = HG_ERR_NONFINITE;
  if (status != HG_OK) zero(out, n);
  return status;
}
