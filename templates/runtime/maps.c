/*
 * maps.c -- the selection matrix and the projection maps xe -> theta_es of the three
 * formulations (eq. 4, eq. 12, damped least squares): a Householder QR fast path and the SVD
 * path.
 */
#include "runtime.h"

/* S once read: for a 0/1 diagonal S its k selected rows, in rows[] and as the bits of mask (bit
   i for row i, a test without a load of S), k = -1 for any other S. */
typedef struct {
  const real *S;
  int k, rows[NT];
  unsigned mask;
} selection;

/*
 * The selected rows of a 0/1 diagonal S (off-diagonal entries exactly 0, diagonal entries
 * exactly 0 or 1), the usual case, into sel's rows and mask: their count; -1 for any other S,
 * a non-finite one included (so a 0/1 diagonal S is finite).
 */
static int diagonal_selection(const real *S, selection *sel)
{
  int k = 0; /* no early exit: the loops stay branch-free */
  unsigned mask = 0;
  /* The sum of |d (d - 1)| over the diagonal entries d and of the |off-diagonal entries|: 0 iff
     S is 0/1 diagonal (NaN or infinite if an entry is). d (d - 1) is 0 only at d = 0 or 1: d - 1
     is 0 only at 1, and a product of nonzero factors, one of them at least 1/2 in magnitude and
     the other d itself or at least 1/2, does not underflow to 0; one product per entry, where a
     test of d == 0 and of d == 1 costs two compares and their NaN cases. */
  real even = 0, odd = 0;
  for (int i = 0; i < NT; ++i) {
    const real d = S[i * (NT + 1)];
    /* d > 0 is d == 1 wherever rows and mask are read (k >= 0: d is 0 or 1), in one compare
       where == takes a second for its NaN case */
    const int one = d > 0;
    even += hg_fabs(d * (d - 1));
    sel->rows[k] = i;
    k += one;
    mask |= (unsigned)one << i;
  }
  sel->mask = mask;
  /* The off-diagonal entries are the NT - 1 runs of NT entries between consecutive diagonal
     entries, each contiguous: two partial sums, of the even and the odd entries of each run,
     which GCC makes one two-lane vector sum (as add_nonfinite, linalg.c). */
  for (int i = 0; i + 1 < NT; ++i) {
    const real *run = S + i * (NT + 1) + 1;
    for (int j = 0; j + 1 < NT; j += 2) {
      even += hg_fabs(run[j]);
      odd += hg_fabs(run[j + 1]);
    }
    if (NT % 2) even += hg_fabs(run[NT - 1]);
  }
  return even + odd == 0 ? k : -1;
}

/* sel->k, bounded by NT where the compiler sees it (it always is): at NT = 1 the arrays of
   MINDIM entries have one, and GCC's -Warray-bounds rejects the loops over an unbounded k. */
static ALWAYS_INLINE int selected_count(const selection *sel)
{
  return sel->k < NT ? sel->k : NT;
}

/* sel from S, which may be any matrix, non-finite included: its rows if it is 0/1 diagonal. */
static void read_selection(const real *S, selection *sel)
{
  sel->S = S;
  sel->k = diagonal_selection(S, sel);
}

/* S (read into sel, finite) must be symmetric and idempotent: max|S - S^T| and max|S S - S| <=
   SELECTION_TOL (a 0/1 diagonal S is, exactly). */
static int check_read_selection(const selection *sel)
{
  real SS[NT * NT];
  const real *const S = sel->S;
  if (sel->k >= 0) return HG_OK;
  matmul(S, S, SS, NT, NT, NT);
  for (int i = 0; i < NT; ++i)
    for (int j = 0; j < NT; ++j)
      if (hg_fabs(S[i * NT + j] - S[j * NT + i]) > HG_SELECTION_TOL ||
          hg_fabs(SS[i * NT + j] - S[i * NT + j]) > HG_SELECTION_TOL)
        return HG_ERR_BAD_SELECTION;
  return HG_OK;
}

/* S (finite) must be symmetric and idempotent (check_read_selection). Fills sel. */
static int check_selection(const real *S, selection *sel)
{
  read_selection(S, sel);
  return check_read_selection(sel);
}

