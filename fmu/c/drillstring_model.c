/* Drillstring FMU model core (C99). Equations: docs/fmu.md.
 *
 *   m qdd + (s_d c0 + Omega g) qd + (k0 + Omega^2 k2) q + r_theta dOmega/dt
 *       = f_bias + sum_j P_j^T F_j(P_j q, P_j qd, Omega) + P_bit^T F_bit
 *   dOmega/dt = (omega_td_set - Omega)/tau_td            (drive_mode 0)
 *             = (torque_motor - T_td(q))/J_td            (drive_mode 1)
 *
 * Integrator: trapezoidal rule (Newmark average acceleration) on the unknowns x = (a1, dOmega1),
 *
 *   q1 = q0 + h v0 + h^2/4 (a0 + a1),  v1 = v0 + h/2 (a0 + a1),  Omega1 = Omega0 + h/2 (w0 + w1),
 *   R(x) = m a1 + C(Om1) v1 + K(Om1) q1 + r_theta w1 - f(q1, v1, Om1) = 0,  w1 - phi(q1, Om1) = 0,
 *
 * solved by a simplified Newton iteration on the iteration matrix
 *
 *   A = [ m + h/2 Ct + h^2/4 Kt      r_theta + h/2 cO ]     Kt = K(Om_J) - sum_j P_j^T Dq_j P_j - bit
 *       [ -h^2/4 dphi/dq             1 - h/2 dphi/dOm ]     Ct = C(Om_J) - sum_j P_j^T Dv_j P_j - bit
 *
 * whose tangent blocks Kt, Ct are kept in the state and updated, not rebuilt: the local 3x3 contact
 * tangents D_j (analytic derivatives of eqs. 2-4) are frozen per candidate, and a candidate's
 * rank-3 correction P_j^T (D_j,new - D_j,frozen) P_j is applied only when its effect on A,
 * |P_j|^2 (h^2/4 |dDq| + h/2 |dDv|), exceeds a threshold (opening/closing contacts, stick-slip
 * transitions). The LU of A is reused across steps and refactored only when h changes or the
 * tangents were updated. Newton stops on the Hairer contraction estimate (eta |dx| < kappa, eta =
 * theta/(1-theta)); the starting guess extrapolates the accelerations of the last two steps.
 * Adaptive sub-steps inside each communication step (local error h^2/12 (a1 - a0), Zienkiewicz-Xie).
 * Candidates far from their wall keep their (tail) force while a rigorous bound shows they stay
 * far ("candidate skipping" below; DS_SKIP=0 in the environment turns it off).
 *
 * Dense kernels are written as column-oriented axpy loops (contiguous, fixed summation order:
 * the compiler vectorises them and results do not depend on the vector width).
 */
#include "model_core.h"
#include "ds_laws.h"
#include "ds_resources.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define DS_MAGIC "DSFMUBIN"
#define DS_FORMAT_VERSION 1u
#define DS_N_SCALARS 16
#define DS_N_INT_FIXED 8
#define DS_NB 100 /* bins of the stick-slip window */
#define DS_STATE_MAGIC 0x44534655u /* "DSFU" (state layout 4: padded tangents, cached projections, frozen candidates, pending increment; L differs from layout 3) */
#define N_AUX 12
/* Candidate skipping (docs/fmu.md, "Integrator"): a candidate more than 2 FZ_GAP off its wall at a
   synchronisation keeps the force of that instant while a rigorous bound shows it stays more than
   FZ_GAP off (and its lateral velocity changes by less than FZ_DV); DS_NG coordinate groups */
#define FZ_GAP 1e-3
#define FZ_DV 0.1
#define FZ_REL 0.005
#define DS_NG 16

typedef struct {
    int n, nc, nout, m_identity, k0_diagonal;
    int *out_idx;
    /* scalars */
    double Omega0, T_s, H_s, WOB_s, TOB_s, R_b, k_bit0, c_bit0, c_ax, q_ref;
    double *m, *c0, *g, *k0, *k2, *r_theta, *f_bias, *T_row, *H_row; /* row-major, as in the file */
    double *P_bit, *bit_s; /* 4 x n rows (u, v, w, theta_z), static (4) */
    double *P_c, *c_s;     /* (3 nc) x n rows (u, v, theta_z per node), static (3 nc) */
    double *j0, *Re, *kc, *lk, *cc, *lc, *mus, *mud, *vr;
    double *blob;          /* all doubles of the file, owned */
    int *iblob;
    /* derived at load time (the resource file format is unchanged) */
    int ld;                /* n rounded up to a multiple of 4: leading dimension of the padded copies */
    int R, R4;             /* 3 nc + 4 rows of Pe; R rounded up to a multiple of 4 */
    double *PeT;           /* n x R4: Pe transposed (row j = coordinate j at every row of Pe), zero padded */
    double *Pe;            /* R x ld row-major, zero padded: P_c (u, v, theta_z per candidate), then P_bit */
    double *c0c, *gc, *k2c; /* column-major copies of c0, g, k2 (n columns of ld) */
    double *k0c, *mc;      /* column-major k0 (only when not diagonal), m */
    double *k0d;           /* diagonal of k0 */
    double *mi_r;          /* m^-1 r_theta */
    double *Pmr;           /* Pe m^-1 r_theta (R) */
    double *m_lu; int *m_piv; /* LU of m (column-major, ld) */
    double *xi;            /* sqrt(1 - mu_d/mu_s) of eq. 4 per candidate */
    double *pn;            /* |P_j|_F^2: scale of candidate j's rank-3 term in A */
    double pn_bit;         /* |P_w|^2 + |P_theta|^2 at the bit */
    double *dblk;          /* one block for the derived doubles */
    int ng;                /* coordinate groups of the skip bound: group g = coordinates gs[g] .. gs[g + 1] - 1 */
    int *gs;
    double *Sg;            /* nc x ng: |P_j[u, v] restricted to group g|_F (candidate skipping) */
    float *Pf;             /* nc x 2 x ld: float copy of the u, v rows of P_c (the skip test) */
    double *puv;           /* |P_j[u, v]|_F */
    uint64_t resource_id;  /* FNV-1a checksum of drillstring.bin (its last 8 bytes) */
} DSModel;

struct DSInstance {
    char *name;
    ds_log_fn log;
    void *log_env;
    int logging_on;
    DSModel M;
    /* state block: everything that defines the future of the run (copied by Get/SetFMUstate) */
    double *S;
    double *S0; /* the state at the start of the current doStep (rollback after a failed step) */
    size_t L;
    size_t o_val, o_q, o_v, o_a, o_om, o_omd, o_h, o_nsteps, o_ap, o_hp, o_jvalid, o_jstale, o_eta,
        o_dirty, o_cstale, o_Kt, o_Ct, o_cO, o_OmJ, o_sdJ, o_Dc, o_Db, o_lu, o_piv, o_gen, o_cur, o_slot, o_ssi, o_dyn, o_aux,
        o_Y, o_fz, o_fzF, o_fzm, o_fzq, o_fzv, o_fzf, o_nfz, o_pend, o_dxp;
    int lda; /* leading dimension of the LU slots: round4(n + 1) */
    /* workspace (no allocation in doStep) */
    double *y, *yd, *F, *W, *f, *R, *x, *x0, *dx, *q1, *v1, *tmp, *kq, *Yx, *xp;
    int *piv, *js; /* js, Dls: the candidates of a tangent update and their changes */
    double *Dls;
    int (*step)(DSInstance *, double, double *); /* try_step, baseline or AVX2/FMA compilation */
    void (*law_f)(int, double, double, double, const double *, const double *, const double *, const double *,
                  const double *, const double *, const double *, const double *, const double *, const double *,
                  double *); /* law_loop_f: forces of one block of candidates (baseline or AVX2) */
    void (*law_fd)(int, double, double, double, const double *, const double *, const double *, const double *,
                   const double *, const double *, const double *, const double *, const double *, const double *,
                   double *); /* law_loop_fd: forces and tangents */
    int simd;
    int k_only; /* 1 inside the equilibrium Newton: tangent updates leave Ct alone (rebuilt before the first step) */
    int skip;   /* candidate skipping on (DS_SKIP=0 in the environment turns it off) */
    double *dg; /* 2 ng + 2 ld: group norms of q1 - q_E, v1 - v_E, then q1 - q_E, v1 - v_E */
    double rho; /* predictor ratio h/h_prev of the current step */
    unsigned char *rel; int *relj, nrel; /* candidates released in the current force evaluation */
};

/* ------------------------------------------------------------------ shared boilerplate */
#define DS_N_DYN(d) (2 * (d)->M.nout + 2 * (d)->M.n)
#define DS_KICK_NOTE ""
#include "ds_core_common.h"

/* ------------------------------------------------------------------ resources */
static int derive_model(DSModel *M);
static int round4(int n);

static int load_model(DSInstance *d, const char *loc) {
    DSModel *M = &d->M;
    uint32_t n_int;
    uint64_t n_dbl, expect;
    int n, nc, nout;
    double *p;
    DSResources r;
    char *path;
    int st = ds_read_resources(d, loc, DS_MAGIC, "drillstring FMU data file", DS_FORMAT_VERSION, DS_N_INT_FIXED, 1000000000ull, ds_fnv1a, &r);
    if (st != DS_OK) return st;
    path = r.path; M->iblob = r.ints; M->blob = r.dbls; M->resource_id = r.id;
    n_int = r.n_int; n_dbl = r.n_dbl;
    n = M->iblob[0]; nc = M->iblob[1]; nout = M->iblob[2];
    if (n < 1 || n > 5000 || nc < 0 || nc > 100000 || nout < 0 || nout > nc || (int)n_int != DS_N_INT_FIXED + nout) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: bad sizes n=%d nc=%d nout=%d", path, n, nc, nout);
        free(path); return DS_ERROR;
    }
    expect = DS_N_SCALARS + 5ull * n * n + 4ull * n + 4ull * n + 4 + 3ull * nc * n + 3ull * nc + 9ull * nc;
    if (n_dbl != expect) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: %lu doubles, expected %lu for n=%d nc=%d", path,
               (unsigned long)n_dbl, (unsigned long)expect, n, nc);
        free(path); return DS_ERROR;
    }
    free(path);
    M->n = n; M->nc = nc; M->nout = nout;
    M->m_identity = M->iblob[3]; M->k0_diagonal = M->iblob[4];
    M->out_idx = M->iblob + DS_N_INT_FIXED;
    if (ds_check_out_idx(d, M->out_idx, nout, nc) != DS_OK) return DS_ERROR;
    p = M->blob;
    M->Omega0 = p[0]; M->T_s = p[1]; M->H_s = p[2]; M->WOB_s = p[3]; M->TOB_s = p[4]; M->R_b = p[5];
    M->k_bit0 = p[6]; M->c_bit0 = p[7]; M->c_ax = p[8]; M->q_ref = p[9];
    p += DS_N_SCALARS;
    M->m = p; p += n * n; M->c0 = p; p += n * n; M->g = p; p += n * n; M->k0 = p; p += n * n;
    M->k2 = p; p += n * n;
    M->r_theta = p; p += n; M->f_bias = p; p += n; M->T_row = p; p += n; M->H_row = p; p += n;
    M->P_bit = p; p += 4 * n; M->bit_s = p; p += 4;
    M->P_c = p; p += 3 * nc * n; M->c_s = p; p += 3 * nc;
    M->j0 = p; p += nc; M->Re = p; p += nc; M->kc = p; p += nc; M->lk = p; p += nc; M->cc = p; p += nc;
    M->lc = p; p += nc; M->mus = p; p += nc; M->mud = p; p += nc; M->vr = p; p += nc;
    if (ds_check_finite(d, M->blob, n_dbl) != DS_OK) return DS_ERROR;
    if (!(M->q_ref > 0.0) || !(M->R_b > 0.0)) {
        ds_log(d, DS_ERROR, "logStatusError", "resources: q_ref and R_b must be > 0");
        return DS_ERROR;
    }
    if (derive_model(M) != 0) {
        ds_log(d, DS_ERROR, "logStatusError", "resources: reduced mass matrix is singular (or out of memory)");
        return DS_ERROR;
    }
    return DS_OK;
}

/* ------------------------------------------------------------------ dense kernels */
/* All square matrices below are column-major with a padded leading dimension (a multiple of 4, the
 * padding rows zero): A(i, j) = A[i + j ld]. Vectors that multiply them or receive their columns
 * hold ld entries.
 *
 * HOT functions are the integrator's kernels. With GCC/Clang on x86 they are forced inline into
 * try_step, which is compiled twice: for the x86-64 baseline (SSE2) and with target("avx2,fma");
 * ds_new picks the clone once (__builtin_cpu_supports; DS_SIMD=0 in the environment forces the
 * baseline), so the binary runs on any x86-64. Other compilers get plain C99 static functions.
 * Reductions use four partial sums (lane l sums the entries i = l mod 4) added as (s0 + s1) +
 * (s2 + s3): the order is fixed, whatever the vector width. */
#if defined(__GNUC__) && (defined(__x86_64__) || defined(__i386__)) && !defined(DS_NO_SIMD)
#define DS_DISPATCH 1
#define HOT static inline __attribute__((always_inline))
#else
#define DS_DISPATCH 0
#define HOT static
#endif


static int round4(int n) { return (n + 3) & ~3; }

/* LU with partial pivoting (right-looking, column axpy updates), leading dimension lda.
   Returns 1 if singular. */
