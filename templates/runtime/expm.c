/*
 * expm.c -- the matrix exponential by scaling and squaring with a diagonal Pade approximant
 * (Higham 2005, "The scaling and squaring method for the matrix exponential revisited"),
 * after a balancing by powers of 2. Analysis code (the sampled-data poles), not real-time.
 */
#include "runtime.h"

/* The matrices expm works on are at most NE x NE (NE in runtime.h). */
enum { EXPM_MAX_SCALINGS = 64 };

/*
 * Pade coefficients b_0..b_m of the degree-m approximant r_m(x) = p(x) / p(-x) of e^x, and
 * theta_m, the largest |A|_1 for which r_m(A) has relative backward error <= the unit
 * roundoff (Higham 2005, Table 2.3 for double; the single-precision value is MATLAB's): m = 13
 * for double, m = 7 for float, where 7 is the highest degree worth its cost.
 */
#if HG_SINGLE
#define PADE_DEGREE 7
static const real PADE[PADE_DEGREE + 1] = { 17297280, 8648640, 1995840, 277200, 25200, 1512, 56, 1 };
static const real PADE_THETA = (real)3.925724783138660;
#else
#define PADE_DEGREE 13
static const real PADE[PADE_DEGREE + 1] = { 64764752532480000.0,
                                            32382376266240000.0,
                                            7771770303897600.0,
                                            1187353796428800.0,
                                            129060195264000.0,
                                            10559470521600.0,
                                            670442572800.0,
                                            33522128640.0,
                                            1323241920.0,
                                            40840800.0,
                                            960960.0,
                                            16380.0,
                                            182.0,
                                            1.0 };
static const real PADE_THETA = (real)5.371920351148152;
#endif

/*
 * C = A B, all n x n (C distinct from A and B; B finite). matmul's sums in matmul's order, so
 * the same result bit for bit, but a row of C at a time, C_i. += A_ik B_k. (contiguous, so the
 * compiler vectorizes it), skipping the A_ik that are zero: a zero term changes no sum (a sum
 * that starts at +0 is never -0), and these matrices are sparse -- the ZOH matrix's last r rows
 * and most of its blocks are zero, so are its powers', and [[Phi, Gamma], [0, I]]'s last r rows
 * but for the identity. Over half of the sampled poles' time was in these products.
 */
static void square_product(const real *A, const real *B, real *C, int n)
{
  for (int i = 0; i < n; ++i) {
    real *const c = C + i * n;
    for (int j = 0; j < n; ++j) c[j] = 0;
    for (int k = 0; k < n; ++k) {
      const real a = A[i * n + k];
      if (a == 0) continue;
      const real *const b = B + k * n;
      for (int j = 0; j < n; ++j) c[j] += a * b[j];
    }
  }
}

/*
 * Balancing by powers of 2 (exact), as eigen.c's balance, keeping the scales: A becomes
 * D^-1 A D, d = diag(D). expm(A) = D expm(D^-1 A D) D^-1, and the balanced matrix has a
 * smaller norm when the rows and columns differ in scale -- the plant's [[0, I], [-K, 0]] with
 * K ~ 1e9 1/s^2 has |A T|_1 ~ 1e5 at T = 0.01 s, balanced ~ 300, so 9 squarings fewer.
 */
static void expm_balance(real *a, int n, real *d)
{
  for (int i = 0; i < n; ++i) d[i] = 1;
  for (int pass = 0, done = 0; pass < HG_BALANCE_MAX_PASSES && !done; ++pass) {
    done = 1;
    for (int i = 0; i < n; ++i) {
      real row = 0, col = 0;
      for (int j = 0; j < n; ++j)
        if (j != i) {
          col += hg_fabs(a[j * n + i]);
          row += hg_fabs(a[i * n + j]);
        }
      if (col == 0 || row == 0) continue;
      real f = 1, sum = col + row, g = row / 2;
      for (int k = 0; k < HG_BALANCE_MAX_SCALINGS && col < g; ++k) {
        f *= 2;
        col *= 4;
      }
      g = row * 2;
      for (int k = 0; k < HG_BALANCE_MAX_SCALINGS && col > g; ++k) {
        f /= 2;
        col /= 4;
      }
      if ((col + row) / f < (real)0.95 * sum) {
        done = 0;
        d[i] *= f;
        for (int j = 0; j < n; ++j) a[i * n + j] /= f;
        for (int j = 0; j < n; ++j) a[j * n + i] *= f;
      }
    }
  }
}

/* X = A^-1 B (n x n, B overwritten by X) by Gaussian elimination with partial pivoting on A
   (overwritten); ERR_SINGULAR on a zero pivot (cannot happen for the Pade denominator within
   theta_m, whose condition number is small: Higham 2005, section 2). */
