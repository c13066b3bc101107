/*
 * sampled.c -- the sampled-data closed loop in contact, exactly: the plant (arm + spring)
 * discretized under zero-order hold, the controller sampled at period T, its force filter and
 * force-error integral as discrete states, a computation delay of 0 or 1 period. Analysis code:
 * its frames are larger than the real-time functions' (see the header), and it allocates
 * nothing.
 *
 * Coordinates: dq = V_c a + V_n b, with V = [V_c V_n] the right singular vectors of
 * Z = [T / max|T|; Ke J / max|Ke J|; diag(kd) F J / max|diag(kd) F J|] split at the rank
 * cutoff (r kept): V_n spans the uncontrolled subspace, where no feedback acts (Z V_n = 0).
 * The row space of Z, and so these subspaces, do not depend on the block scales (they only keep
 * a stiff spring from pushing T's directions under the cutoff); the poles do not depend on which
 * orthonormal bases of them the SVD returns.
 */
#include "runtime.h"

/* The reduced problem, in the coordinates above (row strides as declared). */
typedef struct {
  int r, nu; /* controlled and uncontrolled dimensions, r + nu = NQ */
  real V[NQ * NQ]; /* columns 0..r-1: V_c, r..NQ-1: V_n (the basis, reordered) */
  real MinvV[NQ * NQ]; /* M^-1 V, same column order */
  real Pk[NQ * NQ]; /* r x r: V_c^T M^-1 (G + J^T Ke J) V_c, the plant's stiffness */
  real Ca[NQ * NQ]; /* r x r: V_c^T M^-1 (G - diag(kp) T) V_c, the controller on a */
  real Cv[NQ * NQ]; /* r x r: -V_c^T M^-1 (diag(kv) T + J^T F diag(kd) F J) V_c, on da/dt */
  real Cf[NQ * NT]; /* r x NT: -V_c^T M^-1 J^T F diag(kf), on the (filtered) force deviation */
  real JtF[NQ * NT]; /* NQ x NT: J^T F */
  real Fa[NT * NQ]; /* NT x r: Ke J V_c, the force deviation of a */
  real Gu[NQ * NQ]; /* nu x nu: V_n^T M^-1 G V_n, the held stiffness along the uncontrolled subspace */
} sampled_plant;

/* The controller's discrete states, reduced to what the loop excites and reads. */
typedef struct {
  int pf, pz; /* filter and integral orders (0 when off) */
  int filter, integral; /* on/off */
  real a; /* filter pole e^(-T / tau_f) */
  real Wf[NT * NT]; /* NT x pf: basis of the filter state the loop reads */
  real Uz[NT * NT]; /* NT x pz: basis of the range of F diag(ki) F, where F z lives */
  real KiF[NT * NT]; /* NT x NT: diag(ki) F */
} sampled_controller;

/* The r right singular vectors of A (m x n, m <= 2 NT + NQ) with sigma > RANK_RTOL scale (scale
   = 0: sigma_max), then the others, as the columns of V (n x n, n <= NQ or NT); returns r or a
   negative status. A scale of the matrix's own kind (its gains) keeps rounding noise, e.g. of
   F = I - S where S is numerically I, from counting as rank. */
static NOINLINE int split_basis(const real *A, int m, int n, real scale, real *V)
{
  real B[(NQ + 2 * NT) * MAXDIM], U[(NQ + 2 * NT) * MAXDIM], W[MAXDIM * MAXDIM], norm2[MAXDIM];
  int order[MAXDIM], r = 0, other = n, rows = 0;
  /* A's zero rows left out (the spring's and the damping's blocks are mostly zero rows): a
     zero row adds +0 to every sum of the SVD and stays zero under its rotations, so V and the
     singular values are the same, bit for bit, at a fraction of the cost. */
  for (int i = 0; i < m; ++i) {
    int nonzero = 0;
    for (int j = 0; j < n; ++j) nonzero |= A[i * n + j] != 0;
    if (!nonzero) continue;
    for (int j = 0; j < n; ++j) B[rows * n + j] = A[i * n + j];
    ++rows;
  }
  int status = jacobi_svd(B, rows, n, U, W, norm2);
  if (status != HG_OK) return status;
  real largest = 0;
  for (int k = 0; k < n; ++k)
    if (norm2[k] > largest) largest = norm2[k];
  const real cut = HG_RANK_RTOL * (scale > 0 ? scale : hg_sqrt(largest));
  for (int k = 0; k < n; ++k) {
    if (hg_sqrt(norm2[k]) > cut)
      order[r++] = k;
    else
      order[--other] = k;
  }
  for (int i = 0; i < n; ++i)
    for (int c = 0; c < n; ++c) V[i * n + c] = W[i * n + order[c]];
  return r;
}