/* The map xe -> theta_es (NQ x NT) of the chosen formulation, by the SVD (the general path). */
static int svd_projection_map(const real *J, const real *S, int formulation, real *P)
{
  int rank, status;
  if (formulation == HG_MIN_NORM) {
    real SJ[NT * NQ];
    matmul(S, J, SJ, NT, NT, NQ);
    return pinv(SJ, NT, NQ, P, &rank); /* eq. 12: (S J)^+ */
  }
  real Jp[NQ * NT];
  status = pinv(J, NT, NQ, Jp, &rank);
  if (status == HG_OK && NT == NQ && rank < NQ) status = HG_ERR_SINGULAR; /* J^-1 does not exist */
  if (status != HG_OK) {
    zero(P, NQ * NT);
    return status;
  }
  matmul(Jp, S, P, NQ, NT, NT); /* eq. 4: J^-1 S */
  return HG_OK;
}

/*
 * Orthonormal basis of range(S) by pivoted Cholesky of the projector S = W W^T: row a of
 * G (row stride NT) is column a of W; returns k = rank S. Each step removes the projection
 * onto one column of S, which leaves a projector, so a remaining pivot is either >= 1/NT
 * (its trace over NT) or rounding noise: pivots <= 1/(2 NT) end the factorisation. For a
 * 0/1 diagonal S every operation is exact and G holds the unit rows of the selected rows.
 */
static ALWAYS_INLINE int selection_basis(const real *S, real *G)
{
  real A[NT * NT];
  int k = 0;
  for (int i = 0; i < NT * NT; ++i) A[i] = S[i];
  for (; k < NT; ++k) {
    int p = 0;
    for (int i = 1; i < NT; ++i)
      if (A[i * NT + i] > A[p * NT + p]) p = i;
    if (!(A[p * NT + p] > (real)0.5 / NT)) break;
    real d = hg_sqrt(A[p * NT + p]);
    for (int i = 0; i < NT; ++i) G[k * NT + i] = A[i * NT + p] / d;
    for (int i = 0; i < NT; ++i)
      for (int j = 0; j < NT; ++j) A[i * NT + j] -= G[k * NT + i] * G[k * NT + j];
  }
  return k;
}

/* The rows qr_map_rows factorises at most: NQ (B^T), or k + 1 for B of an odd k > NQ. */
#define QR_ROWS (NQ < NT ? NT + NT % 2 : NQ)

/*
 * Householder QR of C (r x c, r >= c; C (i, j) at C[i * rs + j * cs], strides that are
 * compile-time constants where it is inlined, for the compiler's sake: qr_map_rows picks them)
 * in place: R in the upper triangle, the reflector vectors v_j (v_j[j] = 1 implied) below it,
 * H_j = I - tau_j v_j v_j^T and C = H_0 ... H_{c-1} [R; 0] (LAPACK's dgeqr2 convention).
 */
static ALWAYS_INLINE void householder_qr(real *C, int r, int c, int rs, int cs, real *tau)
{
  UNROLL
  for (int j = 0; j < c; ++j) {
    real norm = 0;
    for (int i = j; i < r; ++i) norm += C[i * rs + j * cs] * C[i * rs + j * cs];
    norm = hg_sqrt(norm);
    tau[j] = 0;
    if (norm == 0) continue; /* R_jj = 0: the condition bound rejects C */
    real x0 = C[j * rs + j * cs], beta = x0 >= 0 ? -norm : norm;
    const real scale = 1 / (x0 - beta);
    tau[j] = (beta - x0) / beta;
    for (int i = j + 1; i < r; ++i) C[i * rs + j * cs] *= scale;
    C[j * rs + j * cs] = beta;
    for (int l = j + 1; l < c; ++l) {
      real w = C[j * rs + l * cs];
      for (int i = j + 1; i < r; ++i) w += C[i * rs + j * cs] * C[i * rs + l * cs];
      w *= tau[j];
      C[j * rs + l * cs] -= w;
      for (int i = j + 1; i < r; ++i) C[i * rs + l * cs] -= w * C[i * rs + j * cs];
    }
  }
}

