/*
 * A 1 kHz hybrid position/force control loop for any generated arm, written once against the
 * prefix-free names of hybridgen_arm.h (HG_NQ, hg_hybrid_step, ...), so the same file builds
 * with whichever generated folder ARM_DIR names (Makefile or CMakeLists.txt beside this file).
 * The "robot" is the library's own forward dynamics, integrated with semi-implicit Euler at the
 * control rate, so the program runs anywhere.
 *
 * Task: from a fixed start (0.5 rad or m on every joint, -1.0 on the fourth), hold every task
 * row but the first at its initial value (position-controlled) while pushing with 5 N (or N m) along the
 * first (force-controlled). Free space: nothing pushes back, so the arm moves along that row,
 * and the program reports how well the other rows were held meanwhile.
 *
 * Gains: the same on every joint, kp = w^2 m and kv = 2 w m with w = 50 rad/s and
 * m = 1 / trace(M^-1) at the start, a lower bound on the smallest eigenvalue of the inertia M:
 * then M^-1 kv stays below 2 w = 100 /s in every direction, far inside the limit 2 / dt of a
 * 1 kHz loop, for a 2-link toy and a 7-joint arm alike. (M^-1 e_i is the forward dynamics at
 * rest under tau = g + e_i.)
 *
 * The controller: hg_controller, the sampled controller with its state (the header's "The
 * controller"), configured once with S, the gains, the formulation and the period (every
 * remedy off: zero in the configuration), then stepped once per tick with a desired task
 * velocity of zero (a set-point). A rate limit or a force filter is one field of the
 * configuration (dtau_max, tau_f).
 *
 * Errors: every failed call is printed with its status name. When the controller's step fails,
 * the tick applies the header's safe fallback instead, hg_hold: gravity compensation with joint
 * damping, tau = g(q) - kv.qd, which brings the arm to rest where it is (zero torque if even
 * that fails, on a non-finite q or qd); the controller is then unseeded and starts afresh.
 * The program exits with status 1 if any call failed. `control_loop --bad-selection-at N`
 * asks for an invalid selection matrix at tick N, a run-time change (hg_controller_configure)
 * that is refused: the controller runs on with its configuration.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hybridgen_arm.h"

typedef hg_real real;

enum { TICKS = 200 }; /* 0.2 s at 1 kHz */
static const real DT = (real)0.001;
static const real OMEGA = 50; /* rad/s, the closed loop's bandwidth */

static int failures = 0;

/* Print a failed call; returns the status (non-zero) or 0. */
static int report(const char *call, int tick, int status)
{
  if (status == HG_OK) return 0;
  ++failures;
  printf("tick %d: %s failed: %s (%d)\n", tick, call, HG_STATUS_NAME(status), status);
  return status;
}

int main(int argc, char **argv)
{
  real q[HG_NQ], qd[HG_NQ] = { 0 }, tau[HG_NQ], qdd[HG_NQ], g[HG_NQ], T_des[16], xe[HG_NT];
  real xd_des[HG_NT] = { 0 }, f[HG_NT] = { 0 }, f_des[HG_NT] = { 0 };
  static hg_controller_config config, bad_config; /* zero: every remedy off */
  static hg_controller ctl;
  real worst = 0, trace = 0;
  int bad_tick = argc == 3 && strcmp(argv[1], "--bad-selection-at") == 0 ? atoi(argv[2]) : -1;
  /* 0.5 rad (or m) on every joint, and -1.0 on the fourth, which bends a Panda-like elbow
     into its range: a generic start, not singular for the bundled arms. */
  for (int i = 0; i < HG_NQ; ++i) q[i] = (real)(i == 3 ? -1.0 : 0.5);
  for (int i = 1; i < HG_NT; ++i) config.S[i * HG_NT + i] = 1; /* row 0 force-, the others position-controlled */
  f_des[0] = 5;
  if (report("fk", -1, hg_fk(q, T_des)) || report("gravity", -1, hg_gravity(q, g))) return 1;
  for (int i = 0; i < HG_NQ; ++i) { /* trace(M^-1): sum of (M^-1 e_i)_i */
    for (int j = 0; j < HG_NQ; ++j) tau[j] = g[j] + (real)(i == j);
    if (report("forward_dynamics", -1, hg_forward_dynamics(q, qd, tau, qdd))) return 1;
    trace += qdd[i];
  }
  for (int i = 0; i < HG_NQ; ++i) {
    config.kp[i] = OMEGA * OMEGA / trace;
    config.kv[i] = 2 * OMEGA / trace;
  }
  config.formulation = HG_MIN_NORM;
  config.period = DT;
  bad_config = config;
  for (int i = 0; i < HG_NT * HG_NT; ++i) bad_config.S[i] = (real)0.5; /* not idempotent */
  if (report("controller_init", -1, hg_controller_init(&ctl, &config))) return 1;
  for (int tick = 0; tick < TICKS; ++tick) {
    if (tick == bad_tick) report("controller_configure", tick, hg_controller_configure(&ctl, &bad_config));
    if (report("controller_step", tick, hg_controller_step(&ctl, q, qd, T_des, xd_des, f, f_des, tau)))
      report("hold", tick, hg_hold(q, qd, config.kv, tau)); /* the header's fallback; tau is zero if even it fails */
    if (report("forward_dynamics", tick, hg_forward_dynamics(q, qd, tau, qdd))) return 1; /* the simulation itself */
    for (int i = 0; i < HG_NQ; ++i) {
      qd[i] += DT * qdd[i];
      q[i] += DT * qd[i];
    }
    if (report("pose_error", tick, hg_pose_error(q, T_des, xe))) continue;
    for (int i = 1; i < HG_NT; ++i)
      if (fabs((double)xe[i]) > worst) worst = (real)fabs((double)xe[i]);
  }
  printf("%s, %d joints: after 0.2 s, task row 0 moved %.4f (m or rad); largest error of the "
         "position-controlled rows %.2e\n", HG_ARM_NAME, HG_NQ, -(double)xe[0], (double)worst);
  return failures ? 1 : 0;
}