/* The largest |x_i| (0 if x is zero). */
static real largest_abs(const real *x, int n)
{
  real largest = 0;
  for (int i = 0; i < n; ++i)
    if (hg_fabs(x[i]) > largest) largest = hg_fabs(x[i]);
  return largest;
}

/* out (rows x cols, row stride cols) = X^T Y for X (NQ x rows, stride xs), Y (NQ x cols, stride ys). */
static void transpose_product(const real *X, int xs, int rows, const real *Y, int ys, int cols, real *out)
{
  for (int a = 0; a < rows; ++a)
    for (int c = 0; c < cols; ++c) {
      real sum = 0;
      for (int i = 0; i < NQ; ++i) sum += X[i * xs + a] * Y[i * ys + c];
      out[a * cols + c] = sum;
    }
}

/* out (r x r, stride NQ) = (M^-1 V_c)^T X V_c, or on V_n (offset r) for the uncontrolled block. */
static void reduce(const sampled_plant *p, const real *X, int offset, int n, real *out)
{
  real XV[NQ * NQ], R[NQ * NQ];
  for (int i = 0; i < NQ; ++i)
    for (int c = 0; c < n; ++c) {
      real sum = 0;
      for (int j = 0; j < NQ; ++j) sum += X[i * NQ + j] * p->V[j * NQ + offset + c];
      XV[i * NQ + c] = sum;
    }
  transpose_product(p->MinvV + offset, NQ, n, XV, NQ, n, R);
  for (int a = 0; a < n; ++a)
    for (int c = 0; c < n; ++c) out[a * NQ + c] = R[a * n + c];
}

