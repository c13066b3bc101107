/*
 * A 1 kHz hybrid position/force control loop for any generated arm, written once against the
 * prefix-free names of hybridgen_arm.h (HG_NQ, hg_hybrid_step, ...), so the same file builds
 * with whichever generated folder ARM_DIR names (Makefile or CMakeLists.txt beside this file).
 * The "robot" is the library's own forward dynamics, the torque held over each period (a
 * zero-order hold) and the plant integrated with semi-implicit Euler at SUBSTEPS times the
 * control rate, so the program runs anywhere and what it shows is the sampled controller's
 * doing: integrated once per period, the integrator alone made a stiff loop diverge (a
 * critically damped mode beyond |s| dt = 0.83, where the hold allows 1.0).
 *
 * Task: from a fixed start (0.5 rad or m on every joint, -1.0 on the fourth, moved into the
 * middle 80 % of a joint's range where it has limits), hold every task row but the first at
 * its initial value (position-controlled) while pushing along the first (force-controlled)
 * with m0 * ACCEL, the force that would accelerate the free tool at ACCEL = 1 m/s^2 (rad/s^2),
 * m0 = 1 / (J M^-1 J^T)_00 its apparent mass along that row: a light arm is not thrown across
 * the room, a heavy one still moves. Free space: nothing pushes back, so the tool moves along
 * that row, and the program reports how far and how well the other rows were held meanwhile
 * (x, y, z in m; rx, ry, rz in rad; a kind the task does not hold is not printed). More held
 * rows than joints cannot all be held at once: the program says so before the run.
 *
 * Gains: the same kp and kv on every joint, as stiff as the period allows. With equal joint
 * gains the closed loop of eq. 19 is M qdd = -T (kp q + kv qd), and M^-1 T has real
 * eigenvalues mu >= 0 (T is MIN_NORM's symmetric projector): each mode is s^2 + kv mu s +
 * kp mu = 0, stable for every kp, kv > 0, and the position loop's torque does no work along the
 * free motion (T n = 0 for the joint motion n that moves only the force row). Unequal gains (say kp_i proportional to M_ii) lose both: at this start they make the
 * Panda's and a Solo leg's loop unstable, and push a UR10's tool 0.27 m the wrong way along
 * the force row. hg_poles with kp = 1, kv = 0 gives +-i sqrt(mu); then kp = S_MAX^2 / mu_max
 * and kv = 2 S_MAX / mu_max damp the fastest mode critically at |s| = S_MAX = 200 1/s, the
 * slower ones less (their natural frequency is S_MAX sqrt(mu / mu_max)). |s| dt = 0.2 keeps
 * the loop well inside what a 1 kHz period allows: the zero-order hold lags by |s| dt / 2 =
 * 0.1 rad (6 degrees), and a critically damped mode under the hold is unstable only beyond
 * |s| dt = 0.98 with this plant (1.0 for the exact one; --gain-scale 10, |s| dt = 2, diverges).
 *
 * Verdict: the program exits with status 1 when the loop does not do what it claims: a pole
 * with a real part >= 0 (hg_poles' margin), a held row off by more than HELD_M = 1 cm
 * (position rows) or HELD_RAD = 0.05 rad (orientation rows) at any tick, or a tool that did not
 * move along the pushed row in the pushed direction. A correct run is off by at most 7 mm and
 * 0.021 rad on the bundled arms and on imported ones (UR5, UR10, SO-100, a Solo and an Alexander
 * leg; the arms whose inertia spreads most, mu_max / mu_min up to 2e4, are held worst, by their
 * slow modes), within the bounds by a factor 1.5 to 2.5; gains 10 times too soft (--gain-scale
 * 0.1) are off by 0.07 to 0.15 rad on the Panda, the UR10 and the SO-100. `--gain-scale X`
 * multiplies kp by X^2 and kv by X, to see it fail. The same gains on every joint damp the
 * slowest mode at sqrt(mu_min / mu_max) of critical whatever X (a mode of the continuous loop, as
 * hg_poles' margin; the 1 ms hold moves it little at |s| dt = 0.2; the gains line prints it, and a
 * held row's FAIL says so): a Tiago Pro arm with its torso lift (mu_max / mu_min = 6500, damping
 * ratio 0.012) is off by 11.7 mm and fails, and a PR2 arm with its lift (418, 0.049) by 10.6 mm;
 * without their lifts they hold within 4.2 and 2.2 mm. No gains equal on every joint do better
 * with every pole within |s| <= S_MAX: the fastest mode's roots bound kv <= S_MAX / mu_max +
 * kp / S_MAX and kp <= S_MAX^2 / mu_max, so this choice gives the slowest mode the largest
 * stiffness kp mu_min and decay rate kv mu_min / 2 (= S_MAX mu_min / mu_max) there are. Where
 * that mode is too slow, it is the law's limit, not the choice's: such an arm wants gains per
 * joint (hybridgen tune, GAINS= below), or its heaviest joint (a lift) out of the chain.
 *
 * Tuned gains: built with GAINS=path/to/gains.h (hybridgen tune's, hybridgen docs tune; the Makefile
 * and CMakeLists.txt pass it as HG_TUNED_GAINS_FILE), the loop takes kp, kv, kf, kd and the
 * formulation from the file's prefix-free names (HG_TUNED_KP, ...) instead of the uniform
 * gains above (and the force filter's tau_f where the file has one, HG_TUNED_TAU_F: tune
 * --force-filter), refuses to compile when its arrays do not have HG_NQ / HG_NT entries, and notes
 * a file that is infeasible or was tuned for another period or a delay (this loop applies the
 * torque in the tick it is computed), or for selections that do not include this loop's (force
 * along the first row, HG_TUNED_SELECTIONS). The task, the verdict and --gain-scale are the same.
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
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hybridgen_arm.h"

#ifdef HG_TUNED_GAINS_FILE
#include HG_TUNED_GAINS_FILE
/* C99's static assertion: an array of size -1 does not compile. */
#define ENTRIES(a) (sizeof(a) / sizeof((a)[0]))
typedef char gains_file_kp_needs_hg_nq_entries[ENTRIES(HG_TUNED_KP) == HG_NQ ? 1 : -1];
typedef char gains_file_kv_needs_hg_nq_entries[ENTRIES(HG_TUNED_KV) == HG_NQ ? 1 : -1];
typedef char gains_file_kf_needs_hg_nt_entries[ENTRIES(HG_TUNED_KF) == HG_NT ? 1 : -1];
typedef char gains_file_kd_needs_hg_nt_entries[ENTRIES(HG_TUNED_KD) == HG_NT ? 1 : -1];
#endif

