/*
 * linalg.c -- finiteness tests and small dense products (row-major).
 */
#include "runtime.h"

/* x - x is 0 for a finite x and NaN for an infinite or NaN one, so the sum is 0 iff every x[i] is
   finite, with no branch per element (cheaper than a test per element on the real-time path).
   Added into sum[0] (the even entries) and sum[1] (the odd ones): GCC makes them one two-lane
   vector sum (one subtraction and one addition per pair of entries), which it may not do with
   one sum, a chain it must not reorder. A caller testing several arrays adds them all into one
   sum: each array's own zero start and final reduction would cost more than its entries at the
   small sizes. */
static ALWAYS_INLINE void add_nonfinite(real sum[2], const real *x, int n)
{
  int i = 0;
  for (; i + 1 < n; i += 2) {
    sum[0] += x[i] - x[i];
    sum[1] += x[i + 1] - x[i + 1];
  }
  if (i < n) sum[0] += x[i] - x[i];
}

static int all_finite(const real *x, int n)
{
  real sum[2] = { 0, 0 };
  add_nonfinite(sum, x, n);
  return sum[0] + sum[1] == 0;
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