/* The plant and controller matrices in the reduced coordinates (request checked). */
static NOINLINE int sampled_reduction(const real *q, const selection *sel, int formulation, const real *kp,
                                      const real *kv, const real *kf, const real *Ke, const real *kd,
                                      const real *f_des, sampled_plant *p)
{
  real L[NQ * NQ], Tm[NQ * NQ], J[NT * NQ], G[NQ * NQ], X[NQ * NQ], F[NT * NT], FJ[NT * NQ];
  real Z[(NQ + 2 * NT) * NQ], zeros[NT];
  int status = inertia_factor(q, L);
  if (status == HG_OK) status = selected_map(q, sel, formulation, Tm);
  if (status != HG_OK) return status;
  HG_KERNEL(jacobian)(q, J);
  HG_KERNEL(held_stiffness)(q, f_des, G);
  for (int i = 0; i < NT; ++i)
    for (int j = 0; j < NT; ++j) F[i * NT + j] = (real)(i == j) - sel->S[i * NT + j];
  matmul(F, J, FJ, NT, NT, NQ);
  /* Z = [T; Ke J; diag(kd) F J], each block scaled to 1 */
  real *const KeJ = Z + NQ * NQ, *const DJ = Z + (NQ + NT) * NQ;
  matmul(Ke, J, KeJ, NT, NT, NQ);
  for (int i = 0; i < NT; ++i)
    for (int j = 0; j < NQ; ++j) DJ[i * NQ + j] = kd[i] * FJ[i * NQ + j];
  for (int i = 0; i < NT * NQ; ++i) p->Fa[i] = KeJ[i]; /* Ke J, reduced below */
  for (int i = 0; i < NQ * NQ; ++i) Z[i] = Tm[i];
  /* T and Ke J scaled to max 1 as in poles_contact; diag(kd) F J by max|kd| max|J|, its own
     scale, so that the noise of an F that is numerically 0 stays under the cutoff */
  const real st = max_abs_or_one(Z, NQ * NQ), sk = max_abs_or_one(KeJ, NT * NQ);
  const real kd_scale = largest_abs(kd, NT) * largest_abs(J, NT * NQ), sd = kd_scale > 0 ? kd_scale : 1;
  for (int i = 0; i < NQ * NQ; ++i) Z[i] /= st;
  for (int i = 0; i < NT * NQ; ++i) {
    KeJ[i] /= sk;
    DJ[i] /= sd;
  }
  const int r = split_basis(Z, NQ + 2 * NT, NQ, 0, p->V);
  if (r < 0) return r;
  p->r = r;
  p->nu = NQ - r;
  for (int c = 0; c < NQ; ++c) {
    real x[NQ];
    for (int i = 0; i < NQ; ++i) x[i] = p->V[i * NQ + c];
    cholesky_solve(L, x, x);
    for (int i = 0; i < NQ; ++i) p->MinvV[i * NQ + c] = x[i];
  }
  for (int i = 0; i < NT; ++i) /* J^T F, and diag(kd) F J again (Z's copy is scaled) */
    for (int j = 0; j < NQ; ++j) {
      p->JtF[j * NT + i] = 0;
      for (int k = 0; k < NT; ++k) p->JtF[j * NT + i] += J[k * NQ + j] * F[k * NT + i];
    }
  /* the plant: G + J^T Ke J, from the spring alone (contact_stiffness with kf = 0 is -J^T Ke J) */
  zero(zeros, NT);
  HG_KERNEL(contact_stiffness)(q, sel->S, zeros, Ke, X);
  for (int i = 0; i < NQ * NQ; ++i) X[i] = G[i] - X[i];
  reduce(p, X, 0, r, p->Pk);
  for (int i = 0; i < NQ; ++i)
    for (int j = 0; j < NQ; ++j) X[i * NQ + j] = G[i * NQ + j] - kp[i] * Tm[i * NQ + j];
  reduce(p, X, 0, r, p->Ca);
  for (int i = 0; i < NQ; ++i)
    for (int j = 0; j < NQ; ++j) {
      real damping = kv[i] * Tm[i * NQ + j];
      for (int k = 0; k < NT; ++k) damping += FJ[k * NQ + i] * kd[k] * FJ[k * NQ + j];
      X[i * NQ + j] = -damping;
    }
  reduce(p, X, 0, r, p->Cv);
  reduce(p, G, r, p->nu, p->Gu);
  /* Cf = -(M^-1 V_c)^T J^T F diag(kf); Fa = Ke J V_c */
  real R[NQ * NT];
  transpose_product(p->MinvV, NQ, r, p->JtF, NT, NT, R);
  for (int a = 0; a < r; ++a)
    for (int i = 0; i < NT; ++i) p->Cf[a * NT + i] = -R[a * NT + i] * kf[i];
  for (int i = 0; i < NT; ++i) {
    real row[NQ];
    for (int c = 0; c < r; ++c) {
      row[c] = 0;
      for (int j = 0; j < NQ; ++j) row[c] += p->Fa[i * NQ + j] * p->V[j * NQ + c];
    }
    for (int c = 0; c < r; ++c) p->Fa[i * NQ + c] = row[c];
  }
  return HG_OK;
}

/*
 * The controller's states, reduced: the integral's F z lives in the range of F diag(ki) F
 * (z_0 = 0), basis Uz (pz); the filter state is read through R = [F diag(kf); Uz^T diag(ki) F],
 * and its part outside R's row space (basis Wf, pf) decays as a^k unseen: exact poles at a.
 */
static NOINLINE int sampled_states(const selection *sel, const real *kf, const real *ki, real T, real tau_f,
                                   sampled_controller *c)
{
  real F[NT * NT], A[2 * NT * NT], B[NT * NT];
  for (int i = 0; i < NT; ++i)
    for (int j = 0; j < NT; ++j) F[i * NT + j] = (real)(i == j) - sel->S[i * NT + j];
  c->filter = tau_f > 0;
  c->a = c->filter ? hg_exp(-T / tau_f) : 0;
  c->integral = 0;
  for (int i = 0; i < NT; ++i)
    if (ki[i] != 0) c->integral = 1;
  for (int i = 0; i < NT; ++i)
    for (int j = 0; j < NT; ++j) c->KiF[i * NT + j] = ki[i] * F[i * NT + j];
  c->pz = 0;
  if (c->integral) {
    matmul(F, c->KiF, A, NT, NT, NT); /* F diag(ki) F: symmetric, its row space is its range */
    c->pz = split_basis(A, NT, NT, largest_abs(ki, NT), c->Uz); /* |F diag(ki) F| <= max ki */
    if (c->pz < 0) return c->pz;
    for (int i = 0; i < NT; ++i) /* keep the pz columns packed with stride pz */
      for (int k = 0; k < c->pz; ++k) B[i * NT + k] = c->Uz[i * NT + k];
    for (int i = 0; i < NT; ++i)
      for (int k = 0; k < c->pz; ++k) c->Uz[i * c->pz + k] = B[i * NT + k];
  }
  c->pf = 0;
  if (c->filter) {
    for (int i = 0; i < NT; ++i)
      for (int j = 0; j < NT; ++j) A[i * NT + j] = F[i * NT + j] * kf[j];
    for (int k = 0; k < c->pz; ++k)
      for (int j = 0; j < NT; ++j) {
        real sum = 0;
        for (int i = 0; i < NT; ++i) sum += c->Uz[i * c->pz + k] * c->KiF[i * NT + j];
        A[(NT + k) * NT + j] = sum;
      }
    const real kf_scale = largest_abs(kf, NT), ki_scale = largest_abs(ki, NT);
    c->pf = split_basis(A, NT + c->pz, NT, kf_scale > ki_scale ? kf_scale : ki_scale, B);
    if (c->pf < 0) return c->pf;
    for (int i = 0; i < NT; ++i)
      for (int k = 0; k < c->pf; ++k) c->Wf[i * c->pf + k] = B[i * NT + k];
  }
  return HG_OK;
}

