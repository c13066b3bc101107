/*
 * pose.c -- the task error of a pose: position difference and rotation vector.
 */
#include "runtime.h"

#if HG_SINGLE
static ALWAYS_INLINE real rotation_angle(real s, real c)
{
  return atan2f(s, c);
}
#else
/*
 * atan2(s, c) for s >= 0, the angle in [0, pi] of rotation_log, inlined: libm's atan2 is a call
 * through glibc's errno wrapper, about 120 instructions, the largest fixed cost of hybrid_step at
 * small sizes (docs/benchmarks.md). fdlibm's atan2 (e_atan2.c, s_atan.c) for y >= 0 and x
 * nonzero: t = s / |c|, atan(t) by its reduction atan(t) = atan(a) + atan((t - a) / (1 + a t)) at
 * a = 0, 1/2, 1, 3/2 or infinity and its polynomial on the reduced argument, then pi - atan(t)
 * for c < 0. Within 2 ulp of libm's atan2 on tests/test_runtime.py's sample of every range of
 * s and c (fdlibm's atan is within 1 ulp; the rounding of t adds up to 1 ulp where atan(t) lies
 * just below a power of 2 and t above it: 1.34 ulp from the correctly rounded value at worst in
 * 2e5 samples against mpmath, where glibc's atan2 is within 0.52). The results of hybrid_step and
 * pose_error therefore differ from libm's in the last bits (tau up to 5e-14 relative in a sample).
 * c = 0 and non-finite s or c (t infinite or NaN) go to libm. Double only: the float build
 * calls atan2f.
 *
 * Developed at SunPro, a Sun Microsystems, Inc. business. Copyright (C) 1993 by Sun Microsystems,
 * Inc. All rights reserved. Permission to use, copy, modify, and distribute this software is
 * freely granted, provided that this notice is preserved.
 */
static ALWAYS_INLINE real rotation_angle(real s, real c)
{
  const real t = s / fabs(c);
  if (!(t < HUGE_VAL)) return atan2(s, c);
  real x, hi, lo; /* atan(t) = hi + lo + atan(x), hi + lo = atan(a) */
  if (t < 0.4375) {
    x = t, hi = 0, lo = 0;
  } else if (t < 0.6875) {
    x = (2 * t - 1) / (2 + t), hi = 4.63647609000806093515e-01, lo = 2.26987774529616870924e-17;
  } else if (t < 1.1875) {
    x = (t - 1) / (t + 1), hi = 7.85398163397448278999e-01, lo = 3.06161699786838301793e-17;
  } else if (t < 2.4375) {
    x = (t - 1.5) / (1 + 1.5 * t), hi = 9.82793723247329054082e-01, lo = 1.39033110312309984516e-17;
  } else {
    x = -1 / t, hi = 1.57079632679489655800e+00, lo = 6.12323399573676603587e-17;
  }
  const real z = x * x, w = z * z;
  const real s1 = z * (3.33333333333329318027e-01 +
                       w * (1.42857142725034663711e-01 +
                            w * (9.09088713343650656196e-02 +
                                 w * (6.66107313738753120669e-02 +
                                      w * (4.97687799461593236017e-02 + w * 1.62858201153657823623e-02)))));
  const real s2 = w * (-1.99999999998764832476e-01 +
                       w * (-1.11111104054623557880e-01 +
                            w * (-7.69187620504482999495e-02 +
                                 w * (-5.83357013379057348645e-02 + w * -3.65315727442169155270e-02))));
  /* fdlibm's x - x (s1 + s2) where hi = lo = 0, the same bits: -(x (s1 + s2) - x) */
  const real angle = hi - ((x * (s1 + s2) - lo) - x);
  return c > 0 ? angle : 3.14159265358979311600e+00 - (angle - 1.2246467991473531772e-16); /* pi hi, lo */
}
#endif

/*
 * Rotation vector w (axis * angle, angle in [0, pi]) of the rotation matrix R.
 * Below 90 degrees from the skew part (accurate down to zero angle); above, the
 * axis from the symmetric part, which stays accurate up to 180 degrees.
 */
static void rotation_log(const real *R, real *w)
{
  real v[3] = { R[7] - R[5], R[2] - R[6], R[3] - R[1] }; /* 2 sin(angle) axis */
  real s = (real)0.5 * hg_sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
  real c = (real)0.5 * (R[0] + R[4] + R[8] - 1);
  real angle = rotation_angle(s, c);
  if (c >= 0) {
    real scale = s > 0 ? (real)0.5 * angle / s : (real)0.5;
    for (int i = 0; i < 3; ++i) w[i] = scale * v[i];
    return;
  }
  /* (R + R^T)/2 - c I = (1 - c) a a^T: take its largest column. */
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (R[4 * i] > R[4 * k]) k = i;
  real axis[3], norm = 0, dot = 0;
  for (int i = 0; i < 3; ++i) {
    axis[i] = (real)0.5 * (R[3 * i + k] + R[3 * k + i]) - (i == k ? c : 0);
    norm += axis[i] * axis[i];
    dot += axis[i] * v[i];
  }
  real scale = (dot < 0 ? -angle : angle) / hg_sqrt(norm);
  for (int i = 0; i < 3; ++i) w[i] = scale * axis[i];
}

static const int TASK_ROWS[NT] = HG_TASK_ROWS;

/* Task error of the actual pose T against T_des (both 4x4 row-major). */
static void pose_error_of(const real *T, const real *T_des, real *xe)
{
  real twist[6], R[9];
  for (int i = 0; i < 3; ++i) {
    twist[i] = T_des[4 * i + 3] - T[4 * i + 3];
    for (int j = 0; j < 3; ++j) { /* R = R_des R^T */
      real sum = 0;
      for (int k = 0; k < 3; ++k) sum += T_des[4 * i + k] * T[4 * j + k];
      R[3 * i + j] = sum;
    }
  }
  rotation_log(R, twist + 3);
  for (int i = 0; i < NT; ++i) xe[i] = twist[TASK_ROWS[i]];
}