/* z (r) = Q^T z = H_{c-1} ... H_0 z, Q from householder_qr (C and its strides as there). */
static ALWAYS_INLINE void apply_reflectors_transposed(const real *C, int r, int c, int rs, int cs,
                                                      const real *tau, real *z)
{
  UNROLL
  for (int j = 0; j < c; ++j) {
    real w = z[j];
    for (int i = j + 1; i < r; ++i) w += C[i * rs + j * cs] * z[i];
    w *= tau[j];
    z[j] -= w;
    for (int i = j + 1; i < r; ++i) z[i] -= w * C[i * rs + j * cs];
  }
}

/*
 * Ri = R^-1 (upper triangular, row stride MINDIM) of the c x c upper triangle R of C (strides
 * as householder_qr's), by back substitution, and the bound |R|_F |R^-1|_F >= sigma_max /
 * sigma_min on R's 2-norm condition number (within a factor c of it); 0 stands for infinity (a
 * zero pivot).
 */
static ALWAYS_INLINE real triangle_inverse(const real *C, int c, int rs, int cs, real *Ri)
{
  real norm = 0, inverse = 0;
  for (int j = 0; j < c; ++j) {
    if (C[j * rs + j * cs] == 0) return 0;
    Ri[j * MINDIM + j] = 1 / C[j * rs + j * cs];
    for (int i = 0; i <= j; ++i) norm += C[i * rs + j * cs] * C[i * rs + j * cs];
  }
  UNROLL
  for (int j = 0; j < c; ++j) {
    inverse += Ri[j * MINDIM + j] * Ri[j * MINDIM + j];
    for (int i = j - 1; i >= 0; --i) { /* R (column j of Ri) = e_j */
      real sum = 0;
      for (int l = i + 1; l <= j; ++l) sum -= C[i * rs + l * cs] * Ri[l * MINDIM + j];
      Ri[i * MINDIM + j] = sum * Ri[i * MINDIM + i];
      inverse += Ri[i * MINDIM + j] * Ri[i * MINDIM + j];
    }
  }
  return hg_sqrt(norm * inverse);
}

/*
 * A proven lower bound on sigma_min(B), the smallest of B's min(k, NQ) singular values, from
 * the R of householder_qr (B^T = Q R, or B = Q [R; 0]: the same singular values), Ri =
 * R^-1 and condition = |R|_F |R^-1|_F from triangle_inverse (> 0). In exact arithmetic
 * sigma_min(R) = 1 / |R^-1|_2 >= 1 / |R^-1|_F. The rounding errors are bounded on the safe
 * side, with gamma = 8 MAXDIM MINDIM EPS (EPS = 2u: >= 16 r c u for the r x c factorised matrix):
 * - the computed R is exact for B + dB, |dB|_F <= gamma |B|_F (Householder QR is columnwise
 *   backward stable: Higham, Accuracy and Stability of Numerical Algorithms, Thm 19.4, whose
 *   constant c r c u, "c a small integer", 16 covers), and sigma_min moves by <= |dB|_2 (Weyl);
 * - the computed Ri has R Ri = I + F, |F|_F <= gamma |R|_F |Ri|_F = gamma condition (each
 *   column a back substitution, backward stable: Higham Thm 8.5, one rounding more for the
 *   reciprocal pivot), so |R^-1|_2 <= |Ri|_F / (1 - gamma condition);
 * - the sums of squares and square roots of |Ri|_F and |R|_F are within gamma of theirs.
 * So sigma_min(B) >= (1 - gamma (condition + 1)) / |Ri|_F - gamma |R|_F (the second-order
 * terms covered by gamma's constant). Never above sigma_min: DAMPED's choice of MIN_NORM's path
 * rests on it (apply_map). 1 / |R^-1|_F >= sigma_min / sqrt(min(k, NQ)): a configuration whose
 * sigma_min is within that factor above the threshold is not proven to be (docs/numerics.md).
 */
static ALWAYS_INLINE real singular_value_floor(const real *Ri, int c, real condition)
{
  const real gamma = 8 * (real)(MAXDIM * MINDIM) * EPS;
  real inverse = 0;
  for (int i = 0; i < c; ++i)
    for (int j = i; j < c; ++j) inverse += Ri[i * MINDIM + j] * Ri[i * MINDIM + j];
  inverse = hg_sqrt(inverse);
  return (1 - gamma * (condition + 1)) / inverse - gamma * (condition / inverse);
}