/* Largest modulus of n poles. */
static real spectral_radius(const real *re, const real *im, int n)
{
  real radius = 0;
  for (int k = 0; k < n; ++k) {
    const real m = hg_hypot(re[k], im[k]);
    if (m > radius) radius = m;
  }
  return radius;
}

/*
 * The discrete closed loop, state X = [a; da/dt (2r); phi (pf); zeta (pz); v_{k-1} (r if d = 1)].
 * Per tick: fh_k = Wf phi_k' with phi_k' = a phi_{k-1} + (1 - a) Wf^T Ke J dq_k (filter on) or
 * fh_k = Ke J dq_k (off); v_k = Ca a + Cv da/dt + Cf fh_k + V_c^T M^-1 J^T Uz zeta_k;
 * zeta_{k+1} = zeta_k - T Uz^T diag(ki) F fh_k; x_{k+1} = Phi x_k + Gamma v_{k-d}. Its matrix
 * into Acl (n x n); returns n or a negative status.
 */
static NOINLINE int sampled_matrix(const sampled_plant *p, const sampled_controller *c, real T, int delay,
                                   real *Acl)
{
  real E[NE * NE], Gf[NT * NZ], Gv[NQ * NZ], Cz[NQ * NT];
  const int r = p->r, pf = c->pf, pz = c->pz;
  const int iphi = 2 * r, iz = iphi + pf, iv = iz + pz, n = iv + (delay ? r : 0), ne = 3 * r;
  int status = zero_order_hold(p->Pk, r, T, E);
  if (status != HG_OK) return status;
  /* Gf (NT x n): fh_k = Gf X */
  zero(Gf, NT * n);
  for (int i = 0; i < NT; ++i) {
    for (int j = 0; j < r; ++j) {
      real value = p->Fa[i * NQ + j];
      if (c->filter) { /* (1 - a) Wf Wf^T Fa */
        value = 0;
        for (int k = 0; k < pf; ++k) {
          real proj = 0;
          for (int l = 0; l < NT; ++l) proj += c->Wf[l * pf + k] * p->Fa[l * NQ + j];
          value += c->Wf[i * pf + k] * proj;
        }
        value *= 1 - c->a;
      }
      Gf[i * n + j] = value;
    }
    for (int k = 0; k < pf; ++k) Gf[i * n + iphi + k] = c->a * c->Wf[i * pf + k];
  }
  /* Cz = (M^-1 V_c)^T J^T Uz (r x pz) */
  for (int a = 0; a < r; ++a)
    for (int k = 0; k < pz; ++k) {
      real sum = 0;
      for (int i = 0; i < NQ; ++i)
        for (int l = 0; l < NT; ++l) sum += p->MinvV[i * NQ + a] * p->JtF[i * NT + l] * c->Uz[l * pz + k];
      Cz[a * NT + k] = sum;
    }
  /* Gv (r x n): v_k = Gv X */
  for (int a = 0; a < r; ++a) {
    for (int j = 0; j < n; ++j) {
      real sum = 0;
      for (int i = 0; i < NT; ++i) sum += p->Cf[a * NT + i] * Gf[i * n + j];
      Gv[a * n + j] = sum;
    }
    for (int j = 0; j < r; ++j) {
      Gv[a * n + j] += p->Ca[a * NQ + j];
      Gv[a * n + r + j] += p->Cv[a * NQ + j];
    }
    for (int k = 0; k < pz; ++k) Gv[a * n + iz + k] += Cz[a * NT + k];
  }
  zero(Acl, n * n);
  for (int i = 0; i < 2 * r; ++i) { /* x_{k+1} = Phi x + Gamma v */
    for (int j = 0; j < 2 * r; ++j) Acl[i * n + j] = E[i * ne + j];
    for (int a = 0; a < r; ++a) {
      const real gamma = E[i * ne + 2 * r + a];
      if (delay)
        Acl[i * n + iv + a] += gamma;
      else
        for (int j = 0; j < n; ++j) Acl[i * n + j] += gamma * Gv[a * n + j];
    }
  }
  for (int k = 0; k < pf; ++k) /* phi_{k+1} = Wf^T fh_k */
    for (int j = 0; j < n; ++j) {
      real sum = 0;
      for (int i = 0; i < NT; ++i) sum += c->Wf[i * pf + k] * Gf[i * n + j];
      Acl[(iphi + k) * n + j] = sum;
    }
  for (int k = 0; k < pz; ++k) { /* zeta_{k+1} = zeta_k - T Uz^T diag(ki) F fh_k */
    for (int j = 0; j < n; ++j) {
      real sum = 0;
      for (int i = 0; i < NT; ++i) {
        real row = 0;
        for (int l = 0; l < NT; ++l) row += c->Uz[l * pz + k] * c->KiF[l * NT + i];
        sum += row * Gf[i * n + j];
      }
      Acl[(iz + k) * n + j] = -T * sum;
    }
    Acl[(iz + k) * n + iz + k] += 1;
  }
  if (delay)
    for (int a = 0; a < r; ++a)
      for (int j = 0; j < n; ++j) Acl[(iv + a) * n + j] = Gv[a * n + j];
  return n;
}

