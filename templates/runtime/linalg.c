/*
 * linalg.c -- finiteness tests and small dense products (row-major).
 */
#include "runtime.h"

/* x - x is 0 for a finite x and NaN for an infinite or NaN one, so the sum is 0 iff every x[i] is
   finite, with no branch per element (cheaper than a test per element on the real-time path).
   0 if every x[i] is finite, else NaN. */
static real nonfinite_part(const real *x, int n)
{
  real sum = 0;
  for (int i = 0; i < n; ++i) sum += x[i] - x[i];
  return sum;
}

static int all_finite(const real *x, int n)
{
  return nonfinite_part(x, n) == 0;
}

static void zero(real *x, int n)
{
  for (int i = 0; i < n; ++i) x[i] = 0;
}

/* C (n x p) = A (n x m) * B (m x p). */
static void matmul(const real *A, const real *B, real *C, int n, int m, int p)
{
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < p; ++j) {
      real sum = 0;
      for (int k = 0; k < m; ++k) sum += A[i * m + k] * B[k * p + j];
      C[i * p + j] = sum;
    }
}

/* y (n) = A (n x m) * x (m). */
static void matvec(const real *A, const real *x, real *y, int n, int m)
{
  matmul(A, x, y, n, m, 1);
}
