/*
 * harness.c -- hybridgen's numeric C runtime (templates/runtime/) compiled on its own, at the
 * sizes of one configuration, for tests/test_runtime.py.
 *
 * rt.h and hg_config.h are rendered by hybridgen.emit.runtime_header for a stand-in arm "rt" of
 * NQ joints and NT task rows; the runtime files are included as they are (every routine is
 * static, as in a generated <arm>.c). Each rt_test_* function is a thin non-static wrapper,
 * for ctypes, that adds nothing to the numerics. Every runtime routine included is referenced
 * (the strict flags reject an unused static function). -DRT_TEST_MAPS_ONLY leaves out
 * cholesky.c, eigen.c and zoh.c, which depend on NQ alone, for the builds that vary NT (faster).
 */
#include "rt.h"

#include "runtime.h"

#include "linalg.c"
#include "svd.c"
#include "maps.c"
#include "pose.c"
#if !RT_TEST_MAPS_ONLY
#include "cholesky.c"
#include "eigen.c"
#include "zoh.c"
#endif

/* The sizes this library was built for, so that the test can check it loaded the right one. */
int rt_test_nq(void)
{
  return NQ;
}

int rt_test_nt(void)
{
  return NT;
}

int rt_test_real_size(void)
{
  return (int)sizeof(real);
}

int rt_test_all_finite(const real *x, int n)
{
  return all_finite(x, n);
}

void rt_test_matvec(const real *A, const real *x, real *y, int n, int m)
{
  matvec(A, x, y, n, m);
}

int rt_test_jacobi_svd(const real *A, int m, int n, real *U, real *V, real *norm2)
{
  return jacobi_svd(A, m, n, U, V, norm2);
}

int rt_test_pinv(const real *A, int m, int n, real *Ap, int *rank)
{
  return pinv(A, m, n, Ap, rank);
}

/* check_selection, then projection_map (the dispatch of the product: QR fast path, else SVD). */
int rt_test_projection_map(const real *J, const real *S, int formulation, real *P)
{
  selection sel;
  int status = check_selection(S, &sel);
  if (status != HG_OK) return status;
  return projection_map(J, &sel, formulation, P);
}

/* check_selection, then apply_map: Y (NQ x ncols) = P X. */
int rt_test_apply_map(const real *J, const real *S, int formulation, const real *X, int ncols, real *Y)
{
  selection sel;
  int status = check_selection(S, &sel);
  if (status != HG_OK) return status;
  return apply_map(J, &sel, formulation, X, ncols, Y);
}

/* The QR fast path alone (ORIGINAL, MIN_NORM, or DAMPED: MIN_NORM's map where the QR's bound
   proves sigma_min >= DAMPING_THRESHOLD): 1 if taken (P written), 0 if J is too ill-conditioned
   for it (or, for DAMPED, not proven above the threshold), or a check_selection error. */
int rt_test_qr_map(const real *J, const real *S, int formulation, real *P)
{
  selection sel;
  int status = check_selection(S, &sel);
  if (status != HG_OK) return status;
  return qr_map(J, &sel, formulation, IDENTITY, NT, P);
}

/* The SVD path alone (ORIGINAL or MIN_NORM). */
int rt_test_svd_projection_map(const real *J, const real *S, int formulation, real *P)
{
  return svd_projection_map(J, S, formulation, P);
}

/* The damped map alone: HG_OK, UNDAMPED (1, lambda = 0: P untouched) or an error. */
int rt_test_damped_map(const real *J, const real *S, real *P)
{
  selection sel;
  int status = check_selection(S, &sel);
  if (status != HG_OK) return status;
  return damped_apply_map(J, &sel, IDENTITY, NT, P);
}

void rt_test_rotation_log(const real *R, real *w)
{
  rotation_log(R, w);
}

void rt_test_rotation_angle(const real *s, const real *c, real *angle, int n)
{
  for (int i = 0; i < n; ++i) angle[i] = rotation_angle(s[i], c[i]);
}

void rt_test_pose_error(const real *T, const real *T_des, real *xe)
{
  pose_error_of(T, T_des, xe);
}

#if !RT_TEST_MAPS_ONLY
int rt_test_cholesky(real *M)
{
  return cholesky(M);
}

void rt_test_cholesky_solve(const real *L, const real *b, real *x)
{
  cholesky_solve(L, b, x);
}

int rt_test_zero_order_hold(const real *K, int r, const real *T, real *E)
{
  return zero_order_hold(K, r, *T, E);
}

int rt_test_eigenvalues_of_order(real *a, int n, real *re, real *im)
{
  return eigenvalues_of_order(a, n, re, im);
}

int rt_test_eigenvalues_of_state_matrix(real *a, real *re, real *im)
{
  return eigenvalues_of_state_matrix(a, re, im);
}
#endif
