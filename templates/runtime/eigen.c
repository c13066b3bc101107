/*
 * eigen.c -- all eigenvalues of a general real matrix: balancing, Hessenberg reduction,
 * Francis double-shift QR.
 */
#include "runtime.h"

/* Caps that bound the run time of the eigenvalue routine (see the header). */
enum {
  BALANCE_MAX_PASSES = HG_BALANCE_MAX_PASSES,
  BALANCE_MAX_SCALINGS = HG_BALANCE_MAX_SCALINGS,
  QR_ITERATIONS_PER_ROW = HG_QR_ITERATIONS_PER_ROW
};

/*
 * Balancing (Parlett-Reinsch, as EISPACK's balanc): scale rows and columns by powers of
 * 2, which is exact, so that their norms are comparable; eigenvalues are unchanged and
 * become better conditioned for what follows. a becomes D^-1 a D; d = diag(D) unless d is NULL
 * (zoh.c keeps the scales: f(D^-1 a D) = D^-1 f(a) D).
 */
static ALWAYS_INLINE void balance(real *a, int n, real *d)
{
  if (d)
    for (int i = 0; i < n; ++i) d[i] = 1;
  for (int pass = 0, done = 0; pass < BALANCE_MAX_PASSES && !done; ++pass) {
    done = 1;
    for (int i = 0; i < n; ++i) {
      /* the off-diagonal norms: the diagonal is set to 0 meanwhile, and adding 0 is exact, so
         the sums are those that skip it, without a branch in the loop */
      const real diagonal = a[i * n + i];
      real row = 0, col = 0;
      a[i * n + i] = 0;
      for (int j = 0; j < n; ++j) {
        col += hg_fabs(a[j * n + i]);
        row += hg_fabs(a[i * n + j]);
      }
      a[i * n + i] = diagonal;
      if (col == 0 || row == 0) continue;
      real f = 1, sum = col + row, g = row / 2;
      for (int k = 0; k < BALANCE_MAX_SCALINGS && col < g; ++k) {
        f *= 2;
        col *= 4;
      }
      g = row * 2;
      for (int k = 0; k < BALANCE_MAX_SCALINGS && col > g; ++k) {
        f /= 2;
        col /= 4;
      }
      if ((col + row) / f < (real)0.95 * sum) {
        done = 0;
        /* f is a power of 2, so 1 / f is exact and a product by it is the quotient, bit for bit */
        const real inverse = 1 / f;
        if (d) d[i] *= f;
        for (int j = 0; j < n; ++j) a[i * n + j] *= inverse;
        for (int j = 0; j < n; ++j) a[j * n + i] *= f;
      }
    }
  }
}

/*
 * Reduce to upper Hessenberg form by stabilized elementary similarity transforms (EISPACK's
 * elmhes): for each column k, the largest of a_(k+1..n-1),k is swapped to row k + 1 (rows and
 * columns, a permutation similarity), then rows k + 2.. lose their multiple y_i of row k + 1
 * (|y_i| <= 1) and column k + 1 gains the same multiples of columns k + 2.. (L^-1 a L). Half
 * the operations of Householder reflections, which is what matters to the sampled poles'
 * eigenvalues (an order of 3r); the multipliers are bounded by the pivoting, and the
 * eigenvalues are checked against independent references at their condition numbers
 * (tests/test_eigvals.py, tests/test_sampled.py). Row operations all first, then the column
 * operations a row at a time (contiguous): the elementary factors of one column commute, so
 * this is the same similarity.
 */