typedef hg_real real;

enum { TICKS = 200, SUBSTEPS = 10 }; /* 0.2 s at 1 kHz; the plant integrated at 10 kHz */
static const real DT = (real)0.001;
static const double HELD_M = 0.01, HELD_RAD = 0.05; /* largest error of a held row (m, rad) */
static const double ACCEL = 1; /* m/s^2 (or rad/s^2), the free tool's acceleration under the push */

static int failures = 0;

/* Print a failed call; returns the status (non-zero) or 0. */
static int report(const char *call, int tick, int status)
{
  if (status == HG_OK) return 0;
  ++failures;
  printf("tick %d: %s failed: %s (%d)\n", tick, call, HG_STATUS_NAME(status), status);
  return status;
}

static const char USAGE[] = "usage: control_loop [--bad-selection-at TICK] [--gain-scale X]: TICK an integer >= 0, X a "
                            "number > 0";
static const char *const TASK_ROWS[HG_NT] = HG_TASK_ROW_NAMES; /* "x", ..., "rz" */

/* Task row i is an orientation row (rx, ry, rz: rad) or a position row (x, y, z: m). */
static int angular(int i) { return TASK_ROWS[i][0] == 'r'; }

/* " 1 m", " 1 m and 2 rad" or " 2 rad": one number per kind of row held (held[0]: position
   rows, m; held[1]: orientation rows, rad), so a task without orientation rows (x, y) prints
   no error in rad it could not have. */
static void print_per_kind(const int held[2], const double value[2], const char *format, const char *joint)
{
  if (held[0]) printf(format, value[0], "m");
  if (held[0] && held[1]) printf("%s", joint);
  if (held[1]) printf(format, value[1], "rad");
}

#ifdef HG_TUNED_GAINS_FILE
static void print_row(const char *name, const double *values, int n)
{
  printf("%s =", name);
  for (int i = 0; i < n; ++i) printf(" %.6g", values[i]);
}