/*
 * The fast path of Y (NQ x ncols) = P X, X (NT x ncols), without forming P.
 * MIN_NORM: S = W W^T (W orthonormal, k columns), so (S J)^+ = (W^T J)^+ W^T and
 * P X = B^+ (G X) with G = W^T and B = G J, the k selected rows (for a 0/1 diagonal S, B
 * and G X are those rows of J and X, and G is not formed). ORIGINAL: P X = J^+ (S X),
 * B = J, G = S. B^+ comes from the Householder QR of B^T (k <= NQ) or of B (k > NQ), and this
 * path is taken only when the condition bound of R is <= QR_COND_MAX (< 1 / RANK_RTOL): then
 * every singular value of B is above the rank cutoff and the SVD path would compute the same
 * full-rank B^+. Returns 0, Y untouched, when B is too ill-conditioned for it.
 * k <= NQ, B^T = Q R: B^+ z = B^T R^-1 R^-T z, the seminormal equations, which use R but not
 * Q: their error is ~ eps cond(B), as the SVD's and applying Q's (Paige 1973; Higham, Accuracy
 * and Stability of Numerical Algorithms, ch. 21), and the products with the explicit R^-1 and
 * J^T have no long dependency chains, unlike the reflectors' (docs/benchmarks.md).
 * k > NQ, B = Q [R; 0]: B^+ z = R^-1 (Q^T z)[0:NQ], a least-squares solution, where the
 * seminormal equations would lose accuracy (~ eps cond(B)^2), so Q is applied. An odd k is
 * factorised as [B; 0], k + 1 rows (QR_ROWS): the zero row adds exact zeros to every sum, so
 * R, Q^T z's first NQ entries and the map have the same values (up to the signs of zeros), and
 * the rounding bounds of k rows hold. It keeps GCC's two-wide vector code from reloading as
 * pairs entries just stored one by one, a reload the store buffer does not forward: twice as
 * slow at 2 joints and 5 rows (docs/benchmarks.md).
 * DAMPED: MIN_NORM's map, taken only when singular_value_floor proves sigma_min(B) >=
 * DAMPING_THRESHOLD, where lambda = 0 and DAMPED is MIN_NORM (the same code runs, so the results
 * are MIN_NORM's bit for bit); returns 0 otherwise.
 * diagonal_rows: sel->k, passed apart so that qr_map can make it a constant.
 */
