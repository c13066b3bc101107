/*
 * cholesky.c -- Cholesky factorization and solve of the joint-space inertia (NQ x NQ).
 */
#include "runtime.h"

/* Cholesky factor M = L L^T in place (L in the lower triangle) of a symmetric positive
   definite M; ERR_SINGULAR if a pivot is <= PIVOT_RTOL * max(diag M). */
static int cholesky(real *M)
{
  real largest = 0;
  for (int i = 0; i < NQ; ++i)
    if (M[i * NQ + i] > largest) largest = M[i * NQ + i];
  for (int j = 0; j < NQ; ++j) {
    real pivot = M[j * NQ + j];
    for (int k = 0; k < j; ++k) pivot -= M[j * NQ + k] * M[j * NQ + k];
    if (!(pivot > HG_PIVOT_RTOL * largest)) return HG_ERR_SINGULAR;
    M[j * NQ + j] = hg_sqrt(pivot);
    for (int i = j + 1; i < NQ; ++i) {
      real sum = M[i * NQ + j];
      for (int k = 0; k < j; ++k) sum -= M[i * NQ + k] * M[j * NQ + k];
      M[i * NQ + j] = sum / M[j * NQ + j];
    }
  }
  return HG_OK;
}

/* x = M^-1 b from the Cholesky factor L of M (x may alias b). */
static void cholesky_solve(const real *L, const real *b, real *x)
{
  for (int i = 0; i < NQ; ++i) { /* L y = b */
    real sum = b[i];
    for (int k = 0; k < i; ++k) sum -= L[i * NQ + k] * x[k];
    x[i] = sum / L[i * NQ + i];
  }
  for (int i = NQ - 1; i >= 0; --i) { /* L^T x = y */
    real sum = x[i];
    for (int k = i + 1; k < NQ; ++k) sum -= L[k * NQ + i] * x[k];
    x[i] = sum / L[i * NQ + i];
  }
}
