/*
 * pose.c -- the task error of a pose: position difference and rotation vector.
 */
#include "runtime.h"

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
  real angle = hg_atan2(s, c);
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