static ALWAYS_INLINE int qr_map_rows(const real *J, const selection *sel, int formulation, const real *X,
                                     int ncols, real *Y, int diagonal_rows)
{
  /* tau zeroed: householder_qr sets every entry the reflectors read, which GCC's
     -Wmaybe-uninitialized does not see through the unrolled loops. */
  real G[NT * NT], C[QR_ROWS * MINDIM], Ri[MINDIM * MINDIM], tau[MINDIM] = { 0 }, z[QR_ROWS], y[MINDIM],
                                                             v[NT];
  const real *const S = sel->S;
  const int *const rows = sel->rows;
  const int min_norm = formulation != HG_ORIGINAL, diagonal = min_norm && sel->k >= 0;
  const int k = !min_norm ? NT : diagonal ? diagonal_rows : selection_basis(S, G);
  const real *const rows_of_g = min_norm ? G : S; /* G: W^T (MIN_NORM, unused if diagonal) or S */
  const int wide = k <= NQ, padded = !wide && k % 2, r = wide ? NQ : k + padded, c = wide ? k : NQ;
  /* C's strides: B^T by columns, each a row of B, contiguous (GCC vectorises the QR's updates
     down them); B by rows (by columns, the tall case's short columns ran slower:
     docs/benchmarks.md) */
  const int rs = wide ? 1 : MINDIM, cs = wide ? QR_ROWS : 1;
  const int row_step = wide ? cs : rs, column_step = wide ? rs : cs; /* B (a, j) in C */
  if (k == 0) { /* S = 0: nothing is position-controlled, P = 0 */
    zero(Y, NQ * ncols);
    return 1;
  }
  UNROLL
  for (int a = 0; a < k; ++a) /* C = B^T (wide) or B; the branches stay out of the inner loops */
    if (min_norm && !diagonal)
      for (int j = 0; j < NQ; ++j) {
        real b = 0;
        for (int i = 0; i < NT; ++i) b += G[a * NT + i] * J[i * NQ + j];
        C[a * row_step + j * column_step] = b;
      }
    else
      for (int j = 0; j < NQ; ++j) C[a * row_step + j * column_step] = J[(diagonal ? rows[a] : a) * NQ + j];
  for (int j = 0; j < NQ && padded; ++j) C[k * rs + j * cs] = 0; /* [B; 0] */
  householder_qr(C, r, c, rs, cs, tau);
  real condition = triangle_inverse(C, c, rs, cs, Ri);
  if (!(condition > 0 && condition <= HG_QR_COND_MAX)) return 0;
  if (formulation == HG_DAMPED && !(singular_value_floor(Ri, c, condition) >= (real)HG_DAMPING_THRESHOLD))
    return 0;
  for (int col = 0; col < ncols; ++col) {
    UNROLL
    for (int a = 0; a < k; ++a) { /* z = G x */
      if (diagonal) {
        z[a] = X[rows[a] * ncols + col];
        continue;
      }
      z[a] = 0;
      for (int i = 0; i < NT; ++i) z[a] += rows_of_g[a * NT + i] * X[i * ncols + col];
    }
    if (wide) {
      UNROLL
      for (int i = 0; i < c; ++i) { /* y = R^-T z */
        y[i] = 0;
        for (int l = 0; l <= i; ++l) y[i] += Ri[l * MINDIM + i] * z[l];
      }
      UNROLL
      for (int i = 0; i < c; ++i) { /* z = R^-1 y */
        z[i] = 0;
        for (int l = i; l < c; ++l) z[i] += Ri[i * MINDIM + l] * y[l];
      }
      /* B^T z = J^T v, v = G^T z: z itself for ORIGINAL (B = J); for a 0/1 diagonal S, B^T z
         from the k selected rows of J alone (the other rows of v are zero). (The general case
         is written as two loops, not three branches: the branches cost stack on the worst
         Cortex-M7 path, docs/firmware.md.) */
      if (diagonal) { /* row by row: each x[j] sums in the same order, over contiguous rows,
                         which the compiler vectorises */
        real x[NQ];
        for (int j = 0; j < NQ; ++j) x[j] = 0;
        for (int a = 0; a < k; ++a)
          for (int j = 0; j < NQ; ++j) x[j] += J[rows[a] * NQ + j] * z[a];
        for (int j = 0; j < NQ; ++j) Y[j * ncols + col] = x[j];
        continue;
      }
      for (int i = 0; i < NT; ++i) v[i] = !min_norm ? z[i] : 0;
      for (int a = 0; a < k && min_norm; ++a)
        for (int i = 0; i < NT; ++i) v[i] += G[a * NT + i] * z[a];
      for (int j = 0; j < NQ; ++j) {
        real x = 0;
        for (int i = 0; i < NT; ++i) x += J[i * NQ + j] * v[i];
        Y[j * ncols + col] = x;
      }
    } else {
      if (padded) z[k] = 0; /* [z; 0] */
      apply_reflectors_transposed(C, r, c, rs, cs, tau, z);
      for (int i = 0; i < c; ++i) { /* R^-1 (Q^T z)[0:c] */
        real x = 0;
        for (int l = i; l < c; ++l) x += Ri[i * MINDIM + l] * z[l];
        Y[i * ncols + col] = x;
      }
    }
  }
  return 1;
}

/*
 * qr_map_rows. A 0/1 diagonal S, the usual case, gets a copy of it per number k of selected
 * rows, its loop bounds constants: faster, for a few KB of code per copy (docs/benchmarks.md).
 * Every k up to NT has one, k > NQ (the QR of B, at arms of fewer joints than task rows)
 * included; the copies stop at 12 rows. DAMPED shares MIN_NORM's copies.
 */