static ALWAYS_INLINE void hessenberg(real *a, int n)
{
  for (int k = 0; k < n - 2; ++k) {
    int p = k + 1;
    real x = 0;
    for (int i = k + 1; i < n; ++i)
      if (hg_fabs(a[i * n + k]) > hg_fabs(x)) {
        x = a[i * n + k];
        p = i;
      }
    if (x == 0) continue;
    if (p != k + 1) {
      for (int j = k; j < n; ++j) {
        const real t = a[p * n + j];
        a[p * n + j] = a[(k + 1) * n + j];
        a[(k + 1) * n + j] = t;
      }
      for (int j = 0; j < n; ++j) {
        const real t = a[j * n + p];
        a[j * n + p] = a[j * n + k + 1];
        a[j * n + k + 1] = t;
      }
    }
    real y[NZ];
    const real *const pivot = a + (k + 1) * n;
    for (int i = k + 2; i < n; ++i) {
      real *const row = a + i * n;
      y[i] = row[k] / x;
      row[k] = 0;
      if (y[i] == 0) continue;
      for (int j = k + 1; j < n; ++j) row[j] -= y[i] * pivot[j];
    }
    for (int j = 0; j < n; ++j) {
      real *const row = a + j * n, sum = 0;
      for (int i = k + 2; i < n; ++i) sum += y[i] * row[i];
      row[k + 1] += sum;
    }
  }
}

/*
 * Eigenvalues of an upper Hessenberg matrix by Francis' double-shift QR iteration with
 * deflation (after EISPACK's hqr). A complex pair is stored conjugate and adjacent,
 * positive imaginary part first. A subdiagonal entry counts as zero once it is <= eps
 * times its two diagonal neighbours. An exceptional shift after every 10 iterations
 * without deflation; as LAPACK's dlahqr, at most QR_ITERATIONS_PER_ROW max(10, n) iterations in all, then
 * ERR_NO_CONVERGENCE.
 */