HOT int lu_factor(double *A, int lda, int *piv, int n) {
    int i, j, k, p;
    for (k = 0; k < n; k++) {
        double amax = 0.0, inv, *ck = A + (size_t)k * lda;
        p = k;
        for (i = k; i < n; i++) if (fabs(ck[i]) > amax) { amax = fabs(ck[i]); p = i; }
        piv[k] = p;
        if (amax == 0.0 || !isfinite(amax)) return 1;
        if (p != k)
            for (j = 0; j < n; j++) { double t = A[k + (size_t)j * lda]; A[k + (size_t)j * lda] = A[p + (size_t)j * lda]; A[p + (size_t)j * lda] = t; }
        inv = 1.0 / ck[k];
        for (i = k + 1; i < n; i++) ck[i] *= inv; /* column k of L */
        /* trailing update A(k+1:, j) -= L(k+1:, k) A(k, j), four columns per pass over L(:, k) */
        for (j = k + 1; j + 4 <= n; j += 4) {
            double *c0 = A + (size_t)j * lda, *c1 = c0 + lda, *c2 = c1 + lda, *c3 = c2 + lda;
            double a0 = c0[k], a1 = c1[k], a2 = c2[k], a3 = c3[k];
            for (i = k + 1; i < n; i++) { double l = ck[i]; c0[i] -= l * a0; c1[i] -= l * a1; c2[i] -= l * a2; c3[i] -= l * a3; }
        }
        for (; j < n; j++) {
            double *cj = A + (size_t)j * lda, akj = cj[k];
            for (i = k + 1; i < n; i++) cj[i] -= ck[i] * akj;
        }
    }
    return 0;
}

/* solve A x = b in place with the factors of lu_factor */
HOT void lu_solve(const double *A, int lda, const int *piv, int n, double *b) {
    int i, k;
    for (k = 0; k < n; k++) { int p = piv[k]; if (p != k) { double t = b[k]; b[k] = b[p]; b[p] = t; } }
    for (k = 0; k < n; k++) { const double *ck = A + (size_t)k * lda; double bk = b[k]; if (bk != 0.0) for (i = k + 1; i < n; i++) b[i] -= ck[i] * bk; }
    for (k = n - 1; k >= 0; k--) { const double *ck = A + (size_t)k * lda; double bk = b[k] / ck[k]; b[k] = bk; if (bk != 0.0) for (i = 0; i < k; i++) b[i] -= ck[i] * bk; }
}

/* y += a x */
HOT void axpy(int n, double a, const double *x, double *y) {
    int i;
    for (i = 0; i < n; i++) y[i] += a * x[i];
}

static double dot(int n, const double *x, const double *y) {
    int i; double s = 0.0;
    for (i = 0; i < n; i++) s += x[i] * y[i];
    return s;
}

/* y (+)= P x with the transposed copy PT of P (n rows of R4 = rows rounded up to 4, zero padded):
   contiguous axpys over the rows of P, four columns of P per pass over y */
HOT void project(const double *PT, int R4, int n, const double *x, double *y, int accumulate) {
    int j, r;
    if (!accumulate) memset(y, 0, sizeof(double) * R4);
    for (j = 0; j + 4 <= n; j += 4) {
        const double *c0 = PT + (size_t)j * R4, *c1 = c0 + R4, *c2 = c1 + R4, *c3 = c2 + R4;
        double x0 = x[j], x1 = x[j + 1], x2 = x[j + 2], x3 = x[j + 3];
        for (r = 0; r < R4; r++) y[r] += (c0[r] * x0 + c1[r] * x1) + (c2[r] * x2 + c3[r] * x3);
    }
    for (; j < n; j++) {
        const double *cj = PT + (size_t)j * R4;
        double xj = x[j];
        for (r = 0; r < R4; r++) y[r] += cj[r] * xj;
    }
}

/* the same for two vectors at once: y = P x, z = P w */
HOT void project2(const double *PT, int R4, int n, const double *x, const double *w, double *y, double *z) {
    int j, r;
    memset(y, 0, sizeof(double) * R4);
    memset(z, 0, sizeof(double) * R4);
    for (j = 0; j + 4 <= n; j += 4) {
        const double *c0 = PT + (size_t)j * R4, *c1 = c0 + R4, *c2 = c1 + R4, *c3 = c2 + R4;
        double x0 = x[j], x1 = x[j + 1], x2 = x[j + 2], x3 = x[j + 3];
        double w0 = w[j], w1 = w[j + 1], w2 = w[j + 2], w3 = w[j + 3];
        for (r = 0; r < R4; r++) {
            y[r] += (c0[r] * x0 + c1[r] * x1) + (c2[r] * x2 + c3[r] * x3);
            z[r] += (c0[r] * w0 + c1[r] * w1) + (c2[r] * w2 + c3[r] * w3);
        }
    }
    for (; j < n; j++) {
        const double *cj = PT + (size_t)j * R4;
        double xj = x[j], wj = w[j];
        for (r = 0; r < R4; r++) { y[r] += cj[r] * xj; z[r] += cj[r] * wj; }
    }
}

/* out (column-major, leading dimension ld, padding zero) = transpose of the row-major n x n in */
static void to_colmajor(const double *in, double *out, int n, int ld) {
    int i, j;
    for (i = 0; i < n; i++) for (j = 0; j < n; j++) out[i + (size_t)j * ld] = in[(size_t)i * n + j];
}

/* derived data of the model (load time): padded column-major copies, the extended projection
   matrix Pe, the LU of m, law constants */
static int derive_model(DSModel *M) {
    int n = M->n, nc = M->nc, ld = round4(n), R = 3 * nc + 4, i, j, r;
    int R4 = round4(R);
    size_t nl = (size_t)n * ld, need = (size_t)R * ld + (size_t)n * R4 + 3 * nl + (M->k0_diagonal ? 0 : nl) + 2 * nl + 2 * (size_t)ld +
                                       (size_t)R4 + 2 * (size_t)nc + 1;
    double *p;
    M->ld = ld;
    M->R = R;
    M->dblk = (double *)calloc(need, sizeof(double));
    M->m_piv = (int *)calloc((size_t)n, sizeof(int));
    if (!M->dblk || !M->m_piv) return 1;
    p = M->dblk;
    M->Pe = p; p += (size_t)R * ld;
    M->PeT = p; p += (size_t)n * R4;
    M->R4 = R4;
    M->c0c = p; p += nl; M->gc = p; p += nl; M->k2c = p; p += nl;
    M->k0c = NULL;
    if (!M->k0_diagonal) { M->k0c = p; p += nl; to_colmajor(M->k0, M->k0c, n, ld); }
    M->mc = p; p += nl; M->m_lu = p; p += nl;
    M->k0d = p; p += ld; M->mi_r = p; p += ld; M->Pmr = p; p += R4;
    M->xi = p; p += nc; M->pn = p; p += nc;
    for (r = 0; r < 3 * nc; r++) memcpy(M->Pe + (size_t)r * ld, M->P_c + (size_t)r * n, sizeof(double) * n);
    for (r = 0; r < 4; r++) memcpy(M->Pe + (size_t)(3 * nc + r) * ld, M->P_bit + (size_t)r * n, sizeof(double) * n);
    for (r = 0; r < R; r++) for (j = 0; j < n; j++) M->PeT[(size_t)j * R4 + r] = M->Pe[(size_t)r * ld + j];
    to_colmajor(M->c0, M->c0c, n, ld); to_colmajor(M->g, M->gc, n, ld); to_colmajor(M->k2, M->k2c, n, ld);
    to_colmajor(M->m, M->mc, n, ld);
    for (i = 0; i < n; i++) M->k0d[i] = M->k0[(size_t)i * n + i];
    memcpy(M->m_lu, M->mc, sizeof(double) * nl);
    if (lu_factor(M->m_lu, ld, M->m_piv, n) != 0) return 1;
    memcpy(M->mi_r, M->r_theta, sizeof(double) * n);
    if (!M->m_identity) lu_solve(M->m_lu, ld, M->m_piv, n, M->mi_r);
    project(M->PeT, R4, n, M->mi_r, M->Pmr, 0);
    for (j = 0; j < nc; j++) {
        double mus = M->mus[j], mud = M->mud[j] > mus ? mus : M->mud[j];
        const double *Pj = M->P_c + (size_t)3 * j * n;
        M->xi[j] = mus > 0.0 ? sqrt(1.0 - mud / mus) : 0.0;
        M->pn[j] = dot(3 * n, Pj, Pj);
    }
    M->pn_bit = dot(n, M->P_bit + 2 * n, M->P_bit + 2 * n) + dot(n, M->P_bit + 3 * n, M->P_bit + 3 * n);
    /* skip bound: ng contiguous groups of coordinates, per candidate the Frobenius norm of its u, v
       rows over each group (|P_j[u,v] dq| <= sum_g Sg(j, g) |dq_g|) */
    M->ng = n < DS_NG ? n : DS_NG;
    M->gs = (int *)calloc((size_t)M->ng + 1, sizeof(int));
    M->Sg = (double *)calloc((size_t)nc * M->ng + 1, sizeof(double));
    M->Pf = (float *)calloc((size_t)2 * nc * ld + 1, sizeof(float));
    M->puv = (double *)calloc((size_t)nc + 1, sizeof(double));
    if (!M->gs || !M->Sg || !M->Pf || !M->puv) return 1;
    for (j = 0; j < nc; j++) {
        const double *pu = M->P_c + (size_t)3 * j * n, *pv = pu + n;
        double t = 0.0;
        for (r = 0; r < n; r++) {
            M->Pf[(size_t)2 * j * ld + r] = (float)pu[r];
            M->Pf[(size_t)(2 * j + 1) * ld + r] = (float)pv[r];
            t += pu[r] * pu[r] + pv[r] * pv[r];
        }
        M->puv[j] = sqrt(t);
    }
    for (i = 0; i <= M->ng; i++) M->gs[i] = (int)(((long)i * n) / M->ng);
    for (j = 0; j < nc; j++)
        for (i = 0; i < M->ng; i++) {
            const double *pu = M->P_c + (size_t)3 * j * n, *pv = pu + n;
            double t = 0.0;
            for (r = M->gs[i]; r < M->gs[i + 1]; r++) t += pu[r] * pu[r] + pv[r] * pv[r];
            M->Sg[(size_t)j * M->ng + i] = sqrt(t);
        }
    return 0;
}

/* ------------------------------------------------------------------ laws */
static inline LawPar law_par(const DSModel *M, int j) {
    LawPar p;
    p.j0 = M->j0[j]; p.lk = M->lk[j]; p.lc = M->lc[j]; p.kc = M->kc[j]; p.cc = M->cc[j]; p.Re = M->Re[j];
    p.mus = M->mus[j]; p.mud = M->mud[j]; p.xi = M->xi[j]; p.vr = M->vr[j];
    return p;
}

/* one candidate, exact arctangent (outputs, initialisation) */
static void contact_law(const DSInstance *d, int j, double u, double v, double ud, double vd, double thd,
                        double Om, double F[3], double *N_out, double *G_out, double *D) {
    LawPar p = law_par(&d->M, j);
    double N, G, nearw;
    law_body(&p, VAL(d, VR_MU_SCALE), VAL(d, VR_CONTACT_DAMPING_SCALE), u, v, ud, vd, thd, Om, 1, F, &N, &G, D, &nearw);
    if (N_out) *N_out = N;
    if (G_out) *G_out = G;
}

/* Structure-of-arrays workspace of laws_all, in blocks of LW_B candidates: candidate j's entry of
   array k is W[LW(k, j)]. Arrays: inputs u, v, ud, vd, thd (total local displacements and
   velocities), outputs F_x, F_y, T_z, N, G, near (1: redo with the exact arctangent), then the ND
   tangent entries D_k. The fixed stride LW_B lets the compiler see that the arrays do not overlap. */
enum { LW_U, LW_V, LW_UD, LW_VD, LW_THD, LW_FX, LW_FY, LW_TZ, LW_N, LW_G, LW_NEAR, LW_D, LW_COUNT = LW_D + ND };
#define LW_B 64
#define LW(k, j) ((size_t)((j) / LW_B) * (LW_COUNT * LW_B) + (size_t)(k) * LW_B + (size_t)((j) % LW_B))

/* the vectorisable loop of laws_all: restrict parameters (the outputs alias none of the inputs),
   contiguous arrays, no calls, selects only */
ALWAYS_INLINE void law_loop(
    int nc, double msc, double csc, double Om, const double *restrict j0, const double *restrict lk,
    const double *restrict lc, const double *restrict kc, const double *restrict cc, const double *restrict Re,
    const double *restrict mus, const double *restrict mud, const double *restrict xi, const double *restrict vr,
    const double *in, double *out, int want_D) { /* in, out: one block of W (the same pointer) */
    int j;
    for (j = 0; j < nc; j++) {
        LawPar p;
        double F[3], N, G, nearw, D[ND];
        p.j0 = j0[j]; p.lk = lk[j]; p.lc = lc[j]; p.kc = kc[j]; p.cc = cc[j]; p.Re = Re[j];
        p.mus = mus[j]; p.mud = mud[j]; p.xi = xi[j]; p.vr = vr[j];
        law_body(&p, msc, csc, in[LW_U * LW_B + j], in[LW_V * LW_B + j], in[LW_UD * LW_B + j], in[LW_VD * LW_B + j],
                 in[LW_THD * LW_B + j], Om, 0, F, &N, &G, want_D ? D : NULL, &nearw);
        out[LW_FX * LW_B + j] = F[0]; out[LW_FY * LW_B + j] = F[1]; out[LW_TZ * LW_B + j] = F[2];
        out[LW_N * LW_B + j] = N; out[LW_G * LW_B + j] = G; out[LW_NEAR * LW_B + j] = nearw;
        if (want_D) { /* written out: a loop here would keep the outer loop from being vectorised */
            double *o = out + LW_D * LW_B + j;
            o[0] = D[0]; o[LW_B] = D[1]; o[2 * LW_B] = D[2]; o[3 * LW_B] = D[3]; o[4 * LW_B] = D[4]; o[5 * LW_B] = D[5];
            o[6 * LW_B] = D[6]; o[7 * LW_B] = D[7]; o[8 * LW_B] = D[8]; o[9 * LW_B] = D[9]; o[10 * LW_B] = D[10];
            o[11 * LW_B] = D[11]; o[12 * LW_B] = D[12]; o[13 * LW_B] = D[13]; o[14 * LW_B] = D[14];
            o[15 * LW_B] = D[15]; o[16 * LW_B] = D[16]; o[17 * LW_B] = D[17];
        }
    }
}