static NOINLINE int qr_map(const real *J, const selection *sel, int formulation, const real *X, int ncols,
                           real *Y)
{
  if (formulation != HG_ORIGINAL) {
    switch (sel->k) {
    case 1: return qr_map_rows(J, sel, formulation, X, ncols, Y, 1);
#if NT >= 2
    case 2: return qr_map_rows(J, sel, formulation, X, ncols, Y, 2);
#endif
#if NT >= 3
    case 3: return qr_map_rows(J, sel, formulation, X, ncols, Y, 3);
#endif
#if NT >= 4
    case 4: return qr_map_rows(J, sel, formulation, X, ncols, Y, 4);
#endif
#if NT >= 5
    case 5: return qr_map_rows(J, sel, formulation, X, ncols, Y, 5);
#endif
#if NT >= 6
    case 6: return qr_map_rows(J, sel, formulation, X, ncols, Y, 6);
#endif
#if NT >= 7
    case 7: return qr_map_rows(J, sel, formulation, X, ncols, Y, 7);
#endif
#if NT >= 8
    case 8: return qr_map_rows(J, sel, formulation, X, ncols, Y, 8);
#endif
#if NT >= 9
    case 9: return qr_map_rows(J, sel, formulation, X, ncols, Y, 9);
#endif
#if NT >= 10
    case 10: return qr_map_rows(J, sel, formulation, X, ncols, Y, 10);
#endif
#if NT >= 11
    case 11: return qr_map_rows(J, sel, formulation, X, ncols, Y, 11);
#endif
#if NT >= 12
    case 12: return qr_map_rows(J, sel, formulation, X, ncols, Y, 12);
#endif
    default: break;
    }
  }
  return qr_map_rows(J, sel, formulation, X, ncols, Y, selected_count(sel));
}

/* Y = P X by the SVD path: P formed, then applied. */
static NOINLINE int svd_apply_map(const real *J, const real *S, int formulation, const real *X, int ncols,
                                  real *Y)
{
  real P[NQ * NT];
  int status = svd_projection_map(J, S, formulation, P);
  if (status == HG_OK)
    matmul(P, X, Y, NQ, NT, ncols);
  else
    zero(Y, NQ * ncols);
  return status;
}

/* z (r) = Q z = H_0 ... H_{c-1} z, Q from householder_qr (apply_reflectors_transposed's inverse;
   C and its strides as there). */
static ALWAYS_INLINE void apply_reflectors(const real *C, int r, int c, int rs, int cs, const real *tau,
                                           real *z)
{
  for (int j = c - 1; j >= 0; --j) {
    real w = z[j];
    for (int i = j + 1; i < r; ++i) w += C[i * rs + j * cs] * z[i];
    w *= tau[j];
    z[j] -= w;
    for (int i = j + 1; i < r; ++i) z[i] -= w * C[i * rs + j * cs];
  }
}

/* damped_apply_map's answer when lambda = 0: the map is MIN_NORM's, which the caller applies. */
enum { UNDAMPED = 1 };

/*
 * DAMPED: Y (NQ x ncols) = B^T (B B^T + lambda^2 I)^-1 G X = (B^T B + lambda^2 I)^-1 B^T G X,
 * B = G J (k x NQ) the selected rows, G = W^T (S = W W^T; the unit rows of the selected rows for
 * a 0/1 diagonal S), from the one-sided Jacobi SVD A Wr = U' (U' orthogonal columns u'_l of
 * norms sigma_l, Wr orthogonal) of a matrix A with B's singular values; z = G x, D = diag(1 /
 * (sigma_l^2 + lambda^2)), c = min(k, NQ):
 * - c <= 2: A = B^T (k <= NQ; then Y = U' D Wr^T z) or B (Y = Wr D U'^T z), at most one
 *   sweep: with two columns its rotation is the exact eigenvector pair of their 2 x 2 Gram
 *   matrix, and what rounding leaves of their inner product (<= a few EPS |B|_F^2), which a
 *   second sweep would rotate away, is absorbed by the denominators (>= min(LAMBDA_MAX,
 *   THRESHOLD)^2 below the threshold);
 * - c >= 3, QR-preconditioned Jacobi (Drmac and Veselic, SIAM J. Matrix Anal. Appl. 29, 2008):
 *   the Householder QR of B^T = Q R (k <= NQ; its columns, B's rows, sorted by decreasing norm,
 *   a cheap pivoting) or of B = Q R (k > NQ), and A = R^T (c x c): its Gram matrix R R^T is
 *   nearer diagonal than B B^T = R^T R (one step of the LQ iteration), so fewer sweeps, on
 *   vectors of c entries. R^T Wr = U' gives R = Wr U'^T: Y = Q [Wr D U'^T z; 0] (k <= NQ) or
 *   U' D Wr^T (Q^T z)[0:c] (k > NQ).
 * No singular value is divided by, and no rank cutoff is needed: every term is bounded by
 * 1 / (2 lambda). sigma = min_l sigma_l; lambda^2 = DAMPING_LAMBDA_MAX^2 (1 - (sigma /
 * DAMPING_THRESHOLD)^2) for sigma < DAMPING_THRESHOLD. Returns UNDAMPED, Y untouched, when sigma
 * >= DAMPING_THRESHOLD (lambda = 0) or k = 0. Called only where qr_map's bound did not prove
 * sigma >= DAMPING_THRESHOLD.
 */