static ALWAYS_INLINE int hessenberg_eigenvalues(real *a, int n, real *re, real *im)
{
  real norm = 0, shift = 0;
  int budget = QR_ITERATIONS_PER_ROW * (n > 10 ? n : 10);
  for (int i = 0; i < n; ++i)
    for (int j = i > 0 ? i - 1 : 0; j < n; ++j) norm += hg_fabs(a[i * n + j]);
#define A(i, j) a[(i) * n + (j)]
  for (int nn = n - 1; nn >= 0;) {
    int its = 0, l;
    for (;;) {
      for (l = nn; l >= 1; --l) { /* look for a negligible subdiagonal entry */
        real s = hg_fabs(A(l - 1, l - 1)) + hg_fabs(A(l, l));
        if (s == 0) s = norm;
        if (hg_fabs(A(l, l - 1)) <= EPS * s) {
          A(l, l - 1) = 0;
          break;
        }
      }
      real x = A(nn, nn);
      if (l == nn) { /* one real root */
        re[nn] = x + shift;
        im[nn] = 0;
        nn -= 1;
        break;
      }
      real y = A(nn - 1, nn - 1), w = A(nn, nn - 1) * A(nn - 1, nn);
      if (l == nn - 1) { /* a 2x2 block: two real roots or a complex pair */
        real p = (real)0.5 * (y - x), q = p * p + w, z = hg_sqrt(hg_fabs(q));
        x += shift;
        if (q >= 0) {
          z = p + (p >= 0 ? z : -z);
          re[nn - 1] = re[nn] = x + z;
          if (z != 0) re[nn] = x - w / z;
          im[nn - 1] = im[nn] = 0;
        } else {
          re[nn - 1] = re[nn] = x + p;
          im[nn - 1] = z;
          im[nn] = -z;
        }
        nn -= 2;
        break;
      }
      if (budget-- == 0) return HG_ERR_NO_CONVERGENCE;
      if (its > 0 && its % 10 == 0) { /* exceptional shift */
        shift += x;
        for (int i = 0; i <= nn; ++i) A(i, i) -= x;
        real s = hg_fabs(A(nn, nn - 1)) + hg_fabs(A(nn - 1, nn - 2));
        x = y = (real)0.75 * s;
        w = (real)-0.4375 * s * s;
      }
      ++its;
      int m;
      real p = 0, q = 0, r = 0, z = 0;
      for (m = nn - 2; m >= l; --m) { /* two consecutive small subdiagonal entries? */
        z = A(m, m);
        r = x - z;
        real s = y - z;
        p = (r * s - w) / A(m + 1, m) + A(m, m + 1);
        q = A(m + 1, m + 1) - z - r - s;
        r = A(m + 2, m + 1);
        s = hg_fabs(p) + hg_fabs(q) + hg_fabs(r);
        p /= s;
        q /= s;
        r /= s;
        if (m == l) break;
        real u = hg_fabs(A(m, m - 1)) * (hg_fabs(q) + hg_fabs(r));
        real v = hg_fabs(p) * (hg_fabs(A(m - 1, m - 1)) + hg_fabs(z) + hg_fabs(A(m + 1, m + 1)));
        if (u <= EPS * v) break;
      }
      for (int i = m + 2; i <= nn; ++i) {
        A(i, i - 2) = 0;
        if (i != m + 2) A(i, i - 3) = 0;
      }
      for (int k = m; k <= nn - 1; ++k) { /* double-shift QR step on rows/columns l..nn */
        if (k != m) {
          p = A(k, k - 1);
          q = A(k + 1, k - 1);
          r = k != nn - 1 ? A(k + 2, k - 1) : 0;
          x = hg_fabs(p) + hg_fabs(q) + hg_fabs(r);
          if (x == 0) continue;
          const real inverse = 1 / x;
          p *= inverse;
          q *= inverse;
          r *= inverse;
        }
        real s = hg_sqrt(p * p + q * q + r * r);
        if (p < 0) s = -s;
        if (k == m) {
          if (l != m) A(k, k - 1) = -A(k, k - 1);
        } else {
          A(k, k - 1) = -s * x;
        }
        p += s;
        /* one reciprocal, then products (as LAPACK's dlarfg): a division costs several
           products, and these are on the sweep's critical path */
        const real inverse_s = 1 / s, inverse_p = 1 / p;
        x = p * inverse_s;
        y = q * inverse_s;
        z = r * inverse_s;
        q *= inverse_p;
        r *= inverse_p;
        const int last = nn < k + 3 ? nn : k + 3;
        if (k != nn - 1) { /* a reflector on three rows and columns */
          for (int j = k; j <= nn; ++j) {
            p = A(k, j) + q * A(k + 1, j) + r * A(k + 2, j);
            A(k + 2, j) -= p * z;
            A(k + 1, j) -= p * y;
            A(k, j) -= p * x;
          }
          for (int i = l; i <= last; ++i) {
            p = x * A(i, k) + y * A(i, k + 1) + z * A(i, k + 2);
            A(i, k + 2) -= p * r;
            A(i, k + 1) -= p * q;
            A(i, k) -= p;
          }
        } else { /* on the last two */
          for (int j = k; j <= nn; ++j) {
            p = A(k, j) + q * A(k + 1, j);
            A(k + 1, j) -= p * y;
            A(k, j) -= p * x;
          }
          for (int i = l; i <= last; ++i) {
            p = x * A(i, k) + y * A(i, k + 1);
            A(i, k + 1) -= p * q;
            A(i, k) -= p;
          }
        }
      }
    }
  }
#undef A
  return HG_OK;
}

/* All eigenvalues of the general n x n matrix a (overwritten), n <= NZ. */
static ALWAYS_INLINE int eigenvalues(real *a, int n, real *re, real *im)
{
  balance(a, n, NULL);
  hessenberg(a, n);
  int status = hessenberg_eigenvalues(a, n, re, im);
  if (status != HG_OK) {
    zero(re, n);
    zero(im, n);
  }
  return status;
}

/* eigenvalues for any order n <= NZ: the poles' reduced system, the symmetric part of T, the
   sampled-data loop. */
static NOINLINE int eigenvalues_of_order(real *a, int n, real *re, real *im)
{
  return eigenvalues(a, n, re, im);
}

/* eigenvalues of an NS x NS matrix (P_eigvals), n a constant, so that the compiler
   specializes its loops: faster than eigenvalues_of_order, for more code (docs/benchmarks.md). */
static NOINLINE int eigenvalues_of_state_matrix(real *a, real *re, real *im)
{
  return eigenvalues(a, NS, re, im);
}