/* This loop's S as tune's --selection writes it, "y,z:x": every row but the first position-,
   the first force-controlled (main's S), the rows in the task's order. */
static const char *this_selection(void)
{
  static char label[4 * HG_NT + 2]; /* "rz," per row, the ':' and the terminator */
  label[0] = '\0';
  for (int i = 1; i < HG_NT; ++i) {
    if (i > 1) strcat(label, ",");
    strcat(label, TASK_ROWS[i]);
  }
  strcat(label, ":");
  strcat(label, TASK_ROWS[0]);
  return label;
}

/* Whether this loop's S is one of the file's HG_TUNED_SELECTIONS ("x,y:z;y,z:x"): gains tuned
   for others (a finger's x,y:z) may fail here (push the tool the wrong way) without being wrong. */
static int tuned_for_this_selection(void)
{
  const char *label = this_selection(), *p = HG_TUNED_SELECTIONS;
  size_t n = strlen(label);
  for (;;) {
    const char *end = strchr(p, ';');
    size_t len = end ? (size_t)(end - p) : strlen(p);
    if (len == n && strncmp(p, label, n) == 0) return 1;
    if (!end) return 0;
    p = end + 1;
  }
}

/* The file's gains (kp times X^2, kv times X for --gain-scale X) and formulation into config;
   their poles' fastest |s| and margin; the line that says whose gains they are, and the notes
   where the file's setting is not this loop's. Returns 1 where a call failed, else 0. */
static int tuned_gains(hg_controller_config *config, double gain_scale, const real *q, double *fastest,
                       real *margin, int *n_structural)
{
  real re[HG_NS], im[HG_NS];
  double kp[HG_NQ], kv[HG_NQ]; /* the gains run, printed: the file's unless --gain-scale */
  for (int i = 0; i < HG_NQ; ++i) {
    kp[i] = HG_TUNED_KP[i] * gain_scale * gain_scale;
    kv[i] = HG_TUNED_KV[i] * gain_scale;
    config->kp[i] = (real)kp[i];
    config->kv[i] = (real)kv[i];
  }
  for (int i = 0; i < HG_NT; ++i) {
    config->kf[i] = (real)HG_TUNED_KF[i];
    config->kd[i] = (real)HG_TUNED_KD[i];
  }
#ifdef HG_TUNED_TAU_F
  config->tau_f = (real)HG_TUNED_TAU_F;
#endif
  config->formulation = HG_TUNED_FORMULATION;
  if (report("poles", -1, hg_poles(q, config->S, config->kp, config->kv, config->formulation, re, im,
                                   n_structural, margin)))
    return 1;
  for (int i = 0; i < HG_NS - *n_structural; ++i) {
    double s = sqrt((double)re[i] * re[i] + (double)im[i] * im[i]);
    if (s > *fastest) *fastest = s;
  }
  printf("%s, %d joints: the gains of %s (%s", HG_ARM_NAME, HG_NQ, HG_TUNED_GAINS_FILE,
         config->formulation == HG_MIN_NORM ? "min_norm" : config->formulation == HG_DAMPED ? "damped" : "original");
  if (gain_scale != 1)
    printf("; --gain-scale %g: the file's kp times %g, kv times %g", gain_scale, gain_scale * gain_scale, gain_scale);
  printf("): ");
  print_row("kp", kp, HG_NQ);
  print_row(", kv", kv, HG_NQ);
  print_row(", kf", HG_TUNED_KF, HG_NT);
  print_row(", kd", HG_TUNED_KD, HG_NT);
#ifdef HG_TUNED_TAU_F
  printf(", tau_f = %.6g s", (double)HG_TUNED_TAU_F);
#endif
  printf("; fastest pole %.1f 1/s (|s| dt = %.2f), margin %.3g 1/s\n", *fastest, *fastest * (double)DT,
         (double)*margin);
  if (!HG_TUNED_FEASIBLE) printf("note: the file says its gains are INFEASIBLE (see its comment)\n");
  /* DT may be a float: 1e-6 is far above its rounding, far below any other period's offset. */
  if (fabs(HG_TUNED_PERIOD / (double)DT - 1) > 1e-6)
    printf("note: tuned for a period of %g s, this loop's is %g s\n", (double)HG_TUNED_PERIOD, (double)DT);
  if (HG_TUNED_DELAY != 0)
    printf("note: tuned for a delay of %d period(s), this loop applies the torque at once\n", HG_TUNED_DELAY);
  if (!tuned_for_this_selection())
    printf("note: tuned for the selections %s (position:force), not this loop's %s\n", HG_TUNED_SELECTIONS,
           this_selection());
  return 0;
}
#else
/* The uniform gains into config (the top comment's "Gains"), their poles' fastest |s| and margin,
   and the line that prints them. Returns 1 where a call failed or no row is held, else 0. */