/*
 * The uncontrolled subspace's poles (2 nu of them into re, im): b'' = -Gu b(t) + Gu b(kT), the
 * plant's gravity and J^T f_des felt continuously against the controller's held copy.
 * [b; b']_{k+1} = (Phi_u + Gamma_u [Gu 0]) [b; b']_k: poles exactly 1 when Gu = 0 (the double
 * integrators of the continuous loop), else 1 and the eigenvalues of cos(sqrt(Gu) T) (a real
 * arm: held gravity moves one pole of each pair off z = 1, by -Gu T^2 / 2 to first order).
 */
static NOINLINE int uncontrolled_poles(const sampled_plant *p, real T, real *re, real *im)
{
  real E[NE * NE], Mu[NZ * NZ];
  const int nu = p->nu, m = 2 * nu, ne = 3 * nu;
  int held = 0;
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nu; ++j)
      if (p->Gu[i * NQ + j] != 0) held = 1;
  if (!held) {
    for (int k = 0; k < m; ++k) {
      re[k] = 1;
      im[k] = 0;
    }
    return HG_OK;
  }
  int status = zero_order_hold(p->Gu, nu, T, E);
  if (status != HG_OK) return status;
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < m; ++j) {
      real value = E[i * ne + j];
      if (j < nu)
        for (int k = 0; k < nu; ++k) value += E[i * ne + m + k] * p->Gu[k * NQ + j];
      Mu[i * m + j] = value;
    }
  return eigenvalues_of_order(Mu, m, re, im);
}

/* The sampled-data poles (request and configuration checked): the loop's n_poles first, then
   the n_structural others (uncontrolled subspace, delay, unseen filter, unexcited integral). */
static NOINLINE int sampled_poles(const real *q, const selection *sel, const real *kp, const real *kv,
                                  const real *kf, const real *Ke, int formulation, real T, int delay,
                                  const real *kd, const real *ki, real tau_f, const real *f_des, real *re,
                                  real *im, int *n_poles, int *n_structural, real *radius)
{
  real Acl[NZ * NZ];
  sampled_plant p;
  sampled_controller c;
  int status = sampled_reduction(q, sel, formulation, kp, kv, kf, Ke, kd, f_des, &p);
  if (status == HG_OK) status = sampled_states(sel, kf, ki, T, tau_f, &c);
  if (status != HG_OK) return status;
  const int n = sampled_matrix(&p, &c, T, delay, Acl);
  if (n < 0) return n;
  status = eigenvalues_of_order(Acl, n, re, im);
  if (status != HG_OK) return status;
  *radius = spectral_radius(re, im, n);
  int k = n;
  if (p.nu > 0) {
    status = uncontrolled_poles(&p, T, re + k, im + k);
    if (status != HG_OK) return status;
    k += 2 * p.nu;
  }
  /* re, im are zero beyond n + 2 nu: the delay's poles at 0 (the held torque's directions that
     V_c^T M^-1 does not see), then the unseen filter's at a and the unexcited integral's at 1. */
  k += delay ? p.nu : 0;
  for (int i = 0; i < (c.filter ? NT - c.pf : 0); ++i) re[k++] = c.a;
  for (int i = 0; i < (c.integral ? NT - c.pz : 0); ++i) re[k++] = 1;
  *n_poles = n;
  *n_structural = k - n;
  return HG_OK;
}

