/*
 * contact.c -- the closed loop in contact with a linear spring environment, and its public
 * functions.
 */
#include "runtime.h"

/* The largest |x_i|, 1 if x is zero: the scale each block of contact_basis's Z is divided by. */
static real max_abs_or_one(const real *x, int n)
{
  real largest = 0;
  for (int i = 0; i < n; ++i)
    if (hg_fabs(x[i]) > largest) largest = hg_fabs(x[i]);
  return largest > 0 ? largest : 1;
}

/* A = the contact closed loop's state matrix (request checked, L = chol(M)): closed_loop's K
   plus the contact stiffness Kc, and D. Kc is computed in A's lower half, free until the end. */
static NOINLINE int contact_loop_matrix(const real *q, const selection *sel, const real *kp, const real *kv,
                                        const real *kf, const real *Ke, int formulation, const real *L,
                                        real *A)
{
  real P[NQ * NT];
  real *const K = A, *const D = A + NQ * NQ, *const Kc = A + 2 * NQ * NQ;
  zero(A, NS * NS);
  int status = selected_projection(q, sel, formulation, P);
  if (status != HG_OK) return status;
  HG_KERNEL(closed_loop)(q, P, kp, kv, K, D);
  HG_KERNEL(contact_stiffness)(q, sel->S, kf, Ke, Kc);
  for (int i = 0; i < NQ * NQ; ++i) K[i] += Kc[i];
  state_matrix_in_place(L, A);
  return HG_OK;
}

/*
 * Orthonormal basis V (columns keep[0..r-1] of V, NQ x NQ) of the row space of
 * Z = [T / max|T|; Ke J / max|Ke J|] ((NQ + NT) x NQ), by the Jacobi SVD with the rank cutoff;
 * returns r, or a negative status. Scaling each block to 1 keeps a stiff spring from pushing
 * T's directions under the cutoff.
 */
static NOINLINE int contact_basis(const real *q, const real *T, const real *Ke, real *V, int *keep)
{
  real Z[(NQ + NT) * NQ], norm2[NQ], column[NT];
  real *const KeJ = Z + NQ * NQ;
  const real t_scale = max_abs_or_one(T, NQ * NQ);
  for (int i = 0; i < NQ * NQ; ++i) Z[i] = T[i] / t_scale;
  HG_KERNEL(jacobian)(q, KeJ); /* J, then Ke J column by column */
  for (int j = 0; j < NQ; ++j) {
    for (int i = 0; i < NT; ++i) {
      column[i] = 0;
      for (int k = 0; k < NT; ++k) column[i] += Ke[i * NT + k] * KeJ[k * NQ + j];
    }
    for (int i = 0; i < NT; ++i) KeJ[i * NQ + j] = column[i];
  }
  const real k_scale = max_abs_or_one(KeJ, NT * NQ);
  for (int i = 0; i < NT * NQ; ++i) KeJ[i] /= k_scale;
  int status = jacobi_svd(Z, NQ + NT, NQ, Z, V, norm2);
  if (status != HG_OK) return status;
  int r = 0;
  for (int k = 0; k < NQ; ++k)
    if (kept(norm2, NQ, k)) keep[r++] = k;
  return r;
}

/* X (NQ x NQ) -> V^T M^-1 X V (r x r, row stride NQ) in place, V the kept columns of the basis,
   L = chol(M): X V row by row, M^-1 column by column, V^T column by column (each step reads
   only what it overwrites). */
static void project_in_place(real *X, const real *V, const int *keep, int r, const real *L)
{
  real x[NQ];
  for (int i = 0; i < NQ; ++i) {
    for (int a = 0; a < r; ++a) {
      x[a] = 0;
      for (int j = 0; j < NQ; ++j) x[a] += X[i * NQ + j] * V[j * NQ + keep[a]];
    }
    for (int a = 0; a < r; ++a) X[i * NQ + a] = x[a];
  }
  for (int a = 0; a < r; ++a) {
    for (int i = 0; i < NQ; ++i) x[i] = X[i * NQ + a];
    cholesky_solve(L, x, x);
    for (int c = 0; c < r; ++c) {
      real dot = 0;
      for (int i = 0; i < NQ; ++i) dot += V[i * NQ + keep[c]] * x[i];
      X[c * NQ + a] = dot;
    }
  }
}

/*
 * The closed loop in contact has K = -Kp T + Kc (Kc = -J^T W Ke J, W = I + (I - S) diag(kf))
 * and D = -Kv T, both zero on the null space of Z = [T; Ke J]. With V an orthonormal basis of
 * Z's row space (rank r), K = K V V^T and D = D V V^T, so det(s^2 I - s M^-1 D - M^-1 K) =
 * s^(2(NQ - r)) det(s^2 I - s Dr - Kr), Kr = V^T M^-1 K V, Dr = V^T M^-1 D V: the 2(NQ - r)
 * structural zeros are exact, the rest are the eigenvalues of [[0, I], [Kr, Dr]] (for Ke = 0,
 * poles()'s reduced system in another basis). Returns r (or a negative status); T is replaced
 * by Dr and L by Kr (r x r, row stride NQ). Its callers keep no big buffer above the kernels'
 * frames: the reduced system is formed by the caller of this function, after it returned.
 */