static int uniform_gains(hg_controller_config *config, double gain_scale, const real *q, double *fastest,
                         real *margin, int *n_structural, double slowest[2])
{
  static const double S_MAX = 200; /* 1/s, the fastest closed-loop pole: |s| dt = 0.2 */
  real re[HG_NS], im[HG_NS];
  double mu_max = 0, mu_min = 0;
  /* Gains, the same on every joint: kp = 1, kv = 0 first, whose poles are +-i sqrt(mu) for the
     eigenvalues mu of M^-1 T (T the formulation's map); then kp = S_MAX^2 m, kv = 2 S_MAX m with
     m = 1 / mu_max, which damps the fastest mode critically at |s| = S_MAX. */
  for (int i = 0; i < HG_NQ; ++i) config->kp[i] = 1;
  if (report("poles", -1, hg_poles(q, config->S, config->kp, config->kv, config->formulation, re, im,
                                   n_structural, margin)))
    return 1;
  for (int i = 0; i < HG_NS - *n_structural; ++i) {
    double mu = (double)im[i] * im[i];
    if (mu > mu_max) mu_max = mu;
    if (mu_min == 0 || mu < mu_min) mu_min = mu;
  }
  if (!(mu_max > 0)) {
    printf("FAIL: no task row is position-controlled at the start (T = 0)\n");
    return 1;
  }
  for (int i = 0; i < HG_NQ; ++i) {
    config->kp[i] = (real)(S_MAX * S_MAX * gain_scale * gain_scale / mu_max);
    config->kv[i] = (real)(2 * S_MAX * gain_scale / mu_max);
  }
  if (report("poles", -1, hg_poles(q, config->S, config->kp, config->kv, config->formulation, re, im,
                                   n_structural, margin)))
    return 1;
  for (int i = 0; i < HG_NS - *n_structural; ++i) {
    double s = sqrt((double)re[i] * re[i] + (double)im[i] * im[i]);
    if (s > *fastest) *fastest = s;
  }
  /* The slowest mode (mu_min): natural frequency sqrt(kp mu_min) = gain_scale S_MAX sqrt(mu_min /
     mu_max), damping ratio kv mu_min / (2 sqrt(kp mu_min)) = sqrt(mu_min / mu_max), which
     --gain-scale does not change (kp by X^2, kv by X). */
  slowest[0] = sqrt(mu_min / mu_max);
  slowest[1] = gain_scale * S_MAX * slowest[0];
  printf("%s, %d joints: kp = %.4g, kv = %.4g on every joint (1/mu from %.3g to %.3g kg m^2 or kg); "
         "fastest pole %.1f 1/s (|s| dt = %.2f), margin %.3g 1/s; slowest mode %.3g rad/s, damping ratio "
         "%.3g\n",
         HG_ARM_NAME, HG_NQ, (double)config->kp[0], (double)config->kv[0], 1 / mu_max, 1 / mu_min, *fastest,
         *fastest * (double)DT, (double)*margin, slowest[1], slowest[0]);
  return 0;
}
#endif