/* non-inlined instances: their restrict parameters are what lets the compiler vectorise */
#define LAW_LOOP_ARGS                                                                                               \
    int nc, double msc, double csc, double Om, const double *restrict j0, const double *restrict lk,            \
        const double *restrict lc, const double *restrict kc, const double *restrict cc, const double *restrict Re, \
        const double *restrict mus, const double *restrict mud, const double *restrict xi,                          \
        const double *restrict vr, double *restrict w
#define LAW_LOOP_PASS nc, msc, csc, Om, j0, lk, lc, kc, cc, Re, mus, mud, xi, vr, w, w
static NOINLINE void law_loop_f(LAW_LOOP_ARGS) { law_loop(LAW_LOOP_PASS, 0); }
static NOINLINE void law_loop_fd(LAW_LOOP_ARGS) { law_loop(LAW_LOOP_PASS, 1); }
#if DS_DISPATCH /* the AVX2 compilations (same operations, no contraction under -std=c99: same results) */
__attribute__((target("avx2,fma"))) static NOINLINE void law_loop_f_avx2(LAW_LOOP_ARGS) { law_loop(LAW_LOOP_PASS, 0); }
__attribute__((target("avx2,fma"))) static NOINLINE void law_loop_fd_avx2(LAW_LOOP_ARGS) { law_loop(LAW_LOOP_PASS, 1); }
#endif

/* every candidate at the local state (y, yd) of the workspace into the structure-of-arrays
   block d->W (LW_* above). One vectorised loop over the candidates, then the exact-arctangent
   redo of those within ~5e-13 m of the wall (law_body). */
/* candidates b .. b + m - 1 (within one LW_B block of W) */
HOT void laws_block(DSInstance *d, double Om, int want_D, int b, int m) {
    const DSModel *M = &d->M;
    int j, k;
    double msc = VAL(d, VR_MU_SCALE), csc = VAL(d, VR_CONTACT_DAMPING_SCALE), *W = d->W, nnear = 0.0;
    const double *y = d->y, *yd = d->yd, *cs = M->c_s;
    for (j = b; j < b + m; j++) {
        W[LW(LW_U, j)] = cs[3 * j] + y[3 * j];
        W[LW(LW_V, j)] = cs[3 * j + 1] + y[3 * j + 1];
        W[LW(LW_UD, j)] = yd[3 * j];
        W[LW(LW_VD, j)] = yd[3 * j + 1];
        W[LW(LW_THD, j)] = yd[3 * j + 2];
    }
    (want_D ? d->law_fd : d->law_f)(m, msc, csc, Om, M->j0 + b, M->lk + b, M->lc + b, M->kc + b, M->cc + b, M->Re + b,
                                    M->mus + b, M->mud + b, M->xi + b, M->vr + b, W + LW(0, b));
    for (j = b; j < b + m; j++) nnear += W[LW(LW_NEAR, j)];
    if (nnear > 0.0)
        for (j = b; j < b + m; j++)
            if (W[LW(LW_NEAR, j)] != 0.0) {
                double F[3], N, G, D[ND];
                contact_law(d, j, W[LW(LW_U, j)], W[LW(LW_V, j)], W[LW(LW_UD, j)], W[LW(LW_VD, j)], W[LW(LW_THD, j)], Om, F, &N, &G,
                            want_D ? D : NULL);
                W[LW(LW_FX, j)] = F[0]; W[LW(LW_FY, j)] = F[1]; W[LW(LW_TZ, j)] = F[2];
                W[LW(LW_N, j)] = N; W[LW(LW_G, j)] = G;
                if (want_D) for (k = 0; k < ND; k++) W[LW(LW_D + k, j)] = D[k];
            }
}

HOT void laws_all(DSInstance *d, double Om, int want_D) {
    int b, nc = d->M.nc;
    for (b = 0; b < nc; b += LW_B) laws_block(d, Om, want_D, b, nc - b < LW_B ? nc - b : LW_B);
}


/* bit-rock law (ds_laws.h) with this instance's parameters */
static void bit_local(const DSInstance *d, double w, double wd, double om_bit, double *WOB, double *TOB) {
    const DSModel *M = &d->M;
    ds_bit_law(d->S + d->o_val, M->bit_s[2], M->WOB_s, M->c_ax, M->R_b, w, wd, om_bit, WOB, TOB);
}

/* bit tangent by forward differences on (w, wd, thd, Om) (om_bit = Om + thd):
   Db[0..3] = d(-WOB)/d(.), Db[4..7] = d(-TOB)/d(.) */
static void bit_tangent(const DSInstance *d, const double bq[4], const double bv[4], double Om, double Db[8]) {
    const DSModel *M = &d->M;
    double xb[4], hb[4], W0, T0, W1, T1;
    int k;
    xb[0] = M->bit_s[2] + bq[2]; xb[1] = bv[2]; xb[2] = bv[3]; xb[3] = Om;
    hb[0] = 1e-9; hb[1] = 1e-6; hb[2] = hb[3] = 1e-6;
    bit_local(d, xb[0], xb[1], xb[3] + xb[2], &W0, &T0);
    for (k = 0; k < 4; k++) {
        double xs[4];
        memcpy(xs, xb, sizeof xs);
        xs[k] += hb[k];
        bit_local(d, xs[0], xs[1], xs[3] + xs[2], &W1, &T1);
        Db[k] = -(W1 - W0) / hb[k];
        Db[4 + k] = -(T1 - T0) / hb[k];
    }
}

/* ------------------------------------------------------------------ forces */
/* The local perturbations of the candidates and the bit, y = Pe q, yd = Pe qd (Pe = [P_c; P_bit],
 * R = 3 nc + 4 rows), live in the workspace (y, yd). Given them, f = f_bias + sum_j P_j^T F_j +
 * P_bit^T F_bit; fills aux [WOB, TOB, N_max, n_contacts]. f has ld entries (padding 0).
 *
 * In the integrator the projections are not recomputed from q1, v1: the trapezoidal rule makes
 * q1 = q0 + h v0 + h^2/4 (a0 + x) and v1 = v0 + h/2 (a0 + x) linear in the unknown x, so with
 * Yq = Pe q0, Yv = Pe v0, Ya = Pe a0 kept in the state and Yx = Pe x updated by the projection of
 * each Newton increment, y = Yq + h Yv + h^2/4 (Ya + Yx), yd = Yv + h/2 (Ya + Yx): ONE projection
 * (of dx) per force evaluation instead of two (of q1 and v1), fused with the laws and the
 * transposed product in one pass over Pe (each candidate's three rows are read once). */
/* f += P_j^T F_j for the candidates b .. b + m - 1, with the forces laws_block left in W; the
   largest normal force and the number in contact are carried in *Nmax, *ncont */
HOT void backproject_block(DSInstance *d, int b, int m, double *f, double *Nmax, double *ncont, const double *frozen) {
    const DSModel *M = &d->M;
    int ld = M->ld, i, j;
    const double *W = d->W;
    for (j = b; j < b + m; j++) {
        if (frozen && frozen[j] != 0.0) continue; /* its force is in the frozen sum */
        {
        const double *pu = M->Pe + (size_t)3 * j * ld, *pv = pu + ld, *pt = pv + ld;
        double fu = W[LW(LW_FX, j)], fv = W[LW(LW_FY, j)], ft = W[LW(LW_TZ, j)], N = W[LW(LW_N, j)];
        if (N > *Nmax) *Nmax = N;
        if (W[LW(LW_G, j)] > 0.0) *ncont += 1.0;
        for (i = 0; i < ld; i++) f[i] += (pu[i] * fu + pv[i] * fv) + pt[i] * ft;
        }
    }
}

HOT void bit_apply(DSInstance *d, double Om, double *f, double Nmax, double ncont) {
    const DSModel *M = &d->M;
    int ld = M->ld, R3 = 3 * M->nc, i;
    const double *pw = M->Pe + (size_t)(R3 + 2) * ld, *pt = pw + ld, *by = d->y + R3, *bv = d->yd + R3;
    double WOB, TOB;
    bit_local(d, M->bit_s[2] + by[2], bv[2], Om + bv[3], &WOB, &TOB);
    for (i = 0; i < ld; i++) f[i] -= pw[i] * WOB + pt[i] * TOB;
    d->S[d->o_aux + 0] = WOB; d->S[d->o_aux + 1] = TOB; d->S[d->o_aux + 2] = Nmax; d->S[d->o_aux + 3] = ncont;
    d->S[d->o_aux + 4] += 1.0;
}

HOT void f_init(const DSModel *M, double *f) {
    memcpy(f, M->f_bias, sizeof(double) * M->n);
    memset(f + M->n, 0, sizeof(double) * (M->ld - M->n));
}

/* f at (q, qd, Om) from the full projections (initialisation, outputs, input changes) */
HOT void forces(DSInstance *d, const double *q, const double *qd, double Om, double *f) {
    DSModel *M = &d->M;
    int n = M->n;
    double Nmax = 0.0, ncont = 0.0;
    project2(M->PeT, M->R4, n, q, qd, d->y, d->yd);
    f_init(M, f);
    laws_all(d, Om, 0);
    backproject_block(d, 0, M->nc, f, &Nmax, &ncont, NULL);
    bit_apply(d, Om, f, Nmax, ncont);
}

/* out[0..2] += the dot products of the three rows p0, p0 + ld, p0 + 2 ld with x (ld entries, a
   multiple of 4; four partial sums per row added as (s0 + s1) + (s2 + s3)) */
#if defined(__GNUC__)
typedef double v4d __attribute__((vector_size(32)));
#endif
HOT void dot3_acc(const double *p0, int ld, const double *x, double *out) {
    const double *p1 = p0 + ld, *p2 = p1 + ld;
    int i;
#if defined(__GNUC__)
    v4d a = {0.0, 0.0, 0.0, 0.0}, b = a, c = a;
    for (i = 0; i < ld; i += 4) {
        v4d xv, u0, u1, u2;
        memcpy(&xv, x + i, sizeof xv); memcpy(&u0, p0 + i, sizeof u0);
        memcpy(&u1, p1 + i, sizeof u1); memcpy(&u2, p2 + i, sizeof u2);
        a += u0 * xv;
        b += u1 * xv;
        c += u2 * xv;
    }
    out[0] += (a[0] + a[1]) + (a[2] + a[3]);
    out[1] += (b[0] + b[1]) + (b[2] + b[3]);
    out[2] += (c[0] + c[1]) + (c[2] + c[3]);
#else
    double a[4] = {0, 0, 0, 0}, b[4] = {0, 0, 0, 0}, c[4] = {0, 0, 0, 0};
    int l;
    for (i = 0; i < ld; i += 4)
        for (l = 0; l < 4; l++) { a[l] += p0[i + l] * x[i + l]; b[l] += p1[i + l] * x[i + l]; c[l] += p2[i + l] * x[i + l]; }
    out[0] += (a[0] + a[1]) + (a[2] + a[3]);
    out[1] += (b[0] + b[1]) + (b[2] + b[3]);
    out[2] += (c[0] + c[1]) + (c[2] + c[3]);
#endif
}

/* ------------------------------------------------------------------ candidate skipping
 * At every synchronisation of the projections (fz_refresh, every SYNC_EVERY accepted steps and
 * after every change of the state outside the step) a candidate whose gap to its wall exceeds
 * 2 FZ_GAP and whose lateral speed is below FZ_DV is frozen: its force F_j of that instant is
 * kept, P_j^T F_j summed once into f_frz, and its rows of P are no longer read (no projection of
 * the Newton increments, no law, no back-projection, no tangent update). At every force
 * evaluation the bound
 *   |P_j[u,v] (q1 - q_E)| <= sum_g Sg(j, g) |q1_g - q_E,g|   (Cauchy-Schwarz per group of coordinates)
 * (q_E: q at the synchronisation; likewise for v1) releases the candidate before its gap could
 * fall below FZ_GAP or its lateral velocity change by FZ_DV: its cached projections are
 * recomputed from the state at the step start, its term leaves f_frz, and it is evaluated
 * exactly from then on. While frozen a candidate stays more than FZ_GAP off its wall, where the
 * law is its smooth tail: N = K_c G + C_c G' with K_c G = -k_c/(pi^2 lam_k) (1 + O(1e-9)) and
 * |C_c G'| <= c_c |G'|/(pi^2 lam_c FZ_GAP) (|G'| <= 2 FZ_DV); the force kept differs from the exact
 * one by at most 2 |N|max sqrt(1 + mu_s^2) per candidate (docs/fmu.md gives the numbers). */

/* candidate j leaves the frozen set during a step: exact cached projections of the step start
   (q0, v0, a0, a_prev) and of the iterate x, its term out of f_frz */