static NOINLINE int contact_reduced_blocks(const real *q, const selection *sel, const real *kp,
                                           const real *kv, const real *kf, const real *Ke, real *T, real *L)
{
  real V[NQ * NQ], K[NQ * NQ];
  int keep[NQ];
  const int r = contact_basis(q, T, Ke, V, keep);
  if (r < 0) return r;
  HG_KERNEL(contact_stiffness)(q, sel->S, kf, Ke, K);
  for (int i = 0; i < NQ; ++i)
    for (int j = 0; j < NQ; ++j) {
      K[i * NQ + j] -= kp[i] * T[i * NQ + j];
      T[i * NQ + j] *= -kv[i];
    }
  project_in_place(K, V, keep, r, L);
  project_in_place(T, V, keep, r, L);
  for (int i = 0; i < NQ * NQ; ++i) L[i] = K[i];
  return r;
}

/* Eigenvalues of [[0, I], [Kr, Dr]] (2r x 2r; Kr, Dr r x r with row stride NQ) into re, im;
   n_structural = NS - 2r and margin as in poles(). */
static NOINLINE int reduced_system_poles(const real *Kr, const real *Dr, int r, real *re, real *im,
                                         int *n_structural, real *margin)
{
  real Ar[NS * NS];
  const int n = 2 * r;
  zero(Ar, n * n);
  for (int c = 0; c < r; ++c) {
    Ar[c * n + r + c] = 1;
    for (int a = 0; a < r; ++a) {
      Ar[(r + c) * n + a] = Kr[c * NQ + a];
      Ar[(r + c) * n + r + a] = Dr[c * NQ + a];
    }
  }
  int status = eigenvalues_of_order(Ar, n, re, im);
  if (status != HG_OK) return status;
  *n_structural = NS - n;
  for (int k = 0; k < n; ++k)
    if (k == 0 || re[k] > *margin) *margin = re[k];
  return HG_OK;
}

int HG_API(closed_loop_contact)(const real q[NQ], const real S[NT * NT], const real kp[NQ], const real kv[NQ],
                                const real kf[NT], const real Ke[NT * NT], int formulation, real A[NS * NS])
{
  if (!q || !S || !kp || !kv || !kf || !Ke || !A) return HG_ERR_NULL;
  zero(A, NS * NS);
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT) || !all_finite(kp, NQ) || !all_finite(kv, NQ) ||
      !all_finite(kf, NT) || !all_finite(Ke, NT * NT))
    return HG_ERR_NONFINITE;
  real L[NQ * NQ];
  selection sel;
  int status = check_request(S, formulation, &sel);
  if (status == HG_OK) status = inertia_factor(q, L);
  if (status == HG_OK) status = contact_loop_matrix(q, &sel, kp, kv, kf, Ke, formulation, L, A);
  return finish(status, A, NS * NS);
}

int HG_API(poles_contact)(const real q[NQ], const real S[NT * NT], const real kp[NQ], const real kv[NQ],
                          const real kf[NT], const real Ke[NT * NT], int formulation, real re[NS],
                          real im[NS], int *n_structural, real *margin)
{
  if (!q || !S || !kp || !kv || !kf || !Ke || !re || !im || !n_structural || !margin) return HG_ERR_NULL;
  zero(re, NS);
  zero(im, NS);
  *n_structural = 0;
  *margin = 0;
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT) || !all_finite(kp, NQ) || !all_finite(kv, NQ) ||
      !all_finite(kf, NT) || !all_finite(Ke, NT * NT))
    return HG_ERR_NONFINITE;
  real L[NQ * NQ], T[NQ * NQ];
  selection sel;
  int status = check_request(S, formulation, &sel);
  if (status == HG_OK) status = inertia_factor(q, L);
  if (status == HG_OK) status = selected_map(q, &sel, formulation, T);
  const int r = status == HG_OK ? contact_reduced_blocks(q, &sel, kp, kv, kf, Ke, T, L) : status;
  status = r < 0 ? r : reduced_system_poles(L, T, r, re, im, n_structural, margin);
  if (status == HG_OK && (!all_finite(re, NS) || !all_finite(im, NS) || !isfinite(*margin)))
    status = HG_ERR_NONFINITE;
  if (status != HG_OK) {
    zero(re, NS);
    zero(im, NS);
    *n_structural = 0;
    *margin = 0;
  }
  return status;
}