static int solve_in_place(real *A, real *B, int n)
{
  for (int k = 0; k < n; ++k) {
    int p = k;
    for (int i = k + 1; i < n; ++i)
      if (hg_fabs(A[i * n + k]) > hg_fabs(A[p * n + k])) p = i;
    if (A[p * n + k] == 0) return HG_ERR_SINGULAR;
    if (p != k)
      for (int j = 0; j < n; ++j) {
        real t = A[k * n + j];
        A[k * n + j] = A[p * n + j];
        A[p * n + j] = t;
        t = B[k * n + j];
        B[k * n + j] = B[p * n + j];
        B[p * n + j] = t;
      }
    for (int i = k + 1; i < n; ++i) {
      const real l = A[i * n + k] / A[k * n + k];
      if (l == 0) continue;
      for (int j = k; j < n; ++j) A[i * n + j] -= l * A[k * n + j];
      for (int j = 0; j < n; ++j) B[i * n + j] -= l * B[k * n + j];
    }
  }
  for (int k = n - 1; k >= 0; --k) { /* row k of X at once, each entry's terms in order of i */
    real *const x = B + k * n;
    for (int i = k + 1; i < n; ++i) {
      const real a = A[k * n + i];
      for (int j = 0; j < n; ++j) x[j] -= a * B[i * n + j];
    }
    for (int j = 0; j < n; ++j) x[j] /= A[k * n + k];
  }
  return HG_OK;
}

/*
 * E = expm(A) (n x n, n <= NE; A is not changed). Balance, scale by 2^-s so that
 * |A|_1 <= theta_m, r_m(A) = (V - U)^-1 (V + U) with U the odd and V the even part of the
 * numerator (powers A^2, A^4, A^6 shared, Higham's evaluation), square s times, undo the
 * balancing. ERR_NONFINITE if the result overflowed.
 */
static NOINLINE int expm(const real *A, int n, real *E)
{
  real X[NE * NE], A2[NE * NE], A4[NE * NE], A6[NE * NE], Up[NE * NE], Vp[NE * NE], d[NE];
  const int nn = n * n;
  zero(X, NE * NE); /* all of each: the compiler cannot see that n <= NE, nor that they are set */
  zero(Up, NE * NE);
  zero(Vp, NE * NE);
  for (int i = 0; i < nn; ++i) X[i] = A[i];
  expm_balance(X, n, d);
  real norm = 0;
  for (int j = 0; j < n; ++j) {
    real column = 0;
    for (int i = 0; i < n; ++i) column += hg_fabs(X[i * n + j]);
    if (column > norm) norm = column;
  }
  if (!(norm == norm) || norm > (real)1e30) return HG_ERR_NONFINITE;
  int s = 0;
  real scale = 1;
  while (norm * scale > PADE_THETA && s < EXPM_MAX_SCALINGS) {
    scale /= 2;
    ++s;
  }
  if (norm * scale > PADE_THETA) return HG_ERR_NONFINITE;
  for (int i = 0; i < nn; ++i) X[i] *= scale;
  square_product(X, X, A2, n);
  square_product(A2, A2, A4, n);
  square_product(A4, A2, A6, n);
  const real *b = PADE;
#if PADE_DEGREE == 13
  /* U = X [A6 (b13 A6 + b11 A4 + b9 A2) + b7 A6 + b5 A4 + b3 A2 + b1 I],
     V = A6 (b12 A6 + b10 A4 + b8 A2) + b6 A6 + b4 A4 + b2 A2 + b0 I. */
  for (int i = 0; i < nn; ++i) E[i] = b[13] * A6[i] + b[11] * A4[i] + b[9] * A2[i];
  square_product(A6, E, Up, n);
  for (int i = 0; i < nn; ++i) E[i] = b[12] * A6[i] + b[10] * A4[i] + b[8] * A2[i];
  square_product(A6, E, Vp, n);
  for (int i = 0; i < nn; ++i) {
    Up[i] += b[7] * A6[i] + b[5] * A4[i] + b[3] * A2[i];
    Vp[i] += b[6] * A6[i] + b[4] * A4[i] + b[2] * A2[i];
  }
#else
  /* U = X (b7 A6 + b5 A4 + b3 A2 + b1 I), V = b6 A6 + b4 A4 + b2 A2 + b0 I. */
  for (int i = 0; i < nn; ++i) {
    Up[i] = b[7] * A6[i] + b[5] * A4[i] + b[3] * A2[i];
    Vp[i] = b[6] * A6[i] + b[4] * A4[i] + b[2] * A2[i];
  }
#endif
  for (int i = 0; i < n; ++i) {
    Up[i * n + i] += b[1];
    Vp[i * n + i] += b[0];
  }
  square_product(X, Up, A2, n); /* U, into A2 (free) */
  for (int i = 0; i < nn; ++i) {
    E[i] = Vp[i] + A2[i]; /* V + U: the right-hand sides */
    A4[i] = Vp[i] - A2[i]; /* V - U: the denominator */
  }
  int status = solve_in_place(A4, E, n);
  if (status != HG_OK) return status;
  for (int k = 0; k < s; ++k) { /* an overflow stops here, before a skipped 0 * inf hides it */
    if (!all_finite(E, nn)) return HG_ERR_NONFINITE;
    square_product(E, E, A2, n);
    for (int i = 0; i < nn; ++i) E[i] = A2[i];
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) E[i * n + j] *= d[i] / d[j];
  return all_finite(E, nn) ? HG_OK : HG_ERR_NONFINITE;
}