int main(int argc, char **argv)
{
  real q[HG_NQ], qd[HG_NQ] = { 0 }, tau[HG_NQ], qdd[HG_NQ], M[HG_NQ * HG_NQ], T_des[16], xe[HG_NT];
  real xd_des[HG_NT] = { 0 }, f[HG_NT] = { 0 }, f_des[HG_NT] = { 0 };
  real margin, J[HG_NT * HG_NQ], g[HG_NQ];
  static const int limited[HG_NQ] = HG_POSITION_LIMITED;
  static const real lo[HG_NQ] = HG_POSITION_MIN, hi[HG_NQ] = HG_POSITION_MAX;
  static hg_controller_config config, bad_config; /* zero: every remedy off */
  static hg_controller ctl;
  double worst[2] = { 0, 0 }, fastest = 0, gain_scale = 1; /* worst: m, rad */
  double slowest[2] = { 0, 0 }; /* uniform gains: the slowest mode's damping ratio, frequency (rad/s) */
  const double bound[2] = { HELD_M, HELD_RAD };
  int held[2] = { 0, 0 }; /* how many position and orientation rows are held */
  double mobility = 0;
  int bad_tick = -1, n_structural, ok = 1;
  /* Every argument is an option and its number, or the run is refused (exit 2): a lone or
     misspelt option, or a value that is not a number (atof would read it as 0), never runs the
     loop with a setting the user did not ask for. */
  for (int i = 1; i < argc; i += 2) {
    const char *option = argv[i], *value = i + 1 < argc ? argv[i + 1] : "";
    char *end = NULL;
    int valid = 0;
    if (strcmp(option, "--help") == 0 || strcmp(option, "-h") == 0) {
      printf("%s\n", USAGE);
      return 0;
    }
    if (strcmp(option, "--bad-selection-at") == 0) {
      long tick = strtol(value, &end, 10);
      valid = *value != '\0' && *end == '\0' && tick >= 0 && tick <= INT_MAX;
      bad_tick = (int)tick;
    } else if (strcmp(option, "--gain-scale") == 0) {
      gain_scale = strtod(value, &end);
      valid = *value != '\0' && *end == '\0' && gain_scale > 0 && gain_scale < HUGE_VAL;
    }
    if (!valid) {
      fprintf(stderr, "control_loop: error: bad argument '%s %s' (%s)\n", option, value, USAGE);
      return 2;
    }
  }
  /* 0.5 rad (or m) on every joint, and -1.0 on the fourth, which bends a Panda-like elbow into
     its range: a generic start, not singular for the bundled arms; inside the joint's limits. */
  for (int i = 0; i < HG_NQ; ++i) {
    q[i] = (real)(i == 3 ? -1.0 : 0.5);
    if (limited[i]) {
      real margin_i = (real)0.1 * (hi[i] - lo[i]);
      if (q[i] < lo[i] + margin_i) q[i] = lo[i] + margin_i;
      if (q[i] > hi[i] - margin_i) q[i] = hi[i] - margin_i;
    }
  }
  for (int i = 1; i < HG_NT; ++i) { /* row 0 force-, the others position-controlled */
    config.S[i * HG_NT + i] = 1;
    ++held[angular(i)];
  }
  config.formulation = HG_MIN_NORM;
  config.period = DT;
  if (report("fk", -1, hg_fk(q, T_des)) || report("inertia", -1, hg_inertia(q, M)) ||
      report("jacobian", -1, hg_jacobian(q, J)) || report("gravity", -1, hg_gravity(q, g)))
    return 1;
  /* The push: the force that accelerates the free tool at ACCEL along row 0, m0 * ACCEL with
     m0 = 1 / (J M^-1 J^T)_00 the tool's apparent mass along that row (M^-1 J^T e_0 is the
     forward dynamics at rest under tau = g + J^T e_0). */
  for (int j = 0; j < HG_NQ; ++j) tau[j] = g[j] + J[j];
  if (report("forward_dynamics", -1, hg_forward_dynamics(q, qd, tau, qdd))) return 1;
  for (int j = 0; j < HG_NQ; ++j) mobility += (double)J[j] * (double)qdd[j];
  if (!(mobility > 0)) {
    printf("FAIL: the tool cannot move along task row %s at the start (J's row 0 is zero)\n", TASK_ROWS[0]);
    return 1;
  }
  f_des[0] = (real)(ACCEL / mobility);
#ifdef HG_TUNED_GAINS_FILE
  if (tuned_gains(&config, gain_scale, q, &fastest, &margin, &n_structural)) return 1;
#else
  if (uniform_gains(&config, gain_scale, q, &fastest, &margin, &n_structural, slowest)) return 1;
#endif
  if (HG_NT - 1 > HG_NQ) /* the claim below cannot be met exactly: said before the run, not after */
    printf("note: %d held rows for %d joints: no joint motion holds them all at once (the map holds them "
           "in the least-squares sense), so the held rows may move; a task of %d rows at most (hybridgen "
           "codegen --task) can be held\n",
           HG_NT - 1, HG_NQ, HG_NQ + 1);
  bad_config = config;
  for (int i = 0; i < HG_NT * HG_NT; ++i) bad_config.S[i] = (real)0.5; /* not idempotent */
  if (report("controller_init", -1, hg_controller_init(&ctl, &config))) return 1;
  for (int tick = 0; tick < TICKS; ++tick) {
    if (tick == bad_tick) report("controller_configure", tick, hg_controller_configure(&ctl, &bad_config));
    if (report("controller_step", tick, hg_controller_step(&ctl, q, qd, T_des, xd_des, f, f_des, tau)))
      report("hold", tick, hg_hold(q, qd, config.kv, tau)); /* the header's fallback; tau is zero if even it fails */
    for (int sub = 0; sub < SUBSTEPS; ++sub) { /* the robot, tau held */
      if (report("forward_dynamics", tick, hg_forward_dynamics(q, qd, tau, qdd))) { /* the simulation itself */
        printf("note: the simulated arm's state left the finite range: the sampled loop diverged (its "
               "fastest pole at |s| dt = %.2f; a critically damped mode is stable only below |s| dt = 1)\n",
               fastest * (double)DT);
        return 1;
      }
      for (int i = 0; i < HG_NQ; ++i) {
        qd[i] += DT / SUBSTEPS * qdd[i];
        q[i] += DT / SUBSTEPS * qd[i];
      }
    }
    if (report("pose_error", tick, hg_pose_error(q, T_des, xe))) return 1;
    for (int i = 1; i < HG_NT; ++i)
      if (fabs((double)xe[i]) > worst[angular(i)]) worst[angular(i)] = fabs((double)xe[i]);
  }
  printf("after %.1f s: the tool moved %.3g %s along %s (pushed with %.3g %s); ", TICKS * (double)DT,
         -(double)xe[0], angular(0) ? "rad" : "m", TASK_ROWS[0], (double)f_des[0], angular(0) ? "N m" : "N");
  if (held[0] || held[1]) {
    printf("largest error of the held rows");
    print_per_kind(held, worst, " %.2e %s", ",");
    printf("\n");
  } else {
    printf("no other task row to hold\n");
  }
  if (!(margin < 0) && HG_NS > n_structural) {
    printf("FAIL: the closed loop is not stable (margin %.3g 1/s >= 0)\n", (double)margin);
    ok = 0;
  }
  if (!(worst[0] <= HELD_M) || !(worst[1] <= HELD_RAD)) {
    printf("FAIL: a held row moved more than");
    print_per_kind(held, bound, " %g %s", " or");
    printf("\n");
    if (slowest[0] > 0) /* why, with the same gains on every joint (the tuned gains have no such bound) */
      printf("note: with the same gains on every joint the slowest mode has damping ratio %.3g "
             "(sqrt(mu_min / mu_max), whatever --gain-scale) at %.3g rad/s: soft or ringing, it is most "
             "often what moves a held row; gains per joint (hybridgen tune, then GAINS=) are the next "
             "thing to try\n",
             slowest[0], slowest[1]);
    ok = 0;
  }
  if (!(-(double)xe[0] > 0)) {
    printf("FAIL: the tool did not move along the pushed row\n");
    for (int i = 1; i < HG_NQ; ++i)
      if (config.kp[i] != config.kp[0] || config.kv[i] != config.kv[0]) { /* why (gains per joint: a tuned file) */
        printf("note: the gains differ per joint, so the position loop's torque is not orthogonal to the "
               "free motion (only gains equal on every joint leave it alone: the comment at the top of "
               "main.c), and here it outweighed the push of %.3g %s along %s; without GAINS= the "
               "loop's own equal gains show the law itself\n",
               (double)f_des[0], angular(0) ? "N m" : "N", TASK_ROWS[0]);
        break;
      }
    ok = 0;
  }
  if (ok && !failures && (held[0] || held[1])) {
    printf("OK: the held rows stayed within");
    print_per_kind(held, bound, " %g %s", " and");
    printf("\n");
  } else if (ok && !failures) {
    printf("OK: the tool moved along the pushed row\n");
  }
  return failures || !ok ? 1 : 0;
}