HOT void fz_release(DSInstance *d, int j, const double *x) {
    const DSModel *M = &d->M;
    int ld = M->ld, R = M->R, a, i;
    const double *pu = M->Pe + (size_t)3 * j * ld, *pv = pu + ld, *pt = pv + ld, *Fj = d->S + d->o_fzF + 3 * j;
    const double *src[4];
    double *Y = d->S + d->o_Y, *ff = d->S + d->o_fzf, t[3];
    src[0] = d->S + d->o_q; src[1] = d->S + d->o_v; src[2] = d->S + d->o_a; src[3] = d->S + d->o_ap;
    for (a = 0; a < 4; a++) {
        t[0] = t[1] = t[2] = 0.0;
        dot3_acc(pu, ld, src[a], t);
        for (i = 0; i < 3; i++) Y[(size_t)a * R + 3 * j + i] = t[i];
    }
    t[0] = t[1] = t[2] = 0.0;
    dot3_acc(pu, ld, x, t);
    for (i = 0; i < 3; i++) d->Yx[3 * j + i] = t[i];
    for (i = 0; i < ld; i++) ff[i] -= (pu[i] * Fj[0] + pv[i] * Fj[1]) + pt[i] * Fj[2];
    d->S[d->o_fz + j] = 0.0;
    d->S[d->o_nfz] -= 1.0;
    d->S[d->o_aux + 11] += 1.0;
    d->relj[d->nrel++] = j;
}

/* the bound at the iterate (q1, v1, x): releases the frozen candidates it no longer covers */
HOT void fz_check(DSInstance *d, const double *q1, const double *v1, const double *x) {
    const DSModel *M = &d->M;
    int ng = M->ng, nc = M->nc, g, i, j;
    const double *qE = d->S + d->o_fzq, *vE = d->S + d->o_fzv, *fl = d->S + d->o_fz, *mg = d->S + d->o_fzm;
    double *dq = d->dg, *dv = d->dg + ng, *wq = d->dg + 2 * ng, *wv_ = wq + M->ld, nq = 0.0, nv = 0.0;
    int n = M->n;
    for (g = 0; g < ng; g++) {
        double sq = 0.0, sv = 0.0;
        for (i = M->gs[g]; i < M->gs[g + 1]; i++) {
            double a = q1[i] - qE[i], b = v1[i] - vE[i];
            wq[i] = a; wv_[i] = b;
            sq += a * a; sv += b * b;
        }
        nq += sq; nv += sv;
        /* rounding: relative 1e-9 on the norms, 1e-12 m (m/s) absolute on the bounds below */
        dq[g] = sqrt(sq) * (1.0 + 1e-9); dv[g] = sqrt(sv) * (1.0 + 1e-9);
    }
    nq = sqrt(nq); nv = sqrt(nv);
    for (j = 0; j < nc; j++)
        if (fl[j] != 0.0) {
            const double *sg = M->Sg + (size_t)j * ng;
            double bq = 1e-12, bv = 1e-12;
            for (g = 0; g < ng; g++) { bq += sg[g] * dq[g]; bv += sg[g] * dv[g]; }
            if (bq < mg[j] && bv < FZ_DV) continue;
            /* the group bound does not cover it: the displacement itself, from the float copy of
               P_j[u,v] (products and sums in double), plus the rounding of the copy,
               |P - fl(P)|_F <= 2^-24 |P|_F, times |dq| */
            {
                const float *pu = M->Pf + (size_t)2 * j * M->ld, *pv = pu + M->ld;
                double su = 0.0, sv = 0.0, wu = 0.0, wv = 0.0;
                if (bq >= mg[j]) {
                    for (i = 0; i < n; i++) { su += (double)pu[i] * wq[i]; sv += (double)pv[i] * wq[i]; }
                    if ((sqrt(su * su + sv * sv) + 6e-8 * M->puv[j] * nq) * (1.0 + 1e-9) + 1e-12 >= mg[j]) {
                        fz_release(d, j, x);
                        continue;
                    }
                }
                if (bv >= FZ_DV) {
                    for (i = 0; i < n; i++) { wu += (double)pu[i] * wv_[i]; wv += (double)pv[i] * wv_[i]; }
                    if ((sqrt(wu * wu + wv * wv) + 6e-8 * M->puv[j] * nv) * (1.0 + 1e-9) + 1e-12 >= FZ_DV) fz_release(d, j, x);
                }
            }
        }
}

/* f at the trapezoidal iterate (q1, v1, x) of step h. dx (!= NULL): the last Newton increment (ld
   entries), Yx += Pe dx; then y, yd from the cached projections, the laws and f += sum_j P_j^T F_j,
   in blocks of FB candidates: a block's 3 FB rows of Pe are read for its projections and read
   again, from the L1 cache, for its back-projection (Pe as a whole does not fit in L1). Frozen
   candidates (above) contribute f_frz; a block of frozen candidates is skipped. */
#define FB 8 /* LW_B is a multiple of FB: a block lies within one LW_B block of W */
HOT void forces_step(DSInstance *d, const double *q1, const double *v1, const double *x, const double *dx, double h,
                     double Om, double *f) {
    DSModel *M = &d->M;
    int k, b, j, i, nc = M->nc, ld = M->ld, R = M->R;
    const double *Yq = d->S + d->o_Y, *Yv = Yq + R, *Ya = Yv + R, *fl = NULL;
    double *Yx = d->Yx, *y = d->y, *yd = d->yd, h2 = 0.5 * h, h4 = 0.25 * h * h, Nmax = 0.0, ncont = 0.0;
    double hp = d->S[d->o_pend], *Yqw = d->S + d->o_Y, *Yvw = Yqw + R, *Yaw = Yvw + R;
    const double *dxp = d->S + d->o_dxp;
    int pend = dx == NULL && hp > 0.0, nrel = 0;
    f_init(M, f);
    d->nrel = 0;
    if (d->S[d->o_nfz] > 0.0) fz_check(d, q1, v1, x);
    nrel = d->nrel;
    for (j = 0; j < nrel; j++) d->rel[d->relj[j]] = 1; /* released now: exact, no pending share */
    if (d->S[d->o_nfz] > 0.0) {
        const double *ff = d->S + d->o_fzf;
        fl = d->S + d->o_fz;
        for (i = 0; i < ld; i++) f[i] += ff[i];
    }
    for (b = 0; b < nc; b += FB) {
        int m = nc - b < FB ? nc - b : FB;
        if (fl) {
            int act = 0;
            for (j = b; j < b + m; j++) act += fl[j] == 0.0;
            if (act == 0) continue;
            if (dx) for (j = b; j < b + m; j++) if (fl[j] == 0.0) dot3_acc(M->Pe + (size_t)3 * j * ld, ld, dx, Yx + 3 * j);
        } else if (dx) for (j = b; j < b + m; j++) dot3_acc(M->Pe + (size_t)3 * j * ld, ld, dx, Yx + 3 * j);
        if (pend) /* the share e = P_j dx_prev of the last accepted step: Yq += h^2/4 e, Yv += h/2 e,
                     Ya += e, and the predictor Yx = Ya + rho (Ya - Yap) += (1 + rho) e */
            for (j = b; j < b + m; j++) {
                double e[3] = {0.0, 0.0, 0.0}, hp2 = 0.5 * hp, hp4 = 0.25 * hp * hp, r1 = 1.0 + d->rho;
                if ((fl && fl[j] != 0.0) || d->rel[j]) continue;
                dot3_acc(M->Pe + (size_t)3 * j * ld, ld, dxp, e);
                for (k = 0; k < 3; k++) {
                    int r = 3 * j + k;
                    Yqw[r] += hp4 * e[k]; Yvw[r] += hp2 * e[k]; Yaw[r] += e[k]; Yx[r] += r1 * e[k];
                }
            }
        for (k = 3 * b; k < 3 * (b + m); k++) {
            double s = Ya[k] + Yx[k];
            y[k] = Yq[k] + h * Yv[k] + h4 * s;
            yd[k] = Yv[k] + h2 * s;
        }
        laws_block(d, Om, 0, b, m);
        backproject_block(d, b, m, f, &Nmax, &ncont, fl);
    }
    /* the bit's four rows */
    if (dx) {
        double t[3] = {0.0, 0.0, 0.0};
        dot3_acc(M->Pe + (size_t)3 * nc * ld, ld, dx, Yx + 3 * nc);
        dot3_acc(M->Pe + (size_t)(3 * nc + 1) * ld, ld, dx, t);
        Yx[3 * nc + 3] += t[2];
    }
    for (k = 3 * nc; k < R; k++) {
        double s = Ya[k] + Yx[k];
        y[k] = Yq[k] + h * Yv[k] + h4 * s;
        yd[k] = Yv[k] + h2 * s;
    }
    bit_apply(d, Om, f, Nmax, ncont);
    for (j = 0; j < nrel; j++) d->rel[d->relj[j]] = 0;
    if (pend) d->S[d->o_pend] = 0.0;
}

/* the frozen set at the current state, right after the cached projections were recomputed
   (skipping section above) */
static void fz_refresh(DSInstance *d) {
    DSModel *M = &d->M;
    int nc = M->nc, ld = M->ld, R = M->R, n = M->n, i, j, nf = 0;
    double *fl = d->S + d->o_fz, *Ff = d->S + d->o_fzF, *mg = d->S + d->o_fzm, *ff = d->S + d->o_fzf;
    const double *Yq = d->S + d->o_Y, *Yv = Yq + R, Om = d->S[d->o_om];
    memset(ff, 0, sizeof(double) * ld);
    memset(fl, 0, sizeof(double) * nc);
    if (d->skip)
        for (j = 0; j < nc; j++) {
            double u = M->c_s[3 * j] + Yq[3 * j], v = M->c_s[3 * j + 1] + Yq[3 * j + 1], ud = Yv[3 * j], vd = Yv[3 * j + 1];
            double gap = M->j0[j] - sqrt(u * u + v * v);
            if (gap > 2.0 * FZ_GAP && sqrt(ud * ud + vd * vd) < FZ_DV) {
                const double *pu = M->Pe + (size_t)3 * j * ld, *pv = pu + ld, *pt = pv + ld;
                double *F = Ff + 3 * j, N, G;
                contact_law(d, j, u, v, ud, vd, Yv[3 * j + 2], Om, F, &N, &G, NULL);
                for (i = 0; i < ld; i++) ff[i] += (pu[i] * F[0] + pv[i] * F[1]) + pt[i] * F[2];
                fl[j] = 1.0;
                mg[j] = gap - FZ_GAP < FZ_REL * (M->j0[j] - gap) ? gap - FZ_GAP : FZ_REL * (M->j0[j] - gap);
                nf++;
            }
        }
    memcpy(d->S + d->o_fzq, d->S + d->o_q, sizeof(double) * n);
    memcpy(d->S + d->o_fzv, d->S + d->o_v, sizeof(double) * n);
    d->S[d->o_nfz] = (double)nf;
}

/* Yq, Yv, Ya, Yap of the current state by full projections. Called after every change of the
   state outside try_step and every SYNC_EVERY accepted steps: the predictor extrapolates Ya and
   Yap (Yx = Ya + rho (Ya - Yap)), a marginally stable recurrence for their round-off, which would
   otherwise grow like (steps)^1.5 eps; re-projecting bounds it to ~SYNC_EVERY^1.5 eps. */
#define SYNC_EVERY 32
static void sync_projections(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, R = M->R;
    double *Y = d->S + d->o_Y;
    project2(M->PeT, M->R4, n, d->S + d->o_q, d->S + d->o_v, d->y, d->yd);
    memcpy(Y, d->y, sizeof(double) * R); memcpy(Y + R, d->yd, sizeof(double) * R);
    project2(M->PeT, M->R4, n, d->S + d->o_a, d->S + d->o_ap, d->y, d->yd);
    memcpy(Y + 2 * R, d->y, sizeof(double) * R); memcpy(Y + 3 * R, d->yd, sizeof(double) * R);
    d->S[d->o_pend] = 0.0; /* exact: no pending increment */
    fz_refresh(d);
}

/* top-drive equation dOmega/dt = phi(q, Om) */
static double td_torque(const DSInstance *d, const double *q) {
    return d->M.T_s + dot(d->M.n, d->M.T_row, q);
}
static double phi(const DSInstance *d, const double *q, double Om) {
    if ((int)VAL(d, VR_DRIVE_MODE) == 1) return (VAL(d, VR_TORQUE_MOTOR) - td_torque(d, q)) / VAL(d, VR_J_TD);
    return (VAL(d, VR_OMEGA_TD_SET) - Om) / VAL(d, VR_TAU_TD);
}

/* out = (s_d c0 + Om g) qd + (k0 + Om^2 k2) q (column axpy form; out has ld entries) */
HOT void linear_part(const DSInstance *d, const double *q, const double *qd, double Om, double *out) {
    const DSModel *M = &d->M;
    int n = M->n, ld = M->ld, i, j;
    double sd = VAL(d, VR_DAMPING_SCALE), O2 = Om * Om;
    memset(out, 0, sizeof(double) * ld);
    if (M->k0_diagonal) for (i = 0; i < n; i++) out[i] = M->k0d[i] * q[i];
    else for (j = 0; j < n; j++) axpy(ld, q[j], M->k0c + (size_t)j * ld, out);
    for (j = 0; j < n; j++) {
        const double *c = M->c0c + (size_t)j * ld, *g = M->gc + (size_t)j * ld, *k2 = M->k2c + (size_t)j * ld;
        double a1 = sd * qd[j], a2 = Om * qd[j], a3 = O2 * q[j];
        for (i = 0; i < ld; i++) out[i] += c[i] * a1 + g[i] * a2 + k2[i] * a3;
    }
}

/* kq = (k0 + Om^2 k2) q (energy output; kq has ld entries) */
static void stiffness_times(const DSInstance *d, const double *q, double Om, double *kq) {
    const DSModel *M = &d->M;
    int n = M->n, ld = M->ld, i, j;
    memset(kq, 0, sizeof(double) * ld);
    if (M->k0_diagonal) for (i = 0; i < n; i++) kq[i] = M->k0d[i] * q[i];
    else for (j = 0; j < n; j++) axpy(ld, q[j], M->k0c + (size_t)j * ld, kq);
    for (j = 0; j < n; j++) axpy(ld, Om * Om * q[j], M->k2c + (size_t)j * ld, kq);
}

