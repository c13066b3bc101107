/*
 * zoh.c -- the exact zero-order-hold discretization of the reduced plant d2a/dt2 = -K a + v
 * (K r x r, any real matrix: M^-1 makes it non-symmetric, gravity can make it indefinite):
 *   [[Phi, Gamma], [0, I]] = expm([[0, I, 0], [-K, 0, I], [0, 0, 0]] T).
 * Analysis code (the sampled-data poles), not real-time.
 *
 * Every power of that 3r x 3r matrix is a block matrix of powers of the r x r matrix
 * X = -K T^2, so the exponential is three power series in X (Higham 2008, "Functions of
 * Matrices", ch. 12, for the cosine and sine of a matrix):
 *   Phi = [[C, T S], [X S / T, C]],  Gamma = [[T^2 D], [T S]],
 *   C = sum_j X^j / (2j)!,  S = sum_j X^j / (2j+1)!,  D = sum_j X^j / (2j+2)!
 * (for a scalar X = -w^2 T^2: cos wT, sin(wT) / (wT), (1 - cos wT) / (wT)^2). Scaling and
 * squaring, as for the exponential itself (Higham 2005): X is balanced by powers of 2 (exact,
 * and f(D^-1 X D) = D^-1 f(X) D), divided by 4^s so that |X|_1 <= THETA (the period halved s
 * times), the series summed to the degree J at which their remainder is under the unit
 * roundoff, then [Phi, Gamma] squared s times as the block matrix it is: Phi' = Phi Phi,
 * Gamma' = Phi Gamma + Gamma. (Recurrences in C, S, D alone, using that functions of one
 * matrix commute, would need fewer products, but rounding breaks the commutation and X's
 * norm then carries the error of a fast mode into the slow ones: 1e-10 against 1e-13 measured
 * with modes of 0.02 and 165 rad per period.) The series are products of order r where the
 * dense Pade exponential of the 3r x 3r matrix, which this replaced, took a third of the
 * sampled poles' instructions; at 1 kHz no squaring is needed.
 *
 * THETA = 4 keeps the series free of cancellation (their terms are at most 4^j / (2j)! <= 1)
 * with few squarings. The remainder of C, the largest of the three, after the term of degree J
 * is at most R_J = |X|^(J+1) / (2J+2)! / (1 - |X| / ((2J+3)(2J+4))); the series stop at the
 * first J with R_J <= u, at most ZOH_DEGREE, where R_J <= 4^(J+1) / (2J+2)! / 0.97 is under u
 * for any |X|_1 <= THETA: 2.8e-17 for J = 11 (double, u = 1.1e-16), 3.2e-9 for J = 7 (float,
 * u = 6.0e-8). At 1 kHz |X|_1 is often ~0.1, where J = 6 suffices.
 */
#include "runtime.h"

enum { ZOH_MAX_SCALINGS = 64 };
static const real ZOH_THETA = 4;
#if HG_SINGLE
enum { ZOH_DEGREE = 7 };
#else
enum { ZOH_DEGREE = 11 };
#endif

/* C, S, D of X (r x r, stride r, norm = |X|_1 <= THETA): the series to the degree where their
   remainder is under the unit roundoff (see above), the coefficients of the running power X^j
   being 1 / n! for n = 2j, 2j + 1, 2j + 2. */
static void zoh_series(const real *X, int r, real norm, real *C, real *S, real *D)
{
  real P[NQ * NQ], next[NQ * NQ];
  const int rr = r * r;
  for (int i = 0; i < rr; ++i) { /* j = 0: I, I, I / 2 */
    const real one = (real)(i % (r + 1) == 0);
    C[i] = one;
    S[i] = one;
    D[i] = one / 2;
    P[i] = X[i];
  }
  real coefficient = (real)0.5, power = norm; /* 1 / (2j)!, a bound on |X^j|_1 */
  for (int j = 1; j <= ZOH_DEGREE; ++j) {
    const real cs = coefficient / (real)(2 * j + 1), cd = cs / (real)(2 * j + 2);
    for (int i = 0; i < rr; ++i) {
      C[i] += coefficient * P[i];
      S[i] += cs * P[i];
      D[i] += cd * P[i];
    }
    coefficient = cd;
    const real remainder = power * norm * cd / (1 - norm / (real)((2 * j + 3) * (2 * j + 4)));
    if (j == ZOH_DEGREE || remainder <= EPS) break;
    matmul(P, X, next, r, r, r);
    for (int i = 0; i < rr; ++i) P[i] = next[i];
    power *= norm;
  }
}