static NOINLINE int damped_apply_map(const real *J, const selection *sel, const real *X, int ncols, real *Y)
{
  /* U holds A: r x c with c <= 2, or c x c */
  enum { U_SIZE = MINDIM * MINDIM > 2 * MAXDIM ? MINDIM * MINDIM : 2 * MAXDIM };
  real G[NT * NT], C[MAXDIM * MINDIM], tau[MINDIM], z[MAXDIM], d[MINDIM];
  real U[U_SIZE], Wr[MINDIM * MINDIM], norm2[MINDIM]; /* the Jacobi SVD of A */
  int order[NT]; /* row a of C's B is row order[a] of G J */
  const real threshold = (real)HG_DAMPING_THRESHOLD, lambda_max = (real)HG_DAMPING_LAMBDA_MAX;
  const int diagonal = sel->k >= 0, k = diagonal ? selected_count(sel) : selection_basis(sel->S, G);
  if (k == 0) return UNDAMPED;
  const int wide = k <= NQ, r = wide ? NQ : k, c = wide ? k : NQ, direct = MINDIM <= 2 || c <= 2;
  const int row_step = wide ? 1 : MINDIM, column_step = wide ? MINDIM : 1; /* B (a, j) in C */
  for (int l = 0; l < MINDIM; ++l) tau[l] = 0; /* householder_qr sets every entry read (as qr_map_rows) */
  for (int a = 0; a < k; ++a) { /* C = B^T (wide) or B; for a 0/1 diagonal S the selected rows of J */
    order[a] = a;
    for (int j = 0; j < NQ; ++j) {
      real b = diagonal ? J[sel->rows[a] * NQ + j] : 0;
      for (int i = 0; i < NT && !diagonal; ++i) b += G[a * NT + i] * J[i * NQ + j];
      C[a * row_step + j * column_step] = b;
    }
  }
  int status;
  if (direct) {
    for (int i = 0; i < r; ++i) /* U = C (r x c, row stride c) */
      for (int j = 0; j < c; ++j) U[i * c + j] = C[i * MINDIM + j];
    jacobi_sweeps(U, r, c, U, Wr, norm2, 1);
    status = HG_OK;
  } else {
    for (int a = 0; a < k && wide; ++a) { /* |B's rows|^2 (k <= MINDIM) */
      norm2[a] = 0;
      for (int j = 0; j < NQ; ++j) norm2[a] += C[j * MINDIM + a] * C[j * MINDIM + a];
    }
    for (int a = 0; a < k && wide; ++a) { /* B's rows by decreasing norm (exact: a permutation) */
      int largest = a;
      for (int b = a + 1; b < k; ++b)
        if (norm2[b] > norm2[largest]) largest = b;
      const real swap_norm = norm2[a];
      const int swap_row = order[a];
      norm2[a] = norm2[largest];
      norm2[largest] = swap_norm;
      order[a] = order[largest];
      order[largest] = swap_row;
      for (int j = 0; j < NQ; ++j) {
        const real t = C[j * MINDIM + a];
        C[j * MINDIM + a] = C[j * MINDIM + largest];
        C[j * MINDIM + largest] = t;
      }
    }
    householder_qr(C, r, c, MINDIM, 1, tau); /* C by rows, row stride MINDIM */
    for (int i = 0; i < c; ++i) /* U = R^T (c x c, row stride c) */
      for (int j = 0; j < c; ++j) U[i * c + j] = j <= i ? C[j * MINDIM + i] : 0;
    status = jacobi_svd(U, c, c, U, Wr, norm2);
  }
  if (status != HG_OK) {
    zero(Y, NQ * ncols);
    return status;
  }
  real smallest = norm2[0];
  for (int l = 1; l < c; ++l)
    if (norm2[l] < smallest) smallest = norm2[l];
  const real ratio = hg_sqrt(smallest) / threshold;
  if (!(ratio < 1)) return UNDAMPED;
  const real lambda2 = lambda_max * lambda_max * (1 - ratio * ratio);
  /* d = D left^T z, then z = right d: left and right are Wr and U' as above, with left_rows and
     right_rows rows (row stride c) */
  const real *const left = direct == wide ? Wr : U, *const right = direct == wide ? U : Wr;
  const int left_rows = direct && !wide ? k : c, right_rows = direct && wide ? r : c;
  /* Applied, not formed: a NQ x NT matrix more would push the Panda's worst Cortex-M7 stack
     (closed_loop) past 4 KiB. */
  for (int col = 0; col < ncols; ++col) {
    for (int a = 0; a < k; ++a) { /* z = G x: the selected rows of x for a 0/1 diagonal S */
      z[a] = diagonal ? X[sel->rows[order[a]] * ncols + col] : 0;
      for (int i = 0; i < NT && !diagonal; ++i) z[a] += G[order[a] * NT + i] * X[i * ncols + col];
    }
    if (!direct && !wide) apply_reflectors_transposed(C, r, c, MINDIM, 1, tau, z); /* z[0:c] = (Q^T z)[0:c] */
    for (int l = 0; l < c; ++l) {
      const real denominator = norm2[l] + lambda2;
      real dot = 0;
      for (int a = 0; a < left_rows; ++a) dot += left[a * c + l] * z[a];
      d[l] = denominator > 0 ? dot / denominator : 0; /* 0: a zero column, lambda_max = 0 (-D) */
    }
    for (int i = 0; i < right_rows; ++i) {
      real y = 0;
      for (int l = 0; l < c; ++l) y += right[i * c + l] * d[l];
      z[i] = y;
    }
    if (!direct && wide) {
      for (int i = c; i < r; ++i) z[i] = 0;
      apply_reflectors(C, r, c, MINDIM, 1, tau, z); /* z = Q [Wr D U'^T z; 0] */
    }
    for (int j = 0; j < NQ; ++j) Y[j * ncols + col] = z[j];
  }
  return HG_OK;
}