/* consistent acceleration and dOmega/dt at the current state; leaves y, yd, aux of that state and
   the cached projections Yq, Yv, Ya of the state */
static void consistent_accel(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, i;
    double *q = d->S + d->o_q, *v = d->S + d->o_v, *a = d->S + d->o_a, Om = d->S[d->o_om], omd;
    forces(d, q, v, Om, d->f);
    linear_part(d, q, v, Om, d->tmp);
    omd = phi(d, q, Om);
    for (i = 0; i < n; i++) a[i] = d->f[i] - d->tmp[i] - M->r_theta[i] * omd;
    if (!M->m_identity) lu_solve(M->m_lu, M->ld, M->m_piv, n, a);
    d->S[d->o_omd] = omd;
    sync_projections(d);
}

/* ------------------------------------------------------------------ tangent (iteration matrix) */
/* Kt -= P_j^T Dq_j P_j[u,v], Ct -= P_j^T Dv_j P_j for the changes Dl_j (first 15 of ND, at
   Dls + 15 s) of the cnt candidates js[s]: with B_j = D_j P_j (3 x n, the scalars of column k
   computed when needed), column k of Kt/Ct gets -sum_a B_j(a, k) P_j(a, :)^T for every candidate
   in turn. Blocked for the caches: columns in blocks of AC_KB (their Kt, Ct entries stay in L2),
   candidates in blocks of AC_CB (their 3 AC_CB rows of P stay in L1 across the block of columns);
   each entry is held in a register across a block of candidates. Every entry gets the same
   operations in the same order (candidate by candidate) as applying the candidates one after
   another: the result does not depend on the blocking. With d->k_only (equilibrium) Kt alone. */
#define AC_CB 6
#define AC_KB 32
HOT void apply_contact_deltas(DSInstance *d, int cnt, const int *js, const double *Dls) {
    const DSModel *M = &d->M;
    int n = M->n, ld = M->ld, k, c, kb, cb;
    double *Kt = d->S + d->o_Kt, *Ct = d->S + d->o_Ct;
    for (kb = 0; kb < n; kb += AC_KB) {
        int ke = kb + AC_KB < n ? kb + AC_KB : n;
        for (cb = 0; cb < cnt; cb += AC_CB) {
            int m = cnt - cb < AC_CB ? cnt - cb : AC_CB;
            const double *Pu[AC_CB], *Pv[AC_CB], *Pt[AC_CB];
            for (c = 0; c < m; c++) {
                Pu[c] = M->Pe + (size_t)3 * js[cb + c] * ld; Pv[c] = Pu[c] + ld; Pt[c] = Pv[c] + ld;
            }
            for (k = kb; k < ke; k++) {
                double *kc = Kt + (size_t)k * ld, *cc = Ct + (size_t)k * ld, s[AC_CB][6];
                int i, a;
                for (c = 0; c < m; c++) {
                    const double *Dl = Dls + 15 * (cb + c), pu = Pu[c][k], pv = Pv[c][k], pt = Pt[c][k];
                    for (a = 0; a < 3; a++) {
                        s[c][a] = Dl[2 * a] * pu + Dl[2 * a + 1] * pv;
                        s[c][3 + a] = Dl[6 + 3 * a] * pu + Dl[6 + 3 * a + 1] * pv + Dl[6 + 3 * a + 2] * pt;
                    }
                }
#if defined(__GNUC__)
                if (d->k_only) /* equilibrium: Kt alone */
                    for (i = 0; i < ld; i += 4) {
                        v4d ak;
                        memcpy(&ak, kc + i, sizeof ak);
                        for (c = 0; c < m; c++) {
                            v4d u, v, t;
                            memcpy(&u, Pu[c] + i, sizeof u); memcpy(&v, Pv[c] + i, sizeof v); memcpy(&t, Pt[c] + i, sizeof t);
                            ak -= (u * s[c][0] + v * s[c][1]) + t * s[c][2];
                        }
                        memcpy(kc + i, &ak, sizeof ak);
                    }
                else
                for (i = 0; i < ld; i += 4) {
                    v4d ak, ac;
                    memcpy(&ak, kc + i, sizeof ak); memcpy(&ac, cc + i, sizeof ac);
                    for (c = 0; c < m; c++) {
                        v4d u, v, t;
                        memcpy(&u, Pu[c] + i, sizeof u); memcpy(&v, Pv[c] + i, sizeof v); memcpy(&t, Pt[c] + i, sizeof t);
                        ak -= (u * s[c][0] + v * s[c][1]) + t * s[c][2];
                        ac -= (u * s[c][3] + v * s[c][4]) + t * s[c][5];
                    }
                    memcpy(kc + i, &ak, sizeof ak); memcpy(cc + i, &ac, sizeof ac);
                }
#else
                for (c = 0; c < m; c++)
                    for (i = 0; i < ld; i++) {
                        kc[i] -= (Pu[c][i] * s[c][0] + Pv[c][i] * s[c][1]) + Pt[c][i] * s[c][2];
                        if (!d->k_only) cc[i] -= (Pu[c][i] * s[c][3] + Pv[c][i] * s[c][4]) + Pt[c][i] * s[c][5];
                    }
#endif
            }
        }
    }
}

/* the bit's rank-2 term: rows w (P_w) and theta_z (P_t) of P_bit, change Dl (Db layout) */
HOT void apply_bit_delta(DSInstance *d, const double *Dl) {
    const DSModel *M = &d->M;
    int n = M->n, ld = M->ld, i, k;
    const double *Pw = M->Pe + (size_t)(3 * M->nc + 2) * ld, *Pt = Pw + ld;
    double *Kt = d->S + d->o_Kt, *Ct = d->S + d->o_Ct;
    for (k = 0; k < n; k++) {
        double kw = Dl[0] * Pw[k], kt = Dl[4] * Pw[k];
        double cw = Dl[1] * Pw[k] + Dl[2] * Pt[k], ct = Dl[5] * Pw[k] + Dl[6] * Pt[k];
        double *kc = Kt + (size_t)k * ld, *cc = Ct + (size_t)k * ld;
        for (i = 0; i < ld; i++) { kc[i] -= Pw[i] * kw + Pt[i] * kt; cc[i] -= Pw[i] * cw + Pt[i] * ct; }
    }
}

static double maxabs(const double *x, int n) { int i; double m = 0.0; for (i = 0; i < n; i++) if (fabs(x[i]) > m) m = fabs(x[i]); return m; }

/* Bring the tangent blocks to the state (q1, v1, Om1) (y, yd = Pe q1, Pe v1 in the workspace):
 *   Kt, Ct follow Om1 and damping_scale exactly (Kt += (Om1^2 - Om_J^2) k2, Ct += (Om1 - Om_J) g + ds c0);
 *   candidate j's frozen tangent is replaced (rank-3 update) when its effect on A,
 *   |P_j|^2 (h^2/4 max|dDq| + h/2 max|dDv|), exceeds thr (thr < 0: every candidate);
 *   cO = g v1 + 2 Om1 k2 q1 - sum P^T DO (the Omega column, always current).
 * Returns the number of rank-3/rank-2 updates applied. */
HOT int tangent_update(DSInstance *d, const double *q1, const double *v1, double Om1, double h, double thr) {
    DSModel *M = &d->M;
    int n = M->n, ld = M->ld, nc = M->nc, j, k, count = 0, retuned = 0;
    size_t nl = (size_t)n * ld;
    double *Kt = d->S + d->o_Kt, *Ct = d->S + d->o_Ct, *cO = d->S + d->o_cO;
    double sd = VAL(d, VR_DAMPING_SCALE), OmJ = d->S[d->o_OmJ], sdJ = d->S[d->o_sdJ];
    double h2 = 0.5 * h, h4 = 0.25 * h * h, Dl[ND], Db[8];
    if (Om1 != OmJ) {
        axpy((int)nl, Om1 * Om1 - OmJ * OmJ, M->k2c, Kt);
        axpy((int)nl, Om1 - OmJ, M->gc, Ct);
        d->S[d->o_OmJ] = Om1;
        retuned = 1;
    }
    if (sd != sdJ) {
        retuned = 1;
        axpy((int)nl, sd - sdJ, M->c0c, Ct);
        d->S[d->o_sdJ] = sd;
    }
    memset(cO, 0, sizeof(double) * ld);
    laws_all(d, Om1, 1);
    for (j = 0; j < nc; j++) {
        double *Do = d->S + d->o_Dc + (size_t)ND * j, eff;
        const double *Pj = M->Pe + (size_t)3 * j * ld;
        double Dn[ND];
        if (d->S[d->o_fz + j] != 0.0) continue; /* frozen: its force does not depend on the iterate */
        for (k = 0; k < ND; k++) Dn[k] = d->W[LW(LW_D + k, j)];
        for (k = 0; k < 15; k++) Dl[k] = Dn[k] - Do[k];
        eff = M->pn[j] * (h4 * maxabs(Dl, 6) + h2 * maxabs(Dl + 6, 9));
        if (thr < 0.0 || eff > thr) { /* applied below, with the others */
            d->js[count] = j;
            memcpy(d->Dls + 15 * count, Dl, sizeof(double) * 15);
            memcpy(Do, Dn, sizeof(double) * 15);
            count++;
        }
        Do[15] = Dn[15]; Do[16] = Dn[16]; Do[17] = Dn[17];
        {
            const double *p0 = Pj, *p1 = Pj + ld, *p2 = p1 + ld;
            double e0 = Dn[15], e1 = Dn[16], e2 = Dn[17];
            int i;
            for (i = 0; i < ld; i++) cO[i] -= (p0[i] * e0 + p1[i] * e1) + p2[i] * e2;
        }
    }
    if (count > 0) apply_contact_deltas(d, count, d->js, d->Dls);
    bit_tangent(d, d->y + 3 * nc, d->yd + 3 * nc, Om1, Db);
    {
        double *Do = d->S + d->o_Db, eff;
        for (k = 0; k < 8; k++) Dl[k] = Db[k] - Do[k];
        eff = M->pn_bit * (h4 * fabs(Dl[0]) + h2 * (fabs(Dl[1]) + fabs(Dl[2]) + fabs(Dl[5]) + fabs(Dl[6])) + h4 * fabs(Dl[4]));
        if (thr < 0.0 || eff > thr) { apply_bit_delta(d, Dl); memcpy(Do, Db, sizeof Db); count++; }
        Do[3] = Db[3]; Do[7] = Db[7];
        axpy(ld, -Db[3], M->Pe + (size_t)(3 * nc + 2) * ld, cO);
        axpy(ld, -Db[7], M->Pe + (size_t)(3 * nc + 3) * ld, cO);
    }
    for (k = 0; k < n; k++) { /* + g v1 + 2 Om1 k2 q1 */
        const double *g = M->gc + (size_t)k * ld, *k2 = M->k2c + (size_t)k * ld;
        double av = v1[k], aq = 2.0 * Om1 * q1[k];
        int i;
        for (i = 0; i < ld; i++) cO[i] += g[i] * av + k2[i] * aq;
    }
    d->S[d->o_aux + 9] += count;
    if (count > 0 || retuned) d->S[d->o_gen] += 1.0;
    return count;
}

/* Kt = K(Om) , Ct = C(Om), frozen tangents 0, then every candidate's tangent applied */
HOT void tangent_rebuild(DSInstance *d, const double *q1, const double *v1, double Om1, double h) {
    DSModel *M = &d->M;
    int n = M->n, ld = M->ld, i, k;
    double *Kt = d->S + d->o_Kt, *Ct = d->S + d->o_Ct, sd = VAL(d, VR_DAMPING_SCALE);
    for (k = 0; k < n; k++)
        for (i = 0; i < ld; i++) {
            size_t e = i + (size_t)k * ld;
            Kt[e] = (M->k0_diagonal ? (i == k ? M->k0d[i] : 0.0) : M->k0c[e]) + Om1 * Om1 * M->k2c[e];
            Ct[e] = sd * M->c0c[e] + Om1 * M->gc[e];
        }
    memset(d->S + d->o_Dc, 0, sizeof(double) * ND * (size_t)M->nc);
    memset(d->S + d->o_Db, 0, sizeof(double) * 8);
    d->S[d->o_OmJ] = Om1;
    d->S[d->o_sdJ] = sd;
    tangent_update(d, q1, v1, Om1, h, -1.0);
    d->S[d->o_aux + 10] += 1.0;
}

/* A = [m + h/2 Ct + h^2/4 Kt, r_theta + h/2 cO; top-drive row], factored into LU slot k
   (leading dimension lda = round4(n + 1)) */
HOT int build_lu(DSInstance *d, double h, int slot) {
    DSModel *M = &d->M;
    int n = M->n, ld = M->ld, N1 = n + 1, lda = d->lda, i, j, *piv = d->piv + (size_t)slot * N1;
    double *A = d->S + d->o_lu + (size_t)slot * lda * N1, *Kt = d->S + d->o_Kt, *Ct = d->S + d->o_Ct, *cO = d->S + d->o_cO;
    double h2 = 0.5 * h, h4 = 0.25 * h * h;
    for (j = 0; j < n; j++) {
        double *Aj = A + (size_t)j * lda;
        const double *kj = Kt + (size_t)j * ld, *cj = Ct + (size_t)j * ld;
        for (i = 0; i < n; i++) Aj[i] = h2 * cj[i] + h4 * kj[i];
        if (M->m_identity) Aj[j] += 1.0;
        else for (i = 0; i < n; i++) Aj[i] += M->mc[i + (size_t)j * ld];
        /* last row: -h^2/4 dphi/dq */
        Aj[n] = (int)VAL(d, VR_DRIVE_MODE) == 1 ? h4 * M->T_row[j] / VAL(d, VR_J_TD) : 0.0;
    }
    for (i = 0; i < n; i++) A[i + (size_t)n * lda] = M->r_theta[i] + h2 * cO[i];
    A[n + (size_t)n * lda] = (int)VAL(d, VR_DRIVE_MODE) == 1 ? 1.0 : 1.0 + h2 / VAL(d, VR_TAU_TD);
    d->S[d->o_aux + 8] += 1.0;
    d->S[d->o_slot + 2 * slot] = -1.0;
    if (lu_factor(A, lda, piv, N1) != 0) { d->S[d->o_jvalid] = 0.0; return 1; }
    for (i = 0; i < N1; i++) d->S[d->o_piv + (size_t)slot * N1 + i] = (double)piv[i];
    d->S[d->o_slot + 2 * slot] = h;                    /* step size of the slot */
    d->S[d->o_slot + 2 * slot + 1] = d->S[d->o_gen];   /* tangent generation it was built from */
    return 0;
}

