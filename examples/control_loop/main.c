/*
 * A 1 kHz hybrid position/force control loop on the paper's two-link arm, built against the
 * generated library in generated/an_hollerbach_2r (through its Makefile include or its
 * CMakeLists.txt). The "robot" here is the library's own forward dynamics, integrated with
 * semi-implicit Euler at the control rate, so the program runs anywhere.
 *
 * Task: hold y at its initial value (position-controlled, S = diag(0, 1)) while pushing
 * with 5 N along x (force-controlled). Free space: nothing pushes back, so the arm
 * accelerates along x, and the program reports how well y was held meanwhile. It exits
 * with status 1 if any library call reports an error.
 */
#include <math.h>
#include <stdio.h>

#include "an_hollerbach_2r.h"

typedef an_hollerbach_2r_real real;

int main(void)
{
  real q[2] = { 0.0, 1.0472 }, qd[2] = { 0.0, 0.0 }, tau[2], qdd[2], T_des[16], T[16];
  const real S[4] = { 0, 0, 0, 1 }, f[2] = { 0, 0 }, f_des[2] = { 5.0, 0 };
  const real kp[2] = { 2500, 400 }, kv[2] = { 300, 30 }, kf[2] = { 0, 0 };
  const real dt = 0.001; /* 1 kHz */
  real worst = 0;
  if (an_hollerbach_2r_fk(q, T_des) != AN_HOLLERBACH_2R_OK) return 1;
  for (int tick = 0; tick < 200; ++tick) { /* 0.2 s */
    int status = an_hollerbach_2r_hybrid_step(q, qd, T_des, S, f, f_des, kp, kv, kf, AN_HOLLERBACH_2R_MIN_NORM, tau);
    if (status != AN_HOLLERBACH_2R_OK) {
      printf("hybrid_step failed at tick %d: status %d\n", tick, status);
      return 1;
    }
    if (an_hollerbach_2r_forward_dynamics(q, qd, tau, qdd) != AN_HOLLERBACH_2R_OK) return 1;
    for (int i = 0; i < 2; ++i) {
      qd[i] += dt * qdd[i];
      q[i] += dt * qd[i];
    }
    an_hollerbach_2r_fk(q, T);
    if (fabs(T[7] - T_des[7]) > worst) worst = fabs(T[7] - T_des[7]);
  }
  printf("after 0.2 s: x moved %.4f m, largest y error %.2e m\n", T[3] - T_des[3], worst);
  return 0;
}