/* Y (NQ x ncols) = P X, P the map of the formulation: the QR fast path, else the SVD path;
   DAMPED: MIN_NORM's fast path where the QR's bound proves sigma_min >= DAMPING_THRESHOLD (no
   SVD), else the damped map where lambda > 0 and MIN_NORM's map where it is 0. */
static ALWAYS_INLINE int apply_map(const real *J, const selection *sel, int formulation, const real *X,
                                   int ncols, real *Y)
{
  if (formulation == HG_DAMPED) {
    if (qr_map(J, sel, HG_DAMPED, X, ncols, Y)) return HG_OK; /* sigma_min proven >= threshold */
    int status = damped_apply_map(J, sel, X, ncols, Y);
    if (status != UNDAMPED) return status;
    formulation = HG_MIN_NORM;
  }
  if (qr_map(J, sel, formulation, X, ncols, Y)) return HG_OK;
  return svd_apply_map(J, sel->S, formulation, X, ncols, Y);
}

/* The identity, for P = P I. */
static const real IDENTITY[NT * NT] = HG_IDENTITY;

/* P (NQ x NT) of the formulation: the QR fast path (P = P I), else the SVD path. */
static int projection_map(const real *J, const selection *sel, int formulation, real *P)
{
  if (formulation == HG_DAMPED) { /* not through apply_map: that would add svd_apply_map's frame */
    if (qr_map(J, sel, HG_DAMPED, IDENTITY, NT, P)) return HG_OK; /* sigma_min proven >= threshold */
    int status = damped_apply_map(J, sel, IDENTITY, NT, P);
    if (status != UNDAMPED) return status;
    formulation = HG_MIN_NORM;
  }
  if (qr_map(J, sel, formulation, IDENTITY, NT, P)) return HG_OK;
  return svd_projection_map(J, sel->S, formulation, P);
}
