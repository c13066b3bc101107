/*
 * sin_cos.c -- sine and cosine of one angle together, for the kernels.
 *
 * hybridgen pastes this file before the kernels when they call sin_cos (every arm with a
 * revolute joint).
 */
#include "runtime.h"

/* Inlined into the kernels, so that s and c stay in registers (a call per joint costs more),
   unless the build optimizes for size. */
#if defined(__GNUC__) && !defined(__OPTIMIZE_SIZE__)
#define SIN_COS_INLINE inline __attribute__((always_inline))
#else
#define SIN_COS_INLINE inline
#endif

#if HG_SINGLE
/*
 * sin and cos of x together (the kernels need both for every revolute joint): one reduction
 * x = n pi/2 + r, |r| <= pi/4, with pi/2 in three parts, the products of the first two with n exact for
 * |x| <= 8192 (Cody-Waite), then Cephes' minimax polynomials of sinf and cosf on r, swapped and
 * negated by the quadrant n mod 4: within 1 ulp (absolute, against double sin and cos). Beyond
 * 8192 rad, libm's sinf and cosf. Needs IEEE arithmetic in the default rounding mode (no
 * -ffast-math, which would also defeat the library's NaN checks).
 */
static SIN_COS_INLINE void sin_cos(real x, real *s, real *c)
{
  if (!(fabsf(x) <= 8192.0f)) {
    *s = sinf(x);
    *c = cosf(x);
    return;
  }
  /* k = x / (pi/2) rounded to the nearest integer, by adding and subtracting 1.5 2^23 (the sum
     is rounded to float on assignment, C99 6.3.1.8), exact for |x / (pi/2)| < 2^22 */
  const real shifted = x * 0.636619772f + 12582912.0f;
  const real k = shifted - 12582912.0f;
  const int n = (int)k;
  const real r = ((x - k * 1.5703125f) - k * 4.837512969970703125e-4f) - k * 7.54978995489188216e-8f;
  const real z = r * r;
  const real sr = r + r * z * ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f);
  const real cr =
      1 +
      z * (-0.5f + z * (4.166664568298827e-2f + z * (-1.388731625493765e-3f + z * 2.443315711809948e-5f)));
#else
/*
 * sin and cos of x together (the kernels need both for every revolute joint): one reduction
 * x = n pi/2 + r, |r| <= pi/4, with pi/2 in two parts, the first of 33 bits so that its product
 * with n is exact for |x| <= 1e5 (Cody-Waite, as fdlibm's medium-size reduction), then fdlibm's
 * minimax polynomials of __kernel_sin and __kernel_cos on r, swapped and negated by the quadrant
 * n mod 4: within 1 ulp (absolute, against glibc). Beyond 1e5 rad, libm's sin and cos. Needs
 * IEEE arithmetic in the default rounding mode (no -ffast-math).
 *
 * The polynomials are fdlibm's (k_sin.c, k_cos.c): Developed at SunPro, a Sun Microsystems, Inc.
 * business. Copyright (C) 1993 by Sun Microsystems, Inc. All rights reserved. Permission to use,
 * copy, modify, and distribute this software is freely granted, provided that this notice is
 * preserved.
 */
static SIN_COS_INLINE void sin_cos(real x, real *s, real *c)
{
  if (!(fabs(x) <= 1e5)) {
    *s = sin(x);
    *c = cos(x);
    return;
  }
  /* k = x / (pi/2) rounded to the nearest integer, by adding and subtracting 1.5 2^52 (the sum
     is rounded to double on assignment, C99 6.3.1.8), exact for |x / (pi/2)| < 2^51 */
  const real shifted = x * 6.36619772367581382433e-01 + 6755399441055744.0;
  const real k = shifted - 6755399441055744.0;
  const int n = (int)k;
  const real r = (x - k * 1.57079632673412561417e+00) - k * 6.07710050650619224932e-11;
  const real z = r * r;
  const real sr =
      r + z * r *
              (-1.66666666666666324348e-01 +
               z * (8.33333333332248946124e-03 +
                    z * (-1.98412698298579493134e-04 +
                         z * (2.75573137070700676789e-06 +
                              z * (-2.50507602534068634195e-08 + z * 1.58969099521155010221e-10)))));
  const real cr =
      1 -
      (0.5 * z - z * z *
                     (4.16666666666666019037e-02 +
                      z * (-1.38888888888741095749e-03 +
                           z * (2.48015872894767294178e-05 +
                                z * (-2.75573143513906633035e-07 +
                                     z * (2.08757232129817482790e-09 + z * -1.13596475577881948265e-11))))));
#endif
  switch (n & 3) {
  case 0:
    *s = sr;
    *c = cr;
    break;
  case 1:
    *s = cr;
    *c = -sr;
    break;
  case 2:
    *s = -sr;
    *c = -cr;
    break;
  default:
    *s = -cr;
    *c = sr;
    break;
  }
}
