/*
 * svd.c -- one-sided Jacobi SVD and the pseudoinverse with the rank cutoff.
 */
#include "runtime.h"

/*
 * One-sided (Hestenes) Jacobi SVD of A (m x n): plane rotations V (n x n) make the
 * columns u_k of U = A V (m x n) orthogonal, so A = sum_k u_k v_k^T and the singular
 * values are |u_k| (norm2[k] = |u_k|^2). A pair of columns counts as orthogonal once
 * |u_p . u_r| <= MAXDIM eps |u_p| |u_r|; a column of norm <= eps |A|_F is not rotated
 * (it is rounding noise, and rotating noise never converges). At most "sweeps" sweeps, so
 * the run time is bounded: HG_ERR_NO_CONVERGENCE if the last one still rotated.
 */
static ALWAYS_INLINE int jacobi_sweeps(const real *A, int m, int n, real *U, real *V, real *norm2, int sweeps)
{
  real size = 0; /* Frobenius norm of A */
  int converged = 0;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) {
      U[i * n + j] = A[i * n + j];
      size += A[i * n + j] * A[i * n + j];
    }
  size = hg_sqrt(size);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) V[i * n + j] = (real)(i == j);
  for (int sweep = 0; sweep < sweeps && !converged; ++sweep) {
    converged = 1;
    for (int p = 0; p < n - 1; ++p)
      for (int r = p + 1; r < n; ++r) {
        real alpha = 0, beta = 0, gamma = 0;
        for (int i = 0; i < m; ++i) {
          alpha += U[i * n + p] * U[i * n + p];
          beta += U[i * n + r] * U[i * n + r];
          gamma += U[i * n + p] * U[i * n + r];
        }
        real norm_p = hg_sqrt(alpha), norm_r = hg_sqrt(beta);
        if (norm_p <= EPS * size || norm_r <= EPS * size ||
            hg_fabs(gamma) <= (real)MAXDIM * EPS * norm_p * norm_r)
          continue;
        converged = 0;
        /* tan of the rotation angle: the smaller root of t^2 + 2 zeta t - 1 = 0. sqrt(1 +
           zeta^2), not hypot (a libm call, ~70 instructions on a Cortex-M4F): the pair is
           rotated only if both norms are > EPS |A|_F and |gamma| > MAXDIM EPS norm_p norm_r,
           so |zeta| <= (norm ratio <= 1 / EPS) / (2 MAXDIM EPS) <= 1 / (2 EPS^2), and zeta^2
           <= 1 / (4 EPS^4) (1e27 in float, 1e62 in double) cannot overflow. */
        real zeta = (beta - alpha) / (2 * gamma);
        real t = (zeta >= 0 ? 1 : -1) / (hg_fabs(zeta) + hg_sqrt(1 + zeta * zeta));
        real c = 1 / hg_sqrt(1 + t * t), s = c * t;
        for (int i = 0; i < m; ++i) {
          real x = U[i * n + p], y = U[i * n + r];
          U[i * n + p] = c * x - s * y;
          U[i * n + r] = s * x + c * y;
        }
        for (int i = 0; i < n; ++i) {
          real x = V[i * n + p], y = V[i * n + r];
          V[i * n + p] = c * x - s * y;
          V[i * n + r] = s * x + c * y;
        }
      }
  }
  for (int k = 0; k < n; ++k) {
    norm2[k] = 0;
    for (int i = 0; i < m; ++i) norm2[k] += U[i * n + k] * U[i * n + k];
  }
  return converged ? HG_OK : HG_ERR_NO_CONVERGENCE;
}

/* jacobi_sweeps with at most SVD_MAX_SWEEPS sweeps. */
static int jacobi_svd(const real *A, int m, int n, real *U, real *V, real *norm2)
{
  return jacobi_sweeps(A, m, n, U, V, norm2, HG_SVD_MAX_SWEEPS);
}

/* Does singular value k survive the rank cutoff (sigma_k > RANK_RTOL sigma_max)? */
static int kept(const real *norm2, int n, int k)
{
  real largest = 0;
  for (int i = 0; i < n; ++i)
    if (norm2[i] > largest) largest = norm2[i];
  return hg_sqrt(norm2[k]) > HG_RANK_RTOL * hg_sqrt(largest);
}

/*
 * Moore-Penrose pseudoinverse Ap (n x m) of A (m x n). The Jacobi SVD runs on whichever of
 * A and A^T has fewer columns (fewer column pairs per sweep; the zero rows of S J become zero
 * columns that are never rotated). For B = A (m >= n): A^+ = sum over kept k of
 * v_k u_k^T / |u_k|^2; for B = A^T: A^+ = (B^+)^T = sum of u_k v_k^T / |u_k|^2.
 */
static int pinv(const real *A, int m, int n, real *Ap, int *rank)
{
  real U[MAXDIM * MAXDIM], V[MAXDIM * MAXDIM], norm2[MAXDIM]; /* U: B, then its SVD in place */
  const int transposed = m < n, rows = transposed ? n : m, cols = transposed ? m : n;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) U[transposed ? j * m + i : i * n + j] = A[i * n + j];
  int status = jacobi_svd(U, rows, cols, U, V, norm2);
  zero(Ap, n * m);
  *rank = 0;
  if (status != HG_OK) return status;
  for (int k = 0; k < cols; ++k) {
    if (!kept(norm2, cols, k)) continue;
    ++*rank;
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < m; ++i)
        Ap[j * m + i] +=
            (transposed ? U[j * cols + k] * V[i * cols + k] : V[j * cols + k] * U[i * cols + k]) / norm2[k];
  }
  return HG_OK;
}