/* Arguments checked (beyond NULL), then sampled_poles; every output zero on an error. */
static int sampled_checked(const real *q, const real *S, const real *kp, const real *kv, const real *kf,
                           const real *Ke, int formulation, real period, int delay, const real *kd,
                           const real *ki, real tau_f, const real *f_des, real *re, real *im, int *n_poles,
                           int *n_structural, real *radius)
{
  zero(re, NZ);
  zero(im, NZ);
  *n_poles = *n_structural = 0;
  *radius = 0;
  if (!all_finite(q, NQ) || !all_finite(S, NT * NT) || !all_finite(kp, NQ) || !all_finite(kv, NQ) ||
      !all_finite(kf, NT) || !all_finite(Ke, NT * NT) || !isfinite(period) || !all_finite(kd, NT) ||
      !all_finite(ki, NT) || !isfinite(tau_f) || !all_finite(f_des, NT))
    return HG_ERR_NONFINITE;
  int status = HG_OK;
  if (!(period > 0) || (delay != 0 && delay != 1) || tau_f < 0) status = HG_ERR_BAD_CONFIG;
  for (int i = 0; i < NT; ++i)
    if (kd[i] < 0 || ki[i] < 0) status = HG_ERR_BAD_CONFIG;
  selection sel;
  if (status == HG_OK) status = check_request(S, formulation, &sel);
  if (status == HG_OK)
    status = sampled_poles(q, &sel, kp, kv, kf, Ke, formulation, period, delay, kd, ki, tau_f, f_des, re, im,
                           n_poles, n_structural, radius);
  if (status == HG_OK && (!all_finite(re, NZ) || !all_finite(im, NZ) || !isfinite(*radius)))
    status = HG_ERR_NONFINITE;
  if (status != HG_OK) {
    zero(re, NZ);
    zero(im, NZ);
    *n_poles = *n_structural = 0;
    *radius = 0;
  }
  return status;
}

int HG_API(poles_sampled)(const real q[NQ], const real S[NT * NT], const real kp[NQ], const real kv[NQ],
                          const real kf[NT], const real Ke[NT * NT], int formulation, real period, int delay,
                          const real kd[NT], const real ki[NT], real tau_f, const real f_des[NT], real re[NZ],
                          real im[NZ], int *n_poles, int *n_structural, real *radius)
{
  if (!q || !S || !kp || !kv || !kf || !Ke || !kd || !ki || !f_des || !re || !im || !n_poles ||
      !n_structural || !radius)
    return HG_ERR_NULL;
  return sampled_checked(q, S, kp, kv, kf, Ke, formulation, period, delay, kd, ki, tau_f, f_des, re, im,
                         n_poles, n_structural, radius);
}

int HG_API(poles_sampled_batch)(int n, const real q[], const real S[NT * NT], const real kp[NQ],
                                const real kv[NQ], const real kf[NT], const real Ke[NT * NT], int formulation,
                                real period, int delay, const real kd[NT], const real ki[NT], real tau_f,
                                const real f_des[NT], real re[], real im[], int n_poles[], int n_structural[],
                                real radius[], int status[])
{
  int first = HG_OK;
  if (!q || !S || !kp || !kv || !kf || !Ke || !kd || !ki || !f_des || !re || !im || !n_poles ||
      !n_structural || !radius || !status)
    return HG_ERR_NULL;
  for (int i = 0; i < n; ++i) {
    status[i] = sampled_checked(q + i * NQ, S, kp, kv, kf, Ke, formulation, period, delay, kd, ki, tau_f,
                                f_des, re + i * NZ, im + i * NZ, n_poles + i, n_structural + i, radius + i);
    if (first == HG_OK) first = status[i];
  }
  return first;
}