/* Two LU slots: a step-size change and back (H -> H/2 -> H around an impact) reuses the factors
   as long as the tangents did not change (generation). Makes slot o_cur hold A(h). */
HOT int select_lu(DSInstance *d, double h) {
    int cur = (int)d->S[d->o_cur], k;
    double gen = d->S[d->o_gen];
    for (k = 0; k < 2; k++) {
        int s = k == 0 ? cur : 1 - cur;
        if (d->S[d->o_slot + 2 * s] == h && d->S[d->o_slot + 2 * s + 1] == gen) { d->S[d->o_cur] = s; return 0; }
    }
    k = 1 - cur; /* the least recently used slot */
    if (build_lu(d, h, k) != 0) return 1;
    d->S[d->o_cur] = k;
    return 0;
}

/* ------------------------------------------------------------------ integrator */
/* unknown x = [a1 (n), omd1]; from it q1, v1, Om1 */
HOT void predict(const DSInstance *d, double h, const double *x, double *q1, double *v1, double *Om1) {
    const DSModel *M = &d->M;
    int n = M->n, i;
    const double *q0 = d->S + d->o_q, *v0 = d->S + d->o_v, *a0 = d->S + d->o_a;
    for (i = 0; i < n; i++) {
        q1[i] = q0[i] + h * v0[i] + 0.25 * h * h * (a0[i] + x[i]);
        v1[i] = v0[i] + 0.5 * h * (a0[i] + x[i]);
    }
    *Om1 = d->S[d->o_om] + 0.5 * h * (d->S[d->o_omd] + x[n]);
}

/* R(x) at the iterate (q1, v1, Om1); dx: the increment that led to x since the last call (NULL
   at the predictor), for the cached projections */
HOT void residual(DSInstance *d, const double *x, const double *dx, double h, const double *q1, const double *v1,
                  double Om1, double *R) {
    DSModel *M = &d->M;
    int n = M->n, i;
    forces_step(d, q1, v1, x, dx, h, Om1, d->f);
    linear_part(d, q1, v1, Om1, d->tmp);
    if (M->m_identity) memcpy(R, x, sizeof(double) * n);
    else { memset(R, 0, sizeof(double) * n); for (i = 0; i < n; i++) axpy(n, x[i], M->mc + (size_t)i * M->ld, R); }
    for (i = 0; i < n; i++) R[i] += d->tmp[i] + M->r_theta[i] * x[n] - d->f[i];
    R[n] = x[n] - phi(d, q1, Om1);
}

/* Newton and tangent-refresh constants (error-weighted norms, see wq/wO):
   KAPPA: Newton stops when the estimated error of x, eta |dx|, is below KAPPA (3 % of the local
   error tolerance); NRM1: the first increment is accepted (on the contraction rate of the last
   step) only if it is itself below NRM1; a step whose Newton needed >= 3 iterations or contracted
   slower than THETA_STALE refreshes the tangents of the candidates whose effect on A exceeds
   THR_ROUTINE; after a failed Newton THR_RETRY (nearly every change). */
#define KAPPA 0.03
#define NRM1 10.0
#define MAXIT 8
#define THETA_STALE 0.3
#define THR_ROUTINE 0.02
#define THR_RETRY 1e-3
#define REBUILD_AFTER 2

HOT double wq(const DSInstance *d, double qi) { return VAL(d, VR_RTOL) * (fabs(qi) + d->M.q_ref); }
HOT double wO(const DSInstance *d, double Om) { return VAL(d, VR_RTOL) * (fabs(Om) + 1.0); }

/* one trapezoidal step of size h. 0: accepted (state advanced); 1: error too large (*err);
   2: Newton failed with freshly updated tangents */
HOT int try_step(DSInstance *d, double h, double *err) {
    DSModel *M = &d->M;
    int n = M->n, N1 = n + 1, RR = M->R, i, it = 0, attempt, converged = 0, keep = 0;
    double *x = d->x, *dx = d->dx, *R = d->R, *q1 = d->q1, *v1 = d->v1, *Yx = d->Yx, Om1 = 0.0;
    double *Yq = d->S + d->o_Y, *Yv = Yq + RR, *Ya = Yv + RR, *Yap = Ya + RR;
    const double *a0 = d->S + d->o_a, *ap = d->S + d->o_ap;
    double omd0 = d->S[d->o_omd], e, s, hp = d->S[d->o_hp], rho = hp > 0.0 ? h / hp : 0.0, eta = 0.0, theta = 0.0;
    if (rho > 2.0) rho = 2.0;
    d->rho = rho;
    for (attempt = 0; attempt < 2 && !converged; attempt++) {
        int fresh = 0;
        double prev = 0.0;
        /* predictor: linear extrapolation of the accelerations of the last two steps (and of their
           projections: Yx = Pe x). The second attempt restarts from the last iterate of the first
           (x and Yx consistent, finite residual), where its tangents are refreshed: an impact's
           contact stiffness is absent at the predictor but present at the iterates. */
        if (attempt == 0 || !keep) {
            for (i = 0; i < n; i++) x[i] = a0[i] + rho * (a0[i] - ap[i]);
            x[n] = omd0 + rho * (omd0 - ap[n]);
            for (i = 0; i < RR; i++) Yx[i] = Ya[i] + rho * (Ya[i] - Yap[i]);
        }
        keep = 0;
        eta = pow(d->S[d->o_eta] > 1e-16 ? d->S[d->o_eta] : 1e-16, 0.8);
        for (it = 0; it < MAXIT; it++) {
            double nrm = 0.0;
            predict(d, h, x, q1, v1, &Om1);
            residual(d, x, it > 0 ? dx : NULL, h, q1, v1, Om1, R);
            if (it == 0) { /* iteration matrix for this step */
                if (d->S[d->o_jvalid] == 0.0) {
                    tangent_rebuild(d, q1, v1, Om1, h);
                    fresh = 1;
                } else if (attempt == 1) {
                    tangent_update(d, q1, v1, Om1, h, THR_RETRY);
                    fresh = 1;
                } else if (d->S[d->o_jstale] != 0.0) {
                    tangent_update(d, q1, v1, Om1, h, THR_ROUTINE);
                }
                d->S[d->o_jstale] = 0.0;
                if (select_lu(d, h) != 0) { d->S[d->o_jvalid] = 0.0; return 2; }
                d->S[d->o_jvalid] = 1.0;
            }
            d->S[d->o_aux + 5] += 1.0;
            for (i = 0; i < N1; i++) dx[i] = -R[i];
            { int c = (int)d->S[d->o_cur]; lu_solve(d->S + d->o_lu + (size_t)c * d->lda * N1, d->lda, d->piv + (size_t)c * N1, N1, dx); }
            for (i = 0; i < n; i++) { double t = 0.25 * h * h * dx[i] / wq(d, q1[i]); nrm += t * t; }
            { double t = 0.5 * h * dx[n] / wO(d, Om1); nrm += t * t; }
            nrm = sqrt(nrm / N1);
            keep = 0;
            if (!isfinite(nrm)) break;
            keep = it > 0; /* x, Yx: an iterate with a finite residual (x not yet moved by dx) */
            if (it > 0) {
                theta = nrm / prev;
                if (theta >= 0.99) break;
                eta = theta / (1.0 - theta);
                /* would not converge within MAXIT at this rate */
                if (pow(theta, MAXIT - 1 - it) / (1.0 - theta) * nrm > KAPPA) break;
            }
            for (i = 0; i < N1; i++) x[i] += dx[i];
            /* error of the updated x ~ eta |dx|; the first increment must also be within tolerance */
            if (eta * nrm <= KAPPA && (it > 0 || nrm <= NRM1)) { converged = 1; break; }
            prev = nrm;
        }
        if (it == MAXIT) keep = 0; /* x moved by the last dx, Yx not: restart from the predictor */
        if (!converged && fresh) return 2;
    }
    if (!converged) return 2;
    d->S[d->o_eta] = eta;
    if (it >= 2 || theta > THETA_STALE) d->S[d->o_jstale] = 1.0; /* slow: refresh the tangents next step */
    predict(d, h, x, q1, v1, &Om1);
    s = 0.0;
    for (i = 0; i < n; i++) { e = h * h / 12.0 * (x[i] - a0[i]) / wq(d, q1[i]); s += e * e; }
    e = h / 12.0 * (x[n] - omd0) / wO(d, Om1); s += e * e;
    *err = sqrt(s / N1);
    if (!isfinite(*err)) return 2;
    if (*err > 1.0) return 1;
    /* accepted: the cached projections follow the same recurrences as q, v, a */
    /* the candidates' share of Pe dx is deferred to the first force evaluation of the next step
       (pending increment, forces_step), which reads their rows of Pe anyway; the bit's now */
    {
        double t[3] = {0.0, 0.0, 0.0};
        int nc = M->nc, ld = M->ld;
        dot3_acc(M->Pe + (size_t)3 * nc * ld, ld, dx, Yx + 3 * nc);
        dot3_acc(M->Pe + (size_t)(3 * nc + 1) * ld, ld, dx, t);
        Yx[3 * nc + 3] += t[2];
        memcpy(d->S + d->o_dxp, dx, sizeof(double) * ld);
        d->S[d->o_pend] = h;
    }
    {
        double h2 = 0.5 * h, h4 = 0.25 * h * h;
        for (i = 0; i < RR; i++) {
            double sa = Ya[i] + Yx[i];
            Yq[i] = Yq[i] + h * Yv[i] + h4 * sa;
            Yv[i] = Yv[i] + h2 * sa;
            Yap[i] = Ya[i];
            Ya[i] = Yx[i];
        }
    }
    memcpy(d->S + d->o_ap, a0, sizeof(double) * n);
    d->S[d->o_ap + n] = omd0;
    d->S[d->o_hp] = h;
    memcpy(d->S + d->o_q, q1, sizeof(double) * n);
    memcpy(d->S + d->o_v, v1, sizeof(double) * n);
    memcpy(d->S + d->o_a, x, sizeof(double) * n);
    d->S[d->o_om] = Om1;
    d->S[d->o_omd] = x[n];
    return 0;
}

/* the two compilations of the integrator step (see the dense kernels) */
static int try_step_base(DSInstance *d, double h, double *err) { return try_step(d, h, err); }
#if DS_DISPATCH
__attribute__((target("avx2,fma"))) static int try_step_avx2(DSInstance *d, double h, double *err) {
    return try_step(d, h, err);
}
#endif
static void select_kernels(DSInstance *d) {
    const char *e = getenv("DS_SIMD");
    d->step = try_step_base;
    d->law_f = law_loop_f;
    d->law_fd = law_loop_fd;
    d->simd = 0;
#if DS_DISPATCH
    __builtin_cpu_init();
    if (!(e && e[0] == '0') && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma")) {
        d->step = try_step_avx2;
        d->law_f = law_loop_f_avx2;
        d->law_fd = law_loop_fd_avx2;
        d->simd = 1;
    }
#else
    (void)e;
#endif
}

/* ------------------------------------------------------------------ stick-slip index */
static double omega_bit(const DSInstance *d) {
    const DSModel *M = &d->M;
    return d->S[d->o_om] + dot(M->n, M->P_bit + 3 * M->n, d->S + d->o_v);
}


/* ssi block: [last_t, last_w, have_last, then DS_NB x (id, min, max, integral, duration)] */
#include "ds_ssi.h"


/* ------------------------------------------------------------------ outputs */

/* Outputs at the current state, in two groups. update_outputs (every step, O(n)): speeds, torques,
   WOB/TOB (bit law), hook load, bit displacements, SSI. contact_outputs (on demand, when a host
   reads one of them: it needs the projections on every candidate, the price of a force
   evaluation): contact_force_max, n_contacts, energy, lateral_k, contact_force_k. */
static int is_contact_output(const DSInstance *d, unsigned vr) {
    return vr == VR_CONTACT_FORCE_MAX || vr == VR_N_CONTACTS || vr == VR_ENERGY ||
           (vr >= VR_DYN_BASE && vr < (unsigned)(VR_DYN_BASE + 2 * d->M.nout));
}

static void update_outputs(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, i;
    double *q = d->S + d->o_q, *v = d->S + d->o_v, Om = d->S[d->o_om];
    double bq[4], bv[4], hook = M->H_s, WOB, TOB;
    for (i = 0; i < 4; i++) { bq[i] = dot(n, M->P_bit + i * n, q); bv[i] = dot(n, M->P_bit + i * n, v); }
    bit_local(d, M->bit_s[2] + bq[2], bv[2], Om + bv[3], &WOB, &TOB);
    VAL(d, VR_OMEGA_BIT) = omega_bit(d);
    VAL(d, VR_OMEGA_SURFACE) = Om;
    VAL(d, VR_TORQUE_SURFACE) = td_torque(d, q);
    VAL(d, VR_TOB) = TOB;
    VAL(d, VR_WOB) = WOB;
    hook += dot(n, M->H_row, q);
    VAL(d, VR_HOOK_LOAD) = hook;
    {
        double u = M->bit_s[0] + bq[0], w = M->bit_s[1] + bq[1];
        VAL(d, VR_BIT_LATERAL) = sqrt(u * u + w * w);
    }
    VAL(d, VR_BIT_AXIAL) = bq[2];
    VAL(d, VR_SSI) = ssi_value(d);
    VAL(d, VR_SUBSTEPS) = d->S[d->o_nsteps];
    d->S[d->o_cstale] = 1.0;
}

