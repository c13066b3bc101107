/*
 * controller.c -- the sampled controller of <arm>.h (HG_API(controller_*)): hybrid_step's law
 * (api.c's hybrid_law) with its state, called once per period T, with a desired task velocity
 * and the departures from the paper, each off by default: force filter, force-direction
 * damping, force-error integral with its clamp, torque-rate limit and effort saturation. The
 * law, the order of its steps and the state's semantics are in the header ("The controller").
 */
#include "runtime.h"

typedef HG_API(controller_config) controller_config;
typedef HG_API(controller) controller;

/* The header states the size and alignment of the state (from the manifest); the compiler must
   agree, or this does not compile. */
typedef struct {
  char c;
  controller x;
} controller_alignment;
typedef char controller_size_as_stated[sizeof(controller) == HG_CONTROLLER_SIZE ? 1 : -1];
typedef char controller_alignment_as_stated
    [sizeof(controller_alignment) - sizeof(controller) == HG_CONTROLLER_ALIGN ? 1 : -1];

/* init sets ready to this; a zero-initialized or failed controller has ready = 0. */
#define CONTROLLER_READY 1

static int any_positive(const real *x, int n)
{
  int any = 0;
  for (int i = 0; i < n; ++i) any |= x[i] > 0;
  return any;
}

static int any_negative(const real *x, int n)
{
  int any = 0;
  for (int i = 0; i < n; ++i) any |= x[i] < 0;
  return any;
}

/* The configuration is valid: finite, a known formulation and a projector S, period > 0, every
   gain, tau_f, z_max and dtau_max >= 0, z_max > 0 where ki > 0, saturate 0 or 1. The first
   failing check in that order gives the status. */
static int check_config(const controller_config *c)
{
  selection sel;
  real sum[2] = { c->period - c->period, c->tau_f - c->tau_f };
  add_nonfinite(sum, c->S, NT * NT);
  add_nonfinite(sum, c->kp, NQ);
  add_nonfinite(sum, c->kv, NQ);
  add_nonfinite(sum, c->kf, NT);
  add_nonfinite(sum, c->kd, NT);
  add_nonfinite(sum, c->ki, NT);
  add_nonfinite(sum, c->z_max, NT);
  add_nonfinite(sum, c->dtau_max, NQ);
  if (sum[0] + sum[1] != 0) return HG_ERR_NONFINITE;
  int status = check_request(c->S, c->formulation, &sel);
  if (status != HG_OK) return status;
  if (!(c->period > 0) || c->tau_f < 0 || (c->saturate != 0 && c->saturate != 1)) return HG_ERR_BAD_CONFIG;
  if (any_negative(c->kp, NQ) || any_negative(c->kv, NQ) || any_negative(c->kf, NT) ||
      any_negative(c->kd, NT) || any_negative(c->ki, NT) || any_negative(c->z_max, NT) ||
      any_negative(c->dtau_max, NQ))
    return HG_ERR_BAD_CONFIG;
  for (int i = 0; i < NT; ++i)
    if (c->ki[i] > 0 && !(c->z_max[i] > 0)) return HG_ERR_BAD_CONFIG;
  return HG_OK;
}

/* x = (I - S) x in place: the components on the force-controlled rows. */
static void force_rows(const real *S, real *x)
{
  real sx[NT];
  matvec(S, x, sx, NT, NT);
  for (int i = 0; i < NT; ++i) x[i] -= sx[i];
}

static real clamp(real x, real limit)
{
  return x > limit ? limit : x < -limit ? -limit : x;
}

static void copy(real *to, const real *from, int n)
{
  for (int i = 0; i < n; ++i) to[i] = from[i];
}

/* The configuration copied in (field by field: a struct assignment may become a memcpy call,
   and the library needs nothing but libm), with what is derived from it: the filter
   coefficient and which of the integral and the damping are on. */
static void apply_config(controller *ctl, const controller_config *config)
{
  controller_config *c = &ctl->config;
  if (config != c) {
    copy(c->S, config->S, NT * NT);
    copy(c->kp, config->kp, NQ);
    copy(c->kv, config->kv, NQ);
    copy(c->kf, config->kf, NT);
    copy(c->kd, config->kd, NT);
    copy(c->ki, config->ki, NT);
    copy(c->z_max, config->z_max, NT);
    copy(c->dtau_max, config->dtau_max, NQ);
    c->period = config->period;
    c->tau_f = config->tau_f;
    c->formulation = config->formulation;
    c->saturate = config->saturate;
  }
  ctl->a = config->tau_f > 0 ? hg_exp(-config->period / config->tau_f) : 0;
  ctl->integral = any_positive(config->ki, NT);
  ctl->damping = any_positive(config->kd, NT);
}

/* Unseeded: the integral is zero, and the next good tick seeds the filter and the rate limiter. */
static void unseed(controller *ctl)
{
  zero(ctl->z, NT);
  zero(ctl->fh, NT);
  zero(ctl->tau_prev, NQ);
  ctl->seeded = 0;
}

int HG_API(controller_init)(controller *ctl, const controller_config *config)
{
  if (!ctl || !config) return HG_ERR_NULL;
  ctl->ready = 0;
  unseed(ctl);
  int status = check_config(config);
  if (status != HG_OK) return status;
  apply_config(ctl, config);
  ctl->ready = CONTROLLER_READY;
  return HG_OK;
}

