/*
 * api.c -- the public functions of <arm>.h (HG_API(name) is <arm>_name): argument checks,
 * then the kernels and the routines above.
 */
#include "runtime.h"

int HG_API(fk)(const real q[NQ], real T[16])
{
  if (!q || !T) return HG_ERR_NULL;
  zero(T, 16);
  if (!all_finite(q, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(fk)(q, T);
  return finish(HG_OK, T, 16);
}

int HG_API(jacobian)(const real q[NQ], real J[NT * NQ])
{
  if (!q || !J) return HG_ERR_NULL;
  zero(J, NT * NQ);
  if (!all_finite(q, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(jacobian)(q, J);
  return finish(HG_OK, J, NT * NQ);
}

int HG_API(inertia)(const real q[NQ], real M[NQ * NQ])
{
  if (!q || !M) return HG_ERR_NULL;
  zero(M, NQ * NQ);
  if (!all_finite(q, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(inertia)(q, M);
  return finish(HG_OK, M, NQ * NQ);
}

int HG_API(gravity)(const real q[NQ], real g[NQ])
{
  if (!q || !g) return HG_ERR_NULL;
  zero(g, NQ);
  if (!all_finite(q, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(gravity)(q, g);
  return finish(HG_OK, g, NQ);
}

int HG_API(coriolis)(const real q[NQ], const real qd[NQ], real c[NQ])
{
  if (!q || !qd || !c) return HG_ERR_NULL;
  zero(c, NQ);
  if (!all_finite(q, NQ) || !all_finite(qd, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(coriolis)(q, qd, c);
  return finish(HG_OK, c, NQ);
}

int HG_API(forward_dynamics)(const real q[NQ], const real qd[NQ], const real tau[NQ], real qdd[NQ])
{
  real M[NQ * NQ], c[NQ], g[NQ], rhs[NQ];
  if (!q || !qd || !tau || !qdd) return HG_ERR_NULL;
  zero(qdd, NQ);
  if (!all_finite(q, NQ) || !all_finite(qd, NQ) || !all_finite(tau, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(inertia)(q, M);
  HG_KERNEL(coriolis)(q, qd, c);
  HG_KERNEL(gravity)(q, g);
  for (int i = 0; i < NQ; ++i) rhs[i] = tau[i] - c[i] - g[i];
  int status = cholesky(M);
  if (status == HG_OK) cholesky_solve(M, rhs, qdd);
  return finish(status, qdd, NQ);
}

int HG_API(pose_error)(const real q[NQ], const real T_des[16], real xe[NT])
{
  real T[16];
  if (!q || !T_des || !xe) return HG_ERR_NULL;
  zero(xe, NT);
  if (!all_finite(q, NQ) || !all_finite(T_des, 16)) return HG_ERR_NONFINITE;
  HG_KERNEL(fk)(q, T);
  pose_error_of(T, T_des, xe);
  return finish(HG_OK, xe, NT);
}

int HG_API(joint_error)(const real q[NQ], const real S[NT * NT], const real xe[NT], int formulation,
                        real theta_es[NQ])
{
  real J[NT * NQ];
  if (!q || !S || !xe || !theta_es) return HG_ERR_NULL;
  zero(theta_es, NQ);
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT) || !all_finite(xe, NT)) return HG_ERR_NONFINITE;
  selection sel;
  int status = check_request(S, formulation, &sel);
  if (status != HG_OK) return status;
  HG_KERNEL(jacobian)(q, J);
  status = apply_map(J, &sel, formulation, xe, 1, theta_es);
  return finish(status, theta_es, NQ);
}

/*
 * tau += M(q) thetadd_ff, thetadd_ff the third column of theta (NQ x 3): the desired task
 * acceleration through the formulation's map, so it acts only in the position-controlled
 * directions. A zero term is not added: adding +0 would turn a -0 of tau into +0, and with
 * xdd_des = 0 tau must be controller_step's bit for bit. Apart (NOINLINE) so that the kernel's
 * frame does not sit under the map's.
 */
static NOINLINE void feed_forward_torque(const real *q, const real *theta, real *tau)
{
  real thetadd[NQ], ff[NQ];
  for (int k = 0; k < NQ; ++k) thetadd[k] = theta[3 * k + 2];
  HG_KERNEL(inertia_times)(q, thetadd, ff); /* M thetadd without forming M: O(NQ) per body */
  for (int j = 0; j < NQ; ++j)
    if (ff[j] != 0) tau[j] += ff[j];
}

/*
 * The law of hybrid_step with the request checked (sel) and the inputs finite, into tau (zero on
 * entry): tau = kp.theta_es + kv.thetad_es + g(q) + J^T (I - S) w, w = f_des + kf.(f_des - f).
 * The sampled controller (controller.c) adds four terms, each NULL for hybrid_step, where the
 * compiler drops them: xd_des, the desired task velocity (the velocity column is then
 * -(J qd - xd_des), which for xd_des = +0 is -J qd bit for bit, signed zeros included); xdd_des,
 * the desired task acceleration, mapped as a third column into thetadd_ff and fed forward as
 * M(q) thetadd_ff (feed_forward_torque); z, added to w; kd, w -= kd.((I - S) J qd).
 */
static ALWAYS_INLINE int hybrid_law(const real *q, const real *qd, const real *T_des, const real *xd_des,
                                    const real *xdd_des, const real *S, const selection *sel, const real *f,
                                    const real *f_des, const real *kp, const real *kv, const real *kf,
                                    const real *z, const real *kd, int formulation, real *tau)
{
  real T[16], J[NT * NQ], g[NQ], xe[NT], errors[NT * 3], theta[NQ * 3], v[NT], fs[NT], fsel[NT];
  const int ncols = xdd_des ? 3 : 2; /* the columns mapped: xe, the velocity error, xdd_des */
  HG_KERNEL(control_terms)(q, T, J, g);
  pose_error_of(T, T_des, xe);
  /* Columns: pose error, velocity error -J qd (fixed target). Fused here rather than a matvec
     into a separate array, which would be one more pass over memory. MIN_NORM with a 0/1
     diagonal S reads only the selected rows (the map's other columns are exactly zero, on
     both paths), so the others' velocity is set to 0 (unless kd needs it): computed and
     dropped, which costs less than a branch per row, and an overflow in a row not read stays
     out of the result. */
  const unsigned keep = formulation == HG_MIN_NORM && sel->k >= 0 && !kd ? sel->mask : ~0u;
  for (int i = 0; i < NT; ++i) {
    real velocity = 0;
    for (int j = 0; j < NQ; ++j) velocity += J[i * NQ + j] * qd[j];
    v[i] = keep >> i & 1 ? velocity : 0;
    errors[ncols * i] = xe[i];
    errors[ncols * i + 1] = xd_des ? -(v[i] - xd_des[i]) : -v[i];
    if (xdd_des) errors[3 * i + 2] = xdd_des[i];
  }
  /* theta_es, thetad_es (and thetadd_ff) as columns: the map acts on each column alone, so the
     first two are the same bits with or without the third. */
  int status = apply_map(J, sel, formulation, errors, ncols, theta);
  if (status != HG_OK) return status;
  for (int j = 0; j < NQ; ++j) tau[j] = kp[j] * theta[ncols * j] + kv[j] * theta[ncols * j + 1] + g[j];
  if (xdd_des) feed_forward_torque(q, theta, tau);
  /* Force part: J^T (I - S) w; for a 0/1 diagonal S, (I - S) keeps the rows with S_ii = 0
     (where ((I - S) J qd)_i = v_i), and only those rows of J^T are added. */
  if (sel->k >= 0) {
    for (int i = 0; i < NT; ++i) {
      if (sel->mask >> i & 1) continue;
      real force = f_des[i] + kf[i] * (f_des[i] - f[i]);
      if (z) force += z[i];
      if (kd) force -= kd[i] * v[i];
      for (int j = 0; j < NQ; ++j) tau[j] += J[i * NQ + j] * force;
    }
    return finish(HG_OK, tau, NQ);
  }
  for (int i = 0; i < NT; ++i) fs[i] = f_des[i] + kf[i] * (f_des[i] - f[i]);
  if (z)
    for (int i = 0; i < NT; ++i) fs[i] += z[i];
  if (kd) {
    matvec(S, v, fsel, NT, NT);
    for (int i = 0; i < NT; ++i) fs[i] -= kd[i] * (v[i] - fsel[i]);
  }
  matvec(S, fs, fsel, NT, NT);
  for (int i = 0; i < NT; ++i) fsel[i] = fs[i] - fsel[i];
  for (int j = 0; j < NQ; ++j) {
    real force = 0;
    for (int i = 0; i < NT; ++i) force += J[i * NQ + j] * fsel[i];
    tau[j] += force;
  }
  return finish(HG_OK, tau, NQ);
}

int HG_API(hybrid_step)(const real q[NQ], const real qd[NQ], const real T_des[16], const real S[NT * NT],
                        const real f[NT], const real f_des[NT], const real kp[NQ], const real kv[NQ],
                        const real kf[NT], int formulation, real tau[NQ])
{
  if (!q || !qd || !T_des || !S || !f || !f_des || !kp || !kv || !kf || !tau) return HG_ERR_NULL;
  zero(tau, NQ);
  /* One test of the sum over every input (any NaN or infinity makes it NaN): the per-array
     tests' branches cost the real-time path more than the additions. S is read first: a 0/1
     diagonal S is finite (diagonal_selection), so only another S needs the test. */
  selection sel;
  read_selection(S, &sel);
  real sum[2] = { 0, 0 };
  add_nonfinite(sum, q, NQ);
  add_nonfinite(sum, qd, NQ);
  add_nonfinite(sum, T_des, 16);
  if (sel.k < 0) add_nonfinite(sum, S, NT * NT);
  add_nonfinite(sum, f, NT);
  add_nonfinite(sum, f_des, NT);
  add_nonfinite(sum, kp, NQ);
  add_nonfinite(sum, kv, NQ);
  add_nonfinite(sum, kf, NT);
  if (sum[0] + sum[1] != 0) return HG_ERR_NONFINITE;
  int status = check_read_request(formulation, &sel);
  if (status != HG_OK) return status;
  return hybrid_law(q, qd, T_des, 0, 0, S, &sel, f, f_des, kp, kv, kf, 0, 0, formulation, tau);
}

int HG_API(closed_loop)(const real q[NQ], const real S[NT * NT], const real kp[NQ], const real kv[NQ],
                        int formulation, real A[NS * NS])
{
  if (!q || !S || !kp || !kv || !A) return HG_ERR_NULL;
  zero(A, NS * NS);
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT) || !all_finite(kp, NQ) || !all_finite(kv, NQ))
    return HG_ERR_NONFINITE;
  real L[NQ * NQ];
  selection sel;
  int status = check_request(S, formulation, &sel);
  if (status == HG_OK) status = inertia_factor(q, L);
  if (status == HG_OK) status = closed_loop_matrix(q, &sel, kp, kv, formulation, L, A);
  return finish(status, A, NS * NS);
}

int HG_API(eigvals)(const real A[NS * NS], real re[NS], real im[NS])
{
  real a[NS * NS];
  if (!A || !re || !im) return HG_ERR_NULL;
  zero(re, NS);
  zero(im, NS);
  if (!all_finite(A, NS * NS)) return HG_ERR_NONFINITE;
  for (int i = 0; i < NS * NS; ++i) a[i] = A[i];
  int status = eigenvalues_of_state_matrix(a, re, im);
  if (status == HG_OK && (!all_finite(re, NS) || !all_finite(im, NS))) status = HG_ERR_NONFINITE;
  if (status != HG_OK) {
    zero(re, NS);
    zero(im, NS);
  }
  return status;
}

static int poles_checked(const real *q, const real *S, const real *kp, const real *kv, int formulation,
                         real *re, real *im, int *n_structural, real *margin)
{
  zero(re, NS);
  zero(im, NS);
  *n_structural = 0;
  *margin = 0;
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT) || !all_finite(kp, NQ) || !all_finite(kv, NQ))
    return HG_ERR_NONFINITE;
  real L[NQ * NQ], T[NQ * NQ];
  selection sel;
  int status = check_request(S, formulation, &sel);
  if (status == HG_OK) status = inertia_factor(q, L);
  if (status == HG_OK) status = selected_map(q, &sel, formulation, T);
  if (status == HG_OK) status = closed_loop_poles(T, L, kp, kv, re, im, n_structural, margin);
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

int HG_API(poles)(const real q[NQ], const real S[NT * NT], const real kp[NQ], const real kv[NQ],
                  int formulation, real re[NS], real im[NS], int *n_structural, real *margin)
{
  if (!q || !S || !kp || !kv || !re || !im || !n_structural || !margin) return HG_ERR_NULL;
  return poles_checked(q, S, kp, kv, formulation, re, im, n_structural, margin);
}

int HG_API(poles_batch)(int n, const real q[], const real S[NT * NT], const real kp[NQ], const real kv[NQ],
                        int formulation, real re[], real im[], int n_structural[], real margin[],
                        int status[])
{
  int first = HG_OK;
  if (!q || !S || !kp || !kv || !re || !im || !n_structural || !margin || !status) return HG_ERR_NULL;
  for (int i = 0; i < n; ++i) {
    status[i] = poles_checked(q + i * NQ, S, kp, kv, formulation, re + i * NS, im + i * NS, n_structural + i,
                              margin + i);
    if (first == HG_OK) first = status[i];
  }
  return first;
}

static int bounds_checked(const real *q, const real *S, int formulation, real *lo, real *hi)
{
  *lo = *hi = 0;
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT)) return HG_ERR_NONFINITE;
  selection sel;
  int status = check_request(S, formulation, &sel);
  if (status == HG_OK) status = condition_bounds(q, &sel, formulation, lo, hi);
  if (status == HG_OK && (!isfinite(*lo) || !isfinite(*hi))) status = HG_ERR_NONFINITE;
  if (status != HG_OK) *lo = *hi = 0;
  return status;
}

int HG_API(sufficient_condition)(const real q[NQ], const real S[NT * NT], int formulation, real *lo, real *hi)
{
  if (!q || !S || !lo || !hi) return HG_ERR_NULL;
  return bounds_checked(q, S, formulation, lo, hi);
}

int HG_API(sufficient_condition_batch)(int n, const real q[], const real S[NT * NT], int formulation,
                                       real lo[], real hi[], int status[])
{
  int first = HG_OK;
  if (!q || !S || !lo || !hi || !status) return HG_ERR_NULL;
  for (int i = 0; i < n; ++i) {
    status[i] = bounds_checked(q + i * NQ, S, formulation, lo + i, hi + i);
    if (first == HG_OK) first = status[i];
  }
  return first;
}

/* Effort limit of each joint (N m, N; 0 = none). */
static const real EFFORT[NQ] = HG_EFFORT_LIMIT;

/* tau clamped in place to [-EFFORT, EFFORT] per joint (joints without a limit pass through);
   the number of joints clamped. */
static ALWAYS_INLINE int clamp_to_effort(real *tau)
{
  int clamped = 0;
  for (int i = 0; i < NQ; ++i) {
    const real limit = EFFORT[i];
    if (limit > 0 && hg_fabs(tau[i]) > limit) {
      tau[i] = tau[i] > 0 ? limit : -limit;
      ++clamped;
    }
  }
  return clamped;
}

int HG_API(saturate)(const real tau_in[NQ], real tau_out[NQ], int *n_clamped)
{
  real tau[NQ];
  if (!tau_in || !tau_out || !n_clamped) return HG_ERR_NULL;
  for (int i = 0; i < NQ; ++i) tau[i] = tau_in[i]; /* before zeroing: tau_out may be tau_in */
  zero(tau_out, NQ);
  *n_clamped = 0;
  if (!all_finite(tau, NQ)) return HG_ERR_NONFINITE;
  *n_clamped = clamp_to_effort(tau);
  for (int i = 0; i < NQ; ++i) tau_out[i] = tau[i];
  return HG_OK;
}

int HG_API(hold)(const real q[NQ], const real qd[NQ], const real kv[NQ], real tau[NQ])
{
  if (!q || !qd || !kv || !tau) return HG_ERR_NULL;
  zero(tau, NQ);
  if (!all_finite(q, NQ) || !all_finite(qd, NQ) || !all_finite(kv, NQ)) return HG_ERR_NONFINITE;
  HG_KERNEL(gravity)(q, tau);
  for (int i = 0; i < NQ; ++i) tau[i] -= kv[i] * qd[i];
  return finish(HG_OK, tau, NQ);
}

/* tau = N^T z = z - J^+ (J z) (J^+ J is symmetric); exactly 0 when J has full column rank,
   where N = I - J^+ J = 0. */
static NOINLINE int null_space_torque(const real *q, const real *z, real *tau)
{
  real J[NT * NQ], Jp[NQ * NT], v[NT], w[NQ];
  int rank;
  HG_KERNEL(jacobian)(q, J);
  int status = pinv(J, NT, NQ, Jp, &rank);
  if (status != HG_OK || rank == NQ) return status;
  matvec(J, z, v, NT, NQ);
  matvec(Jp, v, w, NQ, NT);
  for (int i = 0; i < NQ; ++i) tau[i] = z[i] - w[i];
  return HG_OK;
}

int HG_API(null_space)(const real q[NQ], const real qd[NQ], const real q_rest[NQ], const real kr[NQ],
                       const real kn[NQ], real tau[NQ])
{
  real z[NQ];
  if (!q || !qd || !q_rest || !kr || !kn || !tau) return HG_ERR_NULL;
  zero(tau, NQ);
  if (!all_finite(q, NQ) || !all_finite(qd, NQ) || !all_finite(q_rest, NQ) || !all_finite(kr, NQ) ||
      !all_finite(kn, NQ))
    return HG_ERR_NONFINITE;
  for (int i = 0; i < NQ; ++i) z[i] = kr[i] * (q_rest[i] - q[i]) - kn[i] * qd[i];
  return finish(null_space_torque(q, z, tau), tau, NQ);
}