/* the contact group; evaluates the forces at the current state */
static void contact_outputs(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, i, j, k;
    double *q = d->S + d->o_q, *v = d->S + d->o_v, Om = d->S[d->o_om];
    double bq[4], E = 0.0, pen, kb = VAL(d, VR_K_BIT);
    forces(d, q, v, Om, d->f);
    for (i = 0; i < 4; i++) bq[i] = dot(n, M->P_bit + i * n, q);
    VAL(d, VR_CONTACT_FORCE_MAX) = d->S[d->o_aux + 2] > 0.0 ? d->S[d->o_aux + 2] : 0.0;
    VAL(d, VR_N_CONTACTS) = d->S[d->o_aux + 3];
    /* energy in the frame turning at Omega: 1/2 v^T m v + 1/2 q^T (k0 + Om^2 k2) q - f_bias^T q + U */
    stiffness_times(d, q, Om, d->kq);
    if (M->m_identity) memcpy(d->tmp, v, sizeof(double) * n);
    else { memset(d->tmp, 0, sizeof(double) * n); for (j = 0; j < n; j++) axpy(n, v[j], M->mc + (size_t)j * M->ld, d->tmp); }
    for (i = 0; i < n; i++) E += 0.5 * v[i] * d->tmp[i] + 0.5 * q[i] * d->kq[i] - M->f_bias[i] * q[i];
    for (j = 0; j < M->nc; j++) {
        double u = M->c_s[3 * j] + d->y[3 * j], w = M->c_s[3 * j + 1] + d->y[3 * j + 1];
        E += contact_potential(M->kc[j], M->lk[j], sqrt(u * u + w * w) - M->j0[j]);
    }
    if (kb > 0.0) {
        double w_rock = M->bit_s[2] - M->WOB_s / kb - (VAL(d, VR_WOB_SET) - M->WOB_s) * (M->c_ax + 1.0 / kb);
        double x = M->bit_s[2] + bq[2] - w_rock, ep = BIT_EPS;
        pen = 0.25 * kb * (x * x + x * sqrt(x * x + ep * ep) + ep * ep * asinh(x / ep));
        E += pen;
    }
    VAL(d, VR_ENERGY) = E;
    for (k = 0; k < M->nout; k++) {
        int jj = M->out_idx[k];
        double u = M->c_s[3 * jj] + d->y[3 * jj], w = M->c_s[3 * jj + 1] + d->y[3 * jj + 1], out3[3], N, G;
        contact_law(d, jj, u, w, d->yd[3 * jj], d->yd[3 * jj + 1], d->yd[3 * jj + 2], Om, out3, &N, &G, NULL);
        d->S[d->o_dyn + k] = sqrt(u * u + w * w);
        d->S[d->o_dyn + M->nout + k] = N > 0.0 ? N : 0.0;
    }
    d->S[d->o_cstale] = 0.0;
}

/* ------------------------------------------------------------------ variables */
int ds_set(DSInstance *d, unsigned vr, double value) {
    int mode = ds_mode(d);
    if (ds_check_set(d, vr, value, &VARS) != DS_OK) return DS_ERROR;
    if (VAL(d, vr) != value && (mode == DS_MODE_STEP || mode == DS_MODE_INIT)) {
        /* the cached consistent acceleration (and maybe the iteration matrix) no longer holds:
           1 = only the top-drive equation changed, 2 = the forces changed */
        int drive_only = vr == VR_OMEGA_TD_SET || vr == VR_TORQUE_MOTOR || vr == VR_TAU_TD || vr == VR_J_TD;
        int no_effect = vr == VR_RTOL || vr == VR_H_MAX || vr == VR_SSI_WINDOW || vr == VR_MAX_SUBSTEPS;
        if (!no_effect) {
            double lvl = drive_only ? 1.0 : 2.0;
            if (d->S[d->o_dirty] < lvl) d->S[d->o_dirty] = lvl;
            if (vr == VR_TAU_TD || vr == VR_J_TD) d->S[d->o_gen] += 1.0; /* last row of A changed */
            if (!drive_only) d->S[d->o_jstale] = 1.0;
            d->S[d->o_cstale] = 1.0;
        }
    }
    VAL(d, vr) = value;
    return DS_OK;
}

int ds_get(DSInstance *d, unsigned vr, double *value) {
    int n = d->M.n, no = d->M.nout;
    if (d->S[d->o_cstale] != 0.0 && is_contact_output(d, vr)) contact_outputs(d);
    if (vr >= 1 && vr <= VR_N_FIXED) { *value = VAL(d, vr); return DS_OK; }
    if (vr >= VR_DYN_BASE) {
        unsigned k = vr - VR_DYN_BASE;
        if (k < (unsigned)(2 * no)) { *value = d->S[d->o_dyn + k]; return DS_OK; }
        k -= 2 * no;
        if (k < (unsigned)n) { *value = d->S[d->o_q + k]; return DS_OK; }
        k -= n;
        if (k < (unsigned)n) { *value = d->S[d->o_v + k]; return DS_OK; }
    }
    ds_log(d, DS_ERROR, "logStatusError", "value reference %u does not exist", vr);
    return DS_ERROR;
}

/* ------------------------------------------------------------------ life cycle */
static void layout(DSInstance *d) {
    int n = d->M.n, N1 = n + 1, ld = d->M.ld;
    size_t o = 3, nl = (size_t)n * ld;
    d->o_val = o; o += VR_N_FIXED;
    d->o_q = o; o += n; d->o_v = o; o += n; d->o_a = o; o += n;
    d->o_om = o++; d->o_omd = o++; d->o_h = o++; d->o_nsteps = o++;
    d->o_ap = o; o += N1; d->o_hp = o++;
    d->o_jvalid = o++; d->o_jstale = o++; d->o_eta = o++; d->o_dirty = o++; d->o_cstale = o++;
    d->o_Kt = o; o += nl; d->o_Ct = o; o += nl; d->o_cO = o; o += ld; d->o_OmJ = o++; d->o_sdJ = o++;
    d->o_Dc = o; o += (size_t)ND * d->M.nc; d->o_Db = o; o += 8;
    d->lda = round4(N1);
    d->o_lu = o; o += 2 * (size_t)d->lda * N1; d->o_piv = o; o += 2 * (size_t)N1;
    d->o_gen = o++; d->o_cur = o++; d->o_slot = o; o += 4; /* (h, generation) per LU slot */
    d->o_ssi = o; o += 3 + 5 * DS_NB;
    d->o_dyn = o; o += 2 * d->M.nout;
    /* aux: WOB, TOB, N_max, n_contacts, then counters: force evaluations, Newton iterations,
       rejected steps, failed Newton solves, LU factorisations, tangent rank-3 updates, rebuilds,
       candidates released from the frozen set */
    d->o_aux = o; o += N_AUX;
    /* cached projections of the state: Yq = Pe q, Yv = Pe qd, Ya = Pe qdd, Yap = Pe (previous qdd) */
    d->o_Y = o; o += 4 * (size_t)d->M.R;
    /* candidate skipping: flags, frozen forces, margins, q_E, v_E, f_frz, count */
    d->o_fz = o; o += d->M.nc; d->o_fzF = o; o += 3 * (size_t)d->M.nc; d->o_fzm = o; o += d->M.nc;
    d->o_fzq = o; o += ld; d->o_fzv = o; o += ld; d->o_fzf = o; o += ld; d->o_nfz = o++;
    /* pending increment of the last accepted step (forces_step): its step size (0: none), dx */
    d->o_pend = o++; d->o_dxp = o; o += ld;
    d->L = o;
}

/* Newton on the reduced equilibrium (k0 + Om^2 k2) q = f(q, 0, Om) at the speed Om, from the
   current q; its Jacobian is the tangent block Kt at (q, 0, Om), factored in the LU area.
   0: converged (full Newton step below 1e-10 of |q| + q_ref; or, after maxit iterations, residual
   below 1e-6 |f_bias|: on the vertical well of the tests the residual falls to 3e-7 |f_bias|
   while the full steps grow, a nearly singular Jacobian, and the step criterion is never met
   although the forces balance), 1: not converged. */
#define EQ_THR 1e-9
static int equilibrium_at(DSInstance *d, double Om, int maxit) {
    DSModel *M = &d->M;
    int n = M->n, i, it;
    double *q = d->S + d->o_q, *zero = d->v1, *A = d->S + d->o_lu, fb = sqrt(dot(n, M->f_bias, M->f_bias)), nlast = 1e300;
    memset(zero, 0, sizeof(double) * n);
    for (it = 0; it < maxit; it++) {
        double nr = 0.0, lam = 1.0, nrq = 0.0;
        forces(d, q, zero, Om, d->f);
        linear_part(d, q, zero, Om, d->tmp);
        for (i = 0; i < n; i++) { d->R[i] = d->tmp[i] - d->f[i]; nr += d->R[i] * d->R[i]; }
        nr = sqrt(nr);
        /* Kt at q: rebuilt at the first iteration, then updated for the candidates whose local
           tangent changed by more than EQ_THR in its effect |P_j|^2 |dD| (h = 2 in tangent_update:
           weights 1) -- the far candidates, whose tangents barely change, are not re-applied;
           Kt differs from a rebuild by at most nc EQ_THR (a Jacobian: the equilibrium it
           converges to is defined by the residual). Ct is not used here (k_only), and
           ds_exit_init marks the tangents invalid. */
        d->k_only = 1;
        if (it == 0) tangent_rebuild(d, q, zero, Om, 0.0);
        else tangent_update(d, q, zero, Om, 2.0, EQ_THR);
        d->k_only = 0;
        memcpy(A, d->S + d->o_Kt, sizeof(double) * n * d->M.ld);
        if (lu_factor(A, d->M.ld, d->piv, n) != 0) return 1;
        for (i = 0; i < n; i++) d->dx[i] = -d->R[i];
        lu_solve(A, d->M.ld, d->piv, n, d->dx);
        /* backtracking on the residual norm */
        memcpy(d->x0, q, sizeof(double) * n);
        for (;;) {
            double nt = 0.0;
            for (i = 0; i < n; i++) q[i] = d->x0[i] + lam * d->dx[i];
            forces(d, q, zero, Om, d->f);
            linear_part(d, q, zero, Om, d->tmp);
            for (i = 0; i < n; i++) { double t = d->tmp[i] - d->f[i]; nt += t * t; }
            nt = sqrt(nt);
            if (nt <= (1.0 - 1e-4 * lam) * nr || lam < 1e-4) break;
            lam *= 0.5;
        }
        /* converged when the full Newton step is negligible (a line search that stalls also takes
           small steps, but its full step is not) */
        for (i = 0; i < n; i++) { double t = d->dx[i] / (fabs(q[i]) + M->q_ref); nrq += t * t; }
        if (sqrt(nrq / n) < 1e-10) return 0;
        nlast = nr;
    }
    return nlast <= 1e-6 * fb ? 0 : 1; /* the forces balance to 1e-6 of the static loads */
}

/* The reduced equilibrium at the initial speed Om = omega_td_set, from q = 0. When Newton fails
   there (a speed far from the export speed: the contact nodes have to slide along the wall, and a
   linear step that slides a node by s lands s^2/(2 r) outside it, a penetration whose force k_c
   s^2/(2 r) stalls the line search at slides of ~0.1 mm), by continuation in the stop stiffness
   (as the quasi-static solver, docs/architecture.md): k_c scaled by start, 30 start, ... up to 1,
   each stage from the equilibrium of the softer one (a failed stage is retried with the square
   root of the factor; start 1e-4, else 1e-3, 1e-2, 0.1); soft stops let the nodes slide, the
   stiffer stages then only press them back out of the wall. k_c is restored exactly afterwards. */
#define EQ_PLAIN_ITERS 300 /* plain Newton first, as the full-order core (PLAIN_ITERS, fmu/c/full_model.c) */
static int equilibrium(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, nc = M->nc, j, r = 1;
    double *q = d->S + d->o_q, Om = d->S[d->o_om], start, *kc0, *qs = d->xp;
    /* where the string has several equilibria (docs/fmu-validation.md §7.1) both cores start on the
       one plain Newton reaches from the quasi-static state: short-3d at 60 rpm needs 77-85 plain
       iterations (the interface basis), and with 60 the continuation found another branch */
    if (equilibrium_at(d, Om, EQ_PLAIN_ITERS) == 0) return 0;
    kc0 = (double *)malloc(sizeof(double) * (size_t)(nc + 1));
    if (!kc0) return 1;
    memcpy(kc0, M->kc, sizeof(double) * nc);
    /* softer stops slide more freely but may not hold a string whose own stiffness k0 + Om^2 k2 is
       indefinite (the fluid term at high speed): if the softest stage fails, start stiffer */
    for (start = 1e-4; r != 0 && start < 0.5; start *= 10.0) {
        double scale = start, fac = 30.0;
        memset(q, 0, sizeof(double) * n);
        for (j = 0; j < nc; j++) M->kc[j] = kc0[j] * scale;
        r = equilibrium_at(d, Om, 60);
        while (r == 0 && scale < 1.0) { /* stiffen by fac; a failed stage is retried with sqrt(fac) */
            double next = scale * fac > 1.0 ? 1.0 : scale * fac;
            memcpy(qs, q, sizeof(double) * n);
            for (j = 0; j < nc; j++) M->kc[j] = kc0[j] * next;
            if (equilibrium_at(d, Om, 60) == 0) scale = next;
            else if ((fac = sqrt(fac)) < 1.1) r = 1;
            else memcpy(q, qs, sizeof(double) * n);
        }
    }
    memcpy(M->kc, kc0, sizeof(double) * nc);
    free(kc0);
    return r;
}