int HG_API(controller_configure)(controller *ctl, const controller_config *config)
{
  if (!ctl || !config) return HG_ERR_NULL;
  if (ctl->ready != CONTROLLER_READY) return HG_ERR_BAD_CONFIG;
  int status = check_config(config);
  if (status != HG_OK) return status; /* the controller runs on with its configuration */
  apply_config(ctl, config);
  /* The integral keeps its value on the rows that stay force-controlled: z = clamp((I - S) z). */
  force_rows(ctl->config.S, ctl->z);
  for (int i = 0; i < NT; ++i) ctl->z[i] = ctl->integral ? clamp(ctl->z[i], ctl->config.z_max[i]) : 0;
  return HG_OK;
}

int HG_API(controller_reset)(controller *ctl)
{
  if (!ctl) return HG_ERR_NULL;
  if (ctl->ready != CONTROLLER_READY) return HG_ERR_BAD_CONFIG;
  unseed(ctl);
  return HG_OK;
}

/* An error: tau stays zero, the state unseeded. */
static int failed(controller *ctl, int status)
{
  unseed(ctl);
  return status;
}

/* One tick of controller_step (xdd_des NULL, where the compiler drops the feed-forward) or of
   controller_step_accel (xdd_des checked non-NULL by the caller). */
static ALWAYS_INLINE int step(controller *ctl, const real *q, const real *qd, const real *T_des,
                              const real *xd_des, const real *xdd_des, int accel, const real *f,
                              const real *f_des, real *tau)
{
  if (!ctl || !q || !qd || !T_des || !xd_des || (accel && !xdd_des) || !f || !f_des || !tau) {
    if (tau) zero(tau, NQ);
    if (ctl && ctl->ready == CONTROLLER_READY) unseed(ctl);
    return HG_ERR_NULL;
  }
  zero(tau, NQ);
  if (ctl->ready != CONTROLLER_READY) return HG_ERR_BAD_CONFIG;
  real sum[2] = { 0, 0 };
  add_nonfinite(sum, q, NQ);
  add_nonfinite(sum, qd, NQ);
  add_nonfinite(sum, T_des, 16);
  add_nonfinite(sum, xd_des, NT);
  if (accel) add_nonfinite(sum, xdd_des, NT);
  add_nonfinite(sum, f, NT);
  add_nonfinite(sum, f_des, NT);
  if (sum[0] + sum[1] != 0) return failed(ctl, HG_ERR_NONFINITE);
  const controller_config *c = &ctl->config;
  selection sel;
  int status = check_request(c->S, c->formulation, &sel); /* checked at init: fills sel */
  if (status != HG_OK) return failed(ctl, status);
  /* 1. The force filter, seeded with the first sample. */
  real fh[NT];
  if (!ctl->seeded || c->tau_f == 0)
    copy(fh, f, NT);
  else
    for (int i = 0; i < NT; ++i) fh[i] = ctl->a * ctl->fh[i] + (1 - ctl->a) * f[i];
  /* 2, 3. hybrid_step's law with xd_des (and xdd_des), the integral and the damping. */
  status = hybrid_law(q, qd, T_des, xd_des, accel ? xdd_des : 0, c->S, &sel, fh, f_des, c->kp, c->kv, c->kf,
                      ctl->integral ? ctl->z : 0, ctl->damping ? c->kd : 0, c->formulation, tau);
  if (status != HG_OK) return failed(ctl, status);
  /* 4. The integral, after tau: z = clamp(z + T ki.((I - S)(f_des - fh)), -z_max, z_max). */
  if (ctl->integral) {
    real e[NT];
    for (int i = 0; i < NT; ++i) e[i] = f_des[i] - fh[i];
    if (sel.k >= 0)
      for (int i = 0; i < NT; ++i) e[i] = c->S[i * NT + i] == 1 ? 0 : e[i];
    else
      force_rows(c->S, e);
    for (int i = 0; i < NT; ++i) ctl->z[i] = clamp(ctl->z[i] + c->period * c->ki[i] * e[i], c->z_max[i]);
  }
  /* 5. The rate limit against the last output (not on the first tick); a step within the limit
     passes unchanged (tau_prev + (tau - tau_prev) would round). */
  if (ctl->seeded)
    for (int j = 0; j < NQ; ++j) {
      if (!(c->dtau_max[j] > 0)) continue;
      const real step = c->period * c->dtau_max[j], change = tau[j] - ctl->tau_prev[j];
      if (change > step) tau[j] = ctl->tau_prev[j] + step;
      if (change < -step) tau[j] = ctl->tau_prev[j] - step;
    }
  /* 6. Then the effort saturation, so that the output never exceeds the limits. */
  if (c->saturate) clamp_to_effort(tau);
  status = finish(HG_OK, tau, NQ);
  if (status != HG_OK) return failed(ctl, status);
  copy(ctl->fh, fh, NT);
  copy(ctl->tau_prev, tau, NQ);
  ctl->seeded = 1;
  return HG_OK;
}

int HG_API(controller_step)(controller *ctl, const real q[NQ], const real qd[NQ], const real T_des[16],
                            const real xd_des[NT], const real f[NT], const real f_des[NT], real tau[NQ])
{
  return step(ctl, q, qd, T_des, xd_des, 0, 0, f, f_des, tau);
}

int HG_API(controller_step_accel)(controller *ctl, const real q[NQ], const real qd[NQ], const real T_des[16],
                                  const real xd_des[NT], const real xdd_des[NT], const real f[NT],
                                  const real f_des[NT], real tau[NQ])
{
  return step(ctl, q, qd, T_des, xd_des, xdd_des, 1, f, f_des, tau);
}
