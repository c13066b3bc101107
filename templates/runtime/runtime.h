/*
 * runtime.h -- what every file of hybridgen's C runtime shares.
 *
 * The runtime is plain C99, written once for every arm. What differs between arms comes from
 * hg_config.h, which hybridgen renders from the arm's manifest: the sizes NQ (joints) and NT
 * (task rows) as compile-time constants, the scalar type `real` (HG_SINGLE for float), the
 * names of the public functions (HG_API) and of the CasADi kernels (HG_KERNEL), the status
 * codes, the formulations and the numerical settings (HG_*).
 *
 * hybridgen pastes the configuration, this file and the runtime files into one <arm>.c, with
 * every routine static: an arm is one translation unit, so that the compiler specializes and
 * inlines the routines for its sizes, and two arms link into one program without a clash.
 * tests/test_runtime.py compiles the same files at other sizes.
 */
#ifndef HG_RUNTIME_H
#define HG_RUNTIME_H

#include <math.h>
#include <stddef.h>

#include "hg_config.h"

#define MAXDIM (NQ > NT ? NQ : NT)
#define MINDIM (NQ < NT ? NQ : NT)
#define NS (2 * NQ) /* state dimension of the closed loop */
/* The sampled-data loop (sampled.c): the largest order of its discrete state, plant [q; qd],
   force filter, force-error integral and the torque held one period (NZ), and of the matrices
   whose exponential it takes, the plant with its zero-order-hold input (NE). */
#define NZ (3 * NQ + 2 * NT)
#define NE (3 * NQ)

static const real EPS = HG_EPS; /* unit roundoff of real */

#if HG_SINGLE
#define hg_sqrt sqrtf
#define hg_exp expf
#define hg_fabs fabsf
#define hg_hypot hypotf
#else
#define hg_sqrt sqrt
#define hg_exp exp
#define hg_fabs fabs
#define hg_hypot hypot
#endif

/* The stack depth of a call path is the sum of its frames: the phases marked NOINLINE are
   kept out of their callers' frames (GCC and Clang), so that no big frame sits under another. */
#if defined(__GNUC__)
#define NOINLINE __attribute__((noinline))
#define ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define NOINLINE
#define ALWAYS_INLINE inline
#endif

/* The next loop unrolled completely (GCC and Clang; a hint, ignored by other compilers). Used on
   the outer loops of the QR path, whose inner trip counts shrink with the outer index: in
   qr_map's per-k copies, where every bound is a constant, each inner loop then has a constant
   trip count and unrolls in turn; kept as loops, their short variable trip counts cost more
   in loop control than in arithmetic (docs/benchmarks.md). 12 = the largest MINDIM. Not when
   optimizing for size (-Os defines __OPTIMIZE_SIZE__): the pragma would unroll there too, and
   the Panda's -Os image of the real-time path grew by 5.5 KB with it. */
#if defined(__GNUC__) && !defined(__OPTIMIZE_SIZE__)
#define UNROLL _Pragma("GCC unroll 12")
#else
#define UNROLL
#endif

#endif /* HG_RUNTIME_H */