int ds_exit_init(DSInstance *d) {
    int n = d->M.n, k;
    if (check_params(d) != DS_OK) return DS_ERROR;
    d->S[1] = d->S[2];
    memset(d->S + d->o_q, 0, sizeof(double) * 3 * n);
    d->S[d->o_om] = VAL(d, VR_OMEGA_TD_SET);
    memset(d->S + d->o_fz, 0, sizeof(double) * d->M.nc); /* nothing frozen (set by consistent_accel) */
    d->S[d->o_nfz] = 0.0;
    if ((int)VAL(d, VR_INIT_EQUILIBRIUM) == 1 && equilibrium(d) != 0) {
        memset(d->S + d->o_q, 0, sizeof(double) * n);
        ds_log(d, DS_WARNING, "logStatusWarning", "initial equilibrium not found; starting from the quasi-static state q = 0");
    }
    k = (int)VAL(d, VR_KICK_MODE);
    if (k >= 1) d->S[d->o_v + k - 1] = VAL(d, VR_KICK_QD);
    d->S[d->o_jvalid] = 0.0;
    d->S[d->o_jstale] = 0.0;
    d->S[d->o_slot] = d->S[d->o_slot + 2] = -1.0;
    d->S[d->o_h] = 0.0;
    d->S[d->o_hp] = 0.0;
    d->S[d->o_eta] = 1.0;
    d->S[d->o_dirty] = 0.0;
    consistent_accel(d);
    ssi_sample(d, d->S[1]);
    update_outputs(d);
    contact_outputs(d);
    return DS_OK;
}

/* Rollback copy of a doStep. The state block minus the tangent caches [o_Kt, o_ssi) (tangent
   blocks, frozen local tangents, LU slots and pivots: ~85 % of the block, rebuilt when needed):
   time, inputs, parameters, q, q', q'', Omega, step sizes, stick-slip window, outputs, counters
   and cached projections. Copied when a doStep starts (paper-3d: 11 kB instead of 80 kB). */
static void save_step_start(DSInstance *d) {
    memcpy(d->S0, d->S, sizeof(double) * d->o_Kt);
    memcpy(d->S0 + d->o_ssi, d->S + d->o_ssi, sizeof(double) * (d->L - d->o_ssi));
}

/* the integrator could not complete the step from t: back to the state at t (the copy of
   save_step_start; the tangent caches are marked invalid and rebuilt by the next step), Discard */
static int step_discarded(DSInstance *d, double t, double at, double ht) {
    ds_log_discarded(d, t, at, ht);
    memcpy(d->S, d->S0, sizeof(double) * d->o_Kt);
    memcpy(d->S + d->o_ssi, d->S0 + d->o_ssi, sizeof(double) * (d->L - d->o_ssi));
    d->S[d->o_jvalid] = 0.0;                           /* tangents rebuilt at the next step */
    d->S[d->o_slot] = d->S[d->o_slot + 2] = -1.0;      /* LU slots refactored */
    d->S[d->o_eta] = 1.0;
    return DS_DISCARD;
}

int ds_do_step(DSInstance *d, double t, double H) {
    double rem = H, ht, hmax = VAL(d, VR_H_MAX), err = 0.0, elapsed = 0.0, max_sub = VAL(d, VR_MAX_SUBSTEPS);
    long nsub = 0;
    int nfail = 0; /* consecutive Newton failures in this doStep */
    if (ds_check_step_args(d, t, H) != DS_OK) return DS_ERROR;
    if (check_params(d) != DS_OK) { ds_set_mode(d, DS_MODE_ERROR); return DS_ERROR; } /* a model error */
    save_step_start(d);
    /* the consistent acceleration of the current state was computed at the end of the last step;
       inputs changed since then: redo it (only the top-drive equation: shift a by m^-1 r_theta) */
    if (d->S[d->o_dirty] >= 2.0) consistent_accel(d);
    else if (d->S[d->o_dirty] >= 1.0) {
        int i, n = d->M.n;
        double *q = d->S + d->o_q, omd = phi(d, q, d->S[d->o_om]), dw = omd - d->S[d->o_omd];
        for (i = 0; i < n; i++) d->S[d->o_a + i] -= d->M.mi_r[i] * dw;
        for (i = 0; i < d->M.R; i++) d->S[d->o_Y + 2 * d->M.R + i] -= d->M.Pmr[i] * dw;
        d->S[d->o_omd] = omd;
    }
    if (d->S[d->o_dirty] != 0.0) d->S[d->o_hp] = 0.0; /* no extrapolation across an input jump */
    d->S[d->o_dirty] = 0.0;
    ht = d->S[d->o_h];
    if (!(ht > 0.0) || ht > hmax) ht = hmax;
    while (rem > 0.0) {
        double N = ceil(rem / ht * (1.0 - 1e-12)), h;
        int r;
        if (N < 1.0) N = 1.0;
        h = rem / N;
        r = d->step(d, h, &err);
        if (r == 0) {
            double fac = 0.9 * pow(err > 1e-8 ? err : 1e-8, -1.0 / 3.0);
            if (N == 1.0) rem = 0.0; else { rem -= h; if (rem < 1e-12 * H) rem = 0.0; }
            elapsed = H - rem;
            d->S[d->o_nsteps] += 1.0;
            if (fmod(d->S[d->o_nsteps], (double)SYNC_EVERY) == 0.0) sync_projections(d);
            ssi_sample(d, rem == 0.0 ? t + H : t + elapsed);
            if (fac >= 1.5) { double hn = h * (fac < 2.0 ? fac : 2.0); if (hn > ht) ht = hn < hmax ? hn : hmax; }
            else if (fac < 0.9) ht = h * fac;
        } else if (r == 1) {
            double fac = 0.9 * pow(err, -1.0 / 3.0);
            d->S[d->o_aux + 6] += 1.0;
            ht = h * (fac > 0.2 ? fac : 0.2);
        } else {
            d->S[d->o_aux + 7] += 1.0;
            ht = 0.25 * h;
            /* the failed attempt refreshed the tangents (threshold THR_RETRY): rebuild them from
               scratch only when that happens REBUILD_AFTER times in a row */
            if (++nfail >= REBUILD_AFTER) { d->S[d->o_jvalid] = 0.0; nfail = 0; }
            else d->S[d->o_jstale] = 1.0;
            d->S[d->o_eta] = 1.0;
        }
        if (r != 2) nfail = 0;
        if (ht < 1e-13 * (1.0 + fabs(t)) || (double)++nsub > max_sub) return step_discarded(d, t, t + elapsed, ht);
    }
    d->S[d->o_h] = ht;
    d->S[1] = t + H;
    update_outputs(d);
    return DS_OK;
}

DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log, void *log_env,
                   int logging_on) {
    DSInstance *d = ds_alloc_instance(instance_name, log, log_env, logging_on);
    int n, nc, N1, nw;
    if (!d) return NULL;
    if (load_model(d, resource_location) != DS_OK) { ds_free(d); return NULL; }
    n = d->M.n; nc = d->M.nc; N1 = n + 1; nw = d->M.ld + 4; /* >= N1, padded vectors */
    layout(d);
    select_kernels(d);
    { const char *e = getenv("DS_SKIP"); d->skip = !(e && e[0] == '0'); }
    d->dg = (double *)calloc(2 * (size_t)d->M.ng + 2 * (size_t)d->M.ld + 2, sizeof(double));
    d->rel = (unsigned char *)calloc((size_t)nc + 1, 1);
    d->relj = (int *)calloc((size_t)nc + 1, sizeof(int));
    d->S = (double *)calloc(d->L, sizeof(double));
    d->S0 = (double *)calloc(d->L, sizeof(double));
    d->y = (double *)calloc(d->M.R4, sizeof(double));
    d->yd = (double *)calloc(d->M.R4, sizeof(double));
    d->Yx = (double *)calloc(d->M.R4, sizeof(double));
    d->F = (double *)calloc(3 * nc + 1, sizeof(double));
    d->W = (double *)calloc((size_t)LW_COUNT * LW_B * ((nc + LW_B - 1) / LW_B + 1), sizeof(double));
    d->f = (double *)calloc(nw, sizeof(double));
    d->R = (double *)calloc(nw, sizeof(double));
    d->x = (double *)calloc(nw, sizeof(double));
    d->x0 = (double *)calloc(nw, sizeof(double));
    d->dx = (double *)calloc(nw, sizeof(double));
    d->xp = (double *)calloc(nw + d->M.R4, sizeof(double));
    d->q1 = (double *)calloc(nw, sizeof(double));
    d->v1 = (double *)calloc(nw, sizeof(double));
    d->tmp = (double *)calloc(nw, sizeof(double));
    d->kq = (double *)calloc(nw, sizeof(double));
    d->js = (int *)calloc((size_t)nc + 1, sizeof(int));
    d->Dls = (double *)calloc(15 * ((size_t)nc + 1), sizeof(double));
    d->piv = (int *)calloc(2 * (size_t)N1, sizeof(int));
    if (!d->S || !d->S0 || !d->y || !d->yd || !d->Yx || !d->F || !d->W || !d->f || !d->R || !d->x || !d->x0 || !d->dx || !d->xp ||
        !d->q1 || !d->v1 || !d->tmp || !d->kq || !d->dg || !d->rel || !d->relj || !d->js || !d->Dls || !d->piv)
        return ds_out_of_memory(d);
    ds_reset(d);
    return d;
}

void ds_free(DSInstance *d) {
    if (!d) return;
    if (d->S && getenv("DS_DEBUG")) {
        const double *a = d->S + d->o_aux;
        { int i, R = d->M.R; double e[3] = {0, 0, 0}, mx[3] = {0, 0, 0}, hp = d->S[d->o_pend];
          if (hp > 0.0) /* the pending increment's share (forces_step) */
              for (i = 0; i < d->M.nc; i++) {
                  double t[3] = {0, 0, 0}, *Y = d->S + d->o_Y; int k;
                  if (d->S[d->o_fz + i] != 0.0) continue;
                  dot3_acc(d->M.Pe + (size_t)3 * i * d->M.ld, d->M.ld, d->S + d->o_dxp, t);
                  for (k = 0; k < 3; k++) { Y[3 * i + k] += 0.25 * hp * hp * t[k]; Y[R + 3 * i + k] += 0.5 * hp * t[k]; Y[2 * R + 3 * i + k] += t[k]; }
              }
          project2(d->M.PeT, d->M.R4, d->M.n, d->S + d->o_q, d->S + d->o_v, d->y, d->yd);
          project(d->M.PeT, d->M.R4, d->M.n, d->S + d->o_a, d->xp, 0);
          for (i = 0; i < R; i++) {
              double *Y = d->S + d->o_Y;
              if (i < 3 * d->M.nc && d->S[d->o_fz + i / 3] != 0.0) continue; /* frozen: not kept */
              if (fabs(Y[i] - d->y[i]) > e[0]) e[0] = fabs(Y[i] - d->y[i]);
              if (fabs(Y[R + i] - d->yd[i]) > e[1]) e[1] = fabs(Y[R + i] - d->yd[i]);
              if (fabs(Y[2 * R + i] - d->xp[i]) > e[2]) e[2] = fabs(Y[2 * R + i] - d->xp[i]);
              if (fabs(d->y[i]) > mx[0]) mx[0] = fabs(d->y[i]);
              if (fabs(d->yd[i]) > mx[1]) mx[1] = fabs(d->yd[i]);
              if (fabs(d->xp[i]) > mx[2]) mx[2] = fabs(d->xp[i]);
          }
          fprintf(stderr, "ds: cache error q %.3g of %.3g, v %.3g of %.3g, a %.3g of %.3g\n", e[0], mx[0], e[1], mx[1], e[2], mx[2]); }
        fprintf(stderr, "ds: steps %.0f force_evals %.0f newton %.0f rejected %.0f failed %.0f lu %.0f "
                "tangent_updates %.0f rebuilds %.0f simd %d released %.0f frozen %.0f\n", d->S[d->o_nsteps], a[4], a[5], a[6],
                a[7], a[8], a[9], a[10], d->simd, a[11], d->S[d->o_nfz]);
    }
    free(d->M.blob); free(d->M.iblob); free(d->M.dblk); free(d->M.m_piv);
    free(d->S); free(d->S0); free(d->y); free(d->yd); free(d->F); free(d->W); free(d->f); free(d->R); free(d->x); free(d->x0);
    free(d->dx); free(d->q1); free(d->v1); free(d->tmp); free(d->kq); free(d->dg); free(d->rel); free(d->relj); free(d->js); free(d->M.gs); free(d->M.Sg); free(d->M.Pf); free(d->M.puv); free(d->Dls); free(d->Yx); free(d->xp);
    free(d->piv); free(d->name);
    free(d);
}

/* ------------------------------------------------------------------ FMU state */
#define DS_CORE_STATE_MAGIC DS_STATE_MAGIC
/* the LU pivots of the iteration matrix are kept in S as doubles (o_piv) and used as ints */
static void ds_core_restored(DSInstance *d) {
    int i;
    for (i = 0; i < 2 * (d->M.n + 1); i++) d->piv[i] = (int)d->S[d->o_piv + i];
}
#include "ds_state.h"