/* One squaring of [[Phi, Gamma], [0, I]]: E = [Phi, Gamma] (2r x 3r, stride 3r) becomes
   [Phi Phi, Phi Gamma + Gamma]. Zero entries of Phi skipped (no sum changes: a sum that starts
   at +0 is never -0); a row of the product at a time, contiguous, so the compiler vectorizes. */
static void zoh_square(real *E, int r)
{
  real P[2 * NQ * 3 * NQ];
  const int m = 2 * r, n = 3 * r;
  for (int i = 0; i < m; ++i) {
    real *const p = P + i * n;
    for (int j = 0; j < n; ++j) p[j] = 0;
    for (int k = 0; k < m; ++k) {
      const real a = E[i * n + k];
      if (a == 0) continue;
      const real *const e = E + k * n;
      for (int j = 0; j < n; ++j) p[j] += a * e[j];
    }
  }
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) E[i * n + j] = P[i * n + j] + (j >= m ? E[i * n + j] : 0);
}

/*
 * Phi (2r x 2r) and Gamma (2r x r) of the reduced plant with stiffness K (r x r, row stride NQ)
 * over a period T, into E's first 2r rows (stride 3r): E = [Phi, Gamma]. ERR_NONFINITE if
 * K T^2 is not finite or too large to scale, or the result overflowed.
 */
static NOINLINE int zero_order_hold(const real *K, int r, real T, real *E)
{
  real X[NQ * NQ], C[NQ * NQ], S[NQ * NQ], D[NQ * NQ], d[NQ];
  const int n = 3 * r;
  for (int i = 0; i < r; ++i)
    for (int j = 0; j < r; ++j) X[i * r + j] = -K[i * NQ + j] * T * T;
  balance(X, r, d); /* M^-1 mixes joints whose inertias differ by orders of magnitude */
  real norm = 0;
  for (int j = 0; j < r; ++j) {
    real column = 0;
    for (int i = 0; i < r; ++i) column += hg_fabs(X[i * r + j]);
    if (column > norm) norm = column;
  }
  if (!(norm == norm) || norm > (real)1e30) return HG_ERR_NONFINITE;
  int s = 0;
  real scale = 1, h = T; /* X scale = -K h^2 */
  while (norm * scale > ZOH_THETA && s < ZOH_MAX_SCALINGS) {
    scale /= 4;
    h /= 2;
    ++s;
  }
  if (norm * scale > ZOH_THETA) return HG_ERR_NONFINITE;
  for (int i = 0; i < r * r; ++i) X[i] *= scale;
  zoh_series(X, r, norm * scale, C, S, D);
  for (int i = 0; i < r; ++i) /* Phi = [[C, h S], [X S / h, C]], Gamma = [[h^2 D], [h S]] */
    for (int j = 0; j < r; ++j) {
      real xs = 0;
      for (int k = 0; k < r; ++k) xs += X[i * r + k] * S[k * r + j];
      E[i * n + j] = E[(r + i) * n + r + j] = C[i * r + j];
      E[i * n + r + j] = E[(r + i) * n + 2 * r + j] = h * S[i * r + j];
      E[(r + i) * n + j] = xs / h;
      E[i * n + 2 * r + j] = h * h * D[i * r + j];
    }
  for (int k = 0; k < s; ++k) { /* an overflow stops here, before a skipped 0 * inf hides it */
    if (!all_finite(E, 2 * r * n)) return HG_ERR_NONFINITE;
    zoh_square(E, r);
  }
  for (int i = 0; i < 2 * r; ++i) /* undo the balancing: entry (i, j) of each block times d_i / d_j */
    for (int b = 0; b < 3; ++b)
      for (int j = 0; j < r; ++j) E[i * n + b * r + j] *= d[i % r] / d[j];
  return all_finite(E, 2 * r * n) ? HG_OK : HG_ERR_NONFINITE;
}
