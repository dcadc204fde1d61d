/* Full-order drillstring FMU model core (C99). Equations: docs/fmu.md, "The full-order model".
 *
 * The FE transient of the case on its free dofs x (displacements from the quasi-static state,
 * ordered node by node), in the frame turning at the top-drive speed Omega:
 *
 *   M xdd + (s_d C0 + Omega G) xd + (K0 + Omega^2 K2) x + r_theta dOmega/dt
 *       = f_bias + sum_j S_j^T F_j(S_j x, S_j xd, Omega) + S_bit^T F_bit
 *   dOmega/dt = (omega_td_set - Omega)/tau_td            (drive_mode 0)
 *             = (torque_motor - T_td(x))/J_td            (drive_mode 1)
 *
 * with K0 = K_a + K_geo (no permanent-contact springs K_b: every node with a stop carries the
 * nonlinear wall law of eqs. 2-4, F_j at its (u, v, theta_z)), the bit-rock law at the bit's
 * (w, theta_z) and the top drive as in the reduced core (drillstring_model.c, same laws: ds_laws.h).
 *
 * Matrices: with the free dofs ordered node by node, the 2-node elements couple a dof only to the
 * dofs of its own and the neighbouring nodes, so M, C0, G, K0, K2 are banded with half bandwidth
 * bw <= 11 (6 dofs per node); they are stored by rows, B[i W + (j - i + bw)] = A(i, j), W = 2 bw + 1
 * (resources/drillstring.bin, written by fmu/full.py). No n x n matrix exists anywhere.
 *
 * Start: the equilibrium of these equations at the initial speed (x' = x'' = 0, Omega constant), by
 * Newton on the static tangent with a pivoted band LU and continuation in k_c (equilibrium); an
 * Error with the residual when it is not found (init_equilibrium = 0: start at x = 0).
 *
 * Integrator: HHT-alpha (alpha from the resources; 0 is the trapezoidal rule of the reduced core)
 *   x1 = x0 + h v0 + h^2 ((1/2 - beta) a0 + beta a1),  v1 = v0 + h ((1 - gamma) a0 + gamma a1),
 *   beta = (1 - alpha)^2/4, gamma = 1/2 - alpha, Omega1 = Omega0 + h/2 (w0 + w1),
 *   R(a1, w1) = M a1 + (1 + alpha) g1 - alpha g0 = 0,  g = K x + C xd + r_theta w - f_nl,
 *   w1 - phi(x1, Omega1) = 0,
 * solved by a modified Newton iteration on the bordered iteration matrix
 *   [ S   c ]   S = M + (1 + alpha) (gamma h (C - J_v) + beta h^2 (K - J_x)),  c = (1 + alpha)(r_theta + h/2 dg/dOmega)
 *   [ b^T d ]   b = -beta h^2 dphi/dx, d = 1 - h/2 dphi/dOmega
 * (J_x, J_v the analytic local wall tangents of ds_laws.h and the bit tangent, added at each node's
 * dofs: they stay inside the band). S is factored by a banded LU without pivoting (see band_lu)
 * and the border by its Schur complement with z = S^-1 c. The factors are kept while the step size
 * and the set of closed contacts (and the bit contact) do not change and Newton converges fast;
 * refactored otherwise. Local error: the Zienkiewicz-Xie estimate |beta - 1/6| h^2 |a1 - a0|_M
 * against rtol (|x1|_M + x_ref) (the Python reference fmu/validation/full_order.py uses the same
 * scheme and estimate) and, at every stop, the same estimate on its lateral displacement against
 * rtol j0 (its clearance); adaptive sub-steps inside each communication step as in the reduced core.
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
#include <time.h>

#define DF_MAGIC "DSFULBIN"
#define DF_FORMAT_VERSION 2u
#define DF_N_SCALARS 16
#define DF_N_INT_FIXED 8
#define DS_NB 100                  /* bins of the stick-slip window */
#define DF_STATE_MAGIC 0x44534646u /* "DSFF" */
#define N_AUX 12
#define N_FOUT 6 /* full-order-only outputs after contact_force_k (fmu/variables.py FULL_OUTPUTS) */

typedef struct {
    int n, nc, nout, bw, W;
    int *out_idx;
    int *cdof; /* (3 nc) free-dof index of (u, v, theta_z) per candidate, -1 where held */
    int *bdof; /* (4) free-dof index of the bit's (u, v, w, theta_z), -1 where held */
    double Omega0, T_s, H_s, WOB_s, TOB_s, R_b, k_bit0, c_bit0, c_ax, q_ref, alpha;
    double *Mb, *C0b, *Gb, *K0b, *K2b; /* n x W row bands */
    double *r_theta, *f_bias, *T_row, *H_row, *bit_s, *c_s;
    double *j0, *Re, *kc, *lk, *cc, *lc, *mus, *mud, *vr, *md;
    double *xi, *mdiag; /* derived: sqrt(1 - mu_d/mu_s), diagonal of M */
    int *Tnz, nT, *Hnz, nH; /* nonzeros of T_row, H_row */
    double *blob, *dblk;
    int *iblob, *idblk;
    uint64_t resource_id;
} FModel;

struct DSInstance {
    char *name;
    ds_log_fn log;
    void *log_env;
    int logging_on;
    FModel M;
    double *S;  /* state block */
    double *S0; /* its part [0, o_cache) at the start of the current doStep (rollback) */
    size_t L;
    size_t o_val, o_x, o_v, o_a, o_g, o_ap, o_om, o_omd, o_h, o_nsteps, o_hp, o_jvalid, o_jstale, o_dirty,
        o_cstale, o_estale, o_ssi, o_dyn, o_fout, o_aux, o_cache, o_lu, o_z, o_sig, o_hJ, o_OmJ, o_sdJ, o_schur, o_gen;
    /* K(Om) = K0 + Om^2 K2 and C(Om) = sd C0 + Om G as two bands for the (Om, sd) of keyOm, keySd
       (keyValid): a pure function of them, outside the state block (see residual) */
    double *Keff, *Ceff, keyOm, keySd, *work; /* work: n x W, the band being factored */
    int keyValid;
    /* DS_DEBUG profile: processor time [s] in doStep, the residuals, the solves, the factorisations,
       the initialisation (clock(), only when DS_DEBUG is set at instantiation) */
    int prof;
    double t_step, t_res, t_solve, t_fac, t_init;
    /* workspace */
    double *x1, *v1, *R, *da, *f, *tmp, *tmp2, *cO, *xp;
};

/* ------------------------------------------------------------------ shared boilerplate */
#define DS_N_DYN(d) (2 * (d)->M.nout + N_FOUT)
#define DS_KICK_NOTE " (a free dof)"
#include "ds_core_common.h"


/* ------------------------------------------------------------------ resources */
/* FNV-1a 64 over the little-endian 64-bit words of p (zero-padded to a multiple of 8): the
   checksum of the full-order resources (fmu/full.py checksum) */
static uint64_t fnv1a_words(const unsigned char *p, size_t n) {
    uint64_t h = 1469598103934665603ull, w;
    size_t i, k;
    for (i = 0; i < n; i += 8) {
        w = 0;
        for (k = 0; k < 8 && i + k < n; k++) w |= (uint64_t)p[i + k] << (8 * k);
        h ^= w;
        h *= 1099511628211ull;
    }
    return h;
}

static int derive_model(DSInstance *d);

/* resources/drillstring.bin of a full-order export (fmu/full.py, to_bytes):
 *   char[8] "DSFULBIN", uint32 version, uint32 n_int, uint64 n_dbl,
 *   int32 ints = n, nc, n_out, bw, 0 x 4, out_idx[n_out], cdof[3 nc], bdof[4]
 *   float64 dbls = scalars[16], M, C0, G, K0, K2 (n W each, row bands), r_theta, f_bias, T_row,
 *     H_row (n each), bit_static (4), c_static (3 nc), j0, R_e, k_c, lam_k, c_c, lam_c, mu_s, mu_d, v_r, md
 *   uint64 fnv1a_words of all preceding bytes
 * scalars = Omega0, T_s, H_s, WOB_s, TOB_s, R_b, k_bit, c_bit, c_ax, q_ref, alpha, 0 x 5 */
static int load_model(DSInstance *d, const char *loc) {
    FModel *M = &d->M;
    uint32_t n_int;
    uint64_t n_dbl, expect;
    int n, nc, nout, bw, W, i, j;
    double *p;
    DSResources r;
    char *path;
    int st = ds_read_resources(d, loc, DF_MAGIC, "full-order drillstring FMU data file", DF_FORMAT_VERSION, DF_N_INT_FIXED, 4000000000ull, fnv1a_words, &r);
    if (st != DS_OK) return st;
    path = r.path; M->iblob = r.ints; M->blob = r.dbls; M->resource_id = r.id;
    n_int = r.n_int; n_dbl = r.n_dbl;
    n = M->iblob[0]; nc = M->iblob[1]; nout = M->iblob[2]; bw = M->iblob[3];
    if (n < 1 || n > 10000000 || nc < 0 || nc > n || nout < 0 || nout > nc || bw < 0 || bw >= n + 1 || bw > 64 ||
        (int)n_int != DF_N_INT_FIXED + nout + 3 * nc + 4) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: bad sizes n=%d nc=%d nout=%d bw=%d", path, n, nc, nout, bw);
        free(path); return DS_ERROR;
    }
    W = 2 * bw + 1;
    expect = DF_N_SCALARS + 5ull * n * W + 4ull * n + 4 + 3ull * nc + 10ull * nc;
    if (n_dbl != expect) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: %lu doubles, expected %lu for n=%d nc=%d bw=%d", path,
               (unsigned long)n_dbl, (unsigned long)expect, n, nc, bw);
        free(path); return DS_ERROR;
    }
    free(path);
    M->n = n; M->nc = nc; M->nout = nout; M->bw = bw; M->W = W;
    M->out_idx = M->iblob + DF_N_INT_FIXED;
    M->cdof = M->out_idx + nout;
    M->bdof = M->cdof + 3 * nc;
    if (ds_check_out_idx(d, M->out_idx, nout, nc) != DS_OK) return DS_ERROR;
    for (i = 0; i < 3 * nc + 4; i++)
        if (M->cdof[i] < -1 || M->cdof[i] >= n) {
            ds_log(d, DS_ERROR, "logStatusError", "resources: dof index %d out of range", M->cdof[i]);
            return DS_ERROR;
        }
    /* a node's local tangent must lie inside the band */
    for (j = 0; j <= nc; j++) {
        const int *q = j < nc ? M->cdof + 3 * j : M->bdof;
        int k, lo = n, hi = -1, m = j < nc ? 3 : 4;
        for (k = 0; k < m; k++) if (q[k] >= 0) { if (q[k] < lo) lo = q[k]; if (q[k] > hi) hi = q[k]; }
        if (hi >= 0 && hi - lo > bw) {
            ds_log(d, DS_ERROR, "logStatusError", "resources: the dofs of node %d span %d > bandwidth %d", j, hi - lo, bw);
            return DS_ERROR;
        }
    }
    p = M->blob;
    M->Omega0 = p[0]; M->T_s = p[1]; M->H_s = p[2]; M->WOB_s = p[3]; M->TOB_s = p[4]; M->R_b = p[5];
    M->k_bit0 = p[6]; M->c_bit0 = p[7]; M->c_ax = p[8]; M->q_ref = p[9]; M->alpha = p[10];
    p += DF_N_SCALARS;
    M->Mb = p; p += (size_t)n * W; M->C0b = p; p += (size_t)n * W; M->Gb = p; p += (size_t)n * W;
    M->K0b = p; p += (size_t)n * W; M->K2b = p; p += (size_t)n * W;
    M->r_theta = p; p += n; M->f_bias = p; p += n; M->T_row = p; p += n; M->H_row = p; p += n;
    M->bit_s = p; p += 4; M->c_s = p; p += 3 * nc;
    M->j0 = p; p += nc; M->Re = p; p += nc; M->kc = p; p += nc; M->lk = p; p += nc; M->cc = p; p += nc;
    M->lc = p; p += nc; M->mus = p; p += nc; M->mud = p; p += nc; M->vr = p; p += nc; M->md = p; p += nc;
    if (ds_check_finite(d, M->blob, n_dbl) != DS_OK) return DS_ERROR;
    if (!(M->q_ref > 0.0) || !(M->R_b > 0.0) || !(M->alpha <= 0.0 && M->alpha >= -1.0 / 3.0)) {
        ds_log(d, DS_ERROR, "logStatusError", "resources: q_ref and R_b must be > 0, alpha in [-1/3, 0]");
        return DS_ERROR;
    }
    if (derive_model(d) != 0) {
        ds_log(d, DS_ERROR, "logStatusError", "resources: out of memory or a non-positive mass diagonal");
        return DS_ERROR;
    }
    return DS_OK;
}

static int derive_model(DSInstance *d) {
    FModel *M = &d->M;
    int n = M->n, nc = M->nc, i, j;
    M->dblk = (double *)calloc((size_t)nc + n + 1, sizeof(double));
    M->idblk = (int *)calloc(2 * (size_t)n + 2, sizeof(int));
    if (!M->dblk || !M->idblk) return 1;
    M->xi = M->dblk;
    M->mdiag = M->dblk + nc;
    for (j = 0; j < nc; j++) {
        double mus = M->mus[j], mud = M->mud[j] > mus ? mus : M->mud[j];
        M->xi[j] = mus > 0.0 ? sqrt(1.0 - mud / mus) : 0.0;
    }
    for (i = 0; i < n; i++) {
        M->mdiag[i] = M->Mb[(size_t)i * M->W + M->bw];
        if (!(M->mdiag[i] > 0.0)) return 1;
    }
    M->Tnz = M->idblk; M->nT = 0;
    for (i = 0; i < n; i++) if (M->T_row[i] != 0.0) M->Tnz[M->nT++] = i;
    M->Hnz = M->idblk + n + 1; M->nH = 0;
    for (i = 0; i < n; i++) if (M->H_row[i] != 0.0) M->Hnz[M->nH++] = i;
    return 0;
}

/* ------------------------------------------------------------------ band kernels */
/* row i of a band holds A(i, i - bw .. i + bw); entries outside 0..n-1 are zero (fmu/full.py) */
static inline int band_lo(int i, int bw) { return i < bw ? bw - i : 0; }
static inline int band_hi(int i, int bw, int n, int W) { return i + bw >= n ? W - (i + bw - n + 1) : W; }

/* out = (K0 + Om^2 K2) x + (sd C0 + Om G) v + mass_scale M a (a may be NULL) */
static void band_linear(const FModel *M, const double *x, const double *v, const double *a, double Om, double sd,
                        double *out) {
    int n = M->n, bw = M->bw, W = M->W, i, k;
    double O2 = Om * Om;
    for (i = 0; i < n; i++) {
        size_t r = (size_t)i * W;
        const double *k0 = M->K0b + r, *k2 = M->K2b + r, *c0 = M->C0b + r, *g = M->Gb + r, *m = M->Mb + r;
        const double *xx = x + i - bw, *vv = v + i - bw;
        int lo = band_lo(i, bw), hi = band_hi(i, bw, n, W);
        double s0 = 0.0, s2 = 0.0, sc = 0.0, sg = 0.0, sm = 0.0;
        for (k = lo; k < hi; k++) {
            s0 += k0[k] * xx[k];
            s2 += k2[k] * xx[k];
            sc += c0[k] * vv[k];
            sg += g[k] * vv[k];
        }
        if (a) { const double *aa = a + i - bw; for (k = lo; k < hi; k++) sm += m[k] * aa[k]; }
        out[i] = (s0 + O2 * s2) + (sd * sc + Om * sg) + sm;
    }
}

/* The band products are latency-bound sums (the compiler keeps the order of a floating-point
   sum: no vectorised reduction without -ffast-math): interior rows are taken four at a time, each
   with its own sum in the same order as row by row, so that four independent chains are in
   flight and the results are those of the row-by-row loop. */
#define INTERIOR4(i, bw, n) ((i) >= (bw) && (i) + 3 < (n) - (bw))

/* out = B y for one band B */
static void band_mv(const FModel *M, const double *B, const double *y, double *out) {
    int n = M->n, bw = M->bw, W = M->W, i = 0, k;
    while (i < n) {
        if (INTERIOR4(i, bw, n)) {
            const double *b0 = B + (size_t)i * W, *b1 = b0 + W, *b2 = b1 + W, *b3 = b2 + W, *yy = y + i - bw;
            double s0 = 0.0, s1 = 0.0, s2 = 0.0, s3 = 0.0;
            for (k = 0; k < W; k++) {
                s0 += b0[k] * yy[k]; s1 += b1[k] * yy[k + 1]; s2 += b2[k] * yy[k + 2]; s3 += b3[k] * yy[k + 3];
            }
            out[i] = s0; out[i + 1] = s1; out[i + 2] = s2; out[i + 3] = s3;
            i += 4;
        } else {
            const double *b = B + (size_t)i * W, *yy = y + i - bw;
            int lo = band_lo(i, bw), hi = band_hi(i, bw, n, W);
            double s = 0.0;
            for (k = lo; k < hi; k++) s += b[k] * yy[k];
            out[i] = s;
            i++;
        }
    }
}

/* *q1 = y1^T B y1, *q2 = y2^T B y2 for a symmetric band B (M), from its upper half only:
   y^T B y = sum_i y_i (B_ii y_i + 2 sum_{k=1..bw} B_{i,i+k} y_{i+k}) (half the reads of band_mv;
   partial sums over even and odd k: four independent chains per row) */
static void band_quad2(const FModel *M, const double *B, const double *y1, const double *y2, double *q1, double *q2) {
    int n = M->n, bw = M->bw, W = M->W, i, k;
    double Q1 = 0.0, Q2 = 0.0;
    for (i = 0; i < n; i++) {
        const double *b = B + (size_t)i * W + bw, *p1 = y1 + i, *p2 = y2 + i;
        int hi = i + bw >= n ? n - 1 - i : bw;
        double a1 = 0.0, a2 = 0.0, c1 = 0.0, c2 = 0.0;
        for (k = 1; k + 1 <= hi; k += 2) {
            a1 += b[k] * p1[k]; a2 += b[k] * p2[k]; c1 += b[k + 1] * p1[k + 1]; c2 += b[k + 1] * p2[k + 1];
        }
        for (; k <= hi; k++) { a1 += b[k] * p1[k]; a2 += b[k] * p2[k]; }
        Q1 += p1[0] * (b[0] * p1[0] + 2.0 * (a1 + c1));
        Q2 += p2[0] * (b[0] * p2[0] + 2.0 * (a2 + c2));
    }
    *q1 = Q1; *q2 = Q2;
}

/* In-place LU without pivoting of the band matrix A (n x W rows, half bandwidth bw): A = L U with
 * L unit lower (below the diagonal of the band), U upper (diagonal and above). Without row
 * exchanges the factors stay inside the band (no fill-in beyond bw), so the factorisation costs
 * n bw^2 multiply-adds. Pivoting is not needed here: the iteration matrix is
 * M + (1 + alpha)(gamma h C + beta h^2 K) minus the local contact tangents, dominated at the step
 * sizes of the integrator by M (positive definite), with C0 from Rayleigh damping and the contact
 * normal stiffness dN/dG >= 0; K0 + Om^2 K2 itself is indefinite where a span turns above its
 * lateral critical speed (paper-3d: eigenvalues down to -1.2 kN/m), a term of beta h^2 |K_neg|
 * ~ 3e-4 kg against nodal masses of kg; G and the friction tangents are the small non-symmetric
 * part. Gaussian elimination without pivoting is stable for matrices with a positive definite
 * symmetric part (Golub & Van Loan, Matrix Computations, sec. 4.4). The
 * pivots are checked: a pivot that is not positive and finite, or below 1e-14 of the diagonal entry
 * it came from, is reported (1) and the caller treats it as a failed step. */
static int band_lu(double *A, int n, int bw) {
    int W = 2 * bw + 1, i, k, r;
    for (k = 0; k < n; k++) {
        double *rk = A + (size_t)k * W, piv = rk[bw], inv;
        int last = k + bw < n - 1 ? k + bw : n - 1;
        if (!(piv > 0.0) || !isfinite(piv)) return 1;
        inv = 1.0 / piv;
        for (r = k + 1; r <= last; r++) {
            double *rr = A + (size_t)r * W; /* A(r, j) at rr[j - r + bw] */
            int off = bw - (r - k);          /* column k in row r */
            double l = rr[off] * inv;
            rr[off] = l;
            /* A(r, k+1 .. k+bw) -= l A(k, k+1 .. k+bw) */
            for (i = 1; i <= bw && k + i < n; i++) rr[off + i] -= l * rk[bw + i];
        }
    }
    return 0;
}

/* The factors in the layout of the solves (P, n W doubles): L row by row (n x bw: L(i, i-bw..i-1)),
   then per row 1/U(i, i) and U(i, i+1..i+bw) (n x (bw + 1)). Each sweep of band_solve reads only
   its own triangle, contiguously, and multiplies by the stored reciprocal of the pivot. */
static void band_pack(const double *A, int n, int bw, double *P) {
    int W = 2 * bw + 1, i, k;
    double *L = P, *U = P + (size_t)n * bw;
    for (i = 0; i < n; i++) {
        const double *ri = A + (size_t)i * W;
        for (k = 0; k < bw; k++) L[(size_t)i * bw + k] = ri[k];
        U[(size_t)i * (bw + 1)] = 1.0 / ri[bw];
        for (k = 1; k <= bw; k++) U[(size_t)i * (bw + 1) + k] = ri[bw + k];
    }
}

/* solve (L U) y = b in place with the packed factors P (band_pack). Each row's sum over its (up
   to bw) band entries in four partial sums (k mod 4): four independent chains instead of one (the
   rows themselves are sequential). */
static void band_solve(const double *P, int n, int bw, double *b) {
    int i, k;
    const double *L = P, *U = P + (size_t)n * bw;
    for (i = 0; i < n; i++) { /* L: unit lower */
        const double *ri = L + (size_t)i * bw, *bb = b + i - bw;
        int lo = i < bw ? bw - i : 0;
        double p0 = 0.0, p1 = 0.0, p2 = 0.0, p3 = 0.0;
        for (k = lo; k + 3 < bw; k += 4) {
            p0 += ri[k] * bb[k]; p1 += ri[k + 1] * bb[k + 1]; p2 += ri[k + 2] * bb[k + 2]; p3 += ri[k + 3] * bb[k + 3];
        }
        for (; k < bw; k++) p0 += ri[k] * bb[k];
        b[i] -= (p0 + p1) + (p2 + p3);
    }
    for (i = n - 1; i >= 0; i--) { /* U */
        const double *ri = U + (size_t)i * (bw + 1), *bb = b + i;
        int hi = i + bw >= n ? bw - (i + bw - n + 1) : bw;
        double p0 = 0.0, p1 = 0.0, p2 = 0.0, p3 = 0.0;
        for (k = 1; k + 3 <= hi; k += 4) {
            p0 += ri[k] * bb[k]; p1 += ri[k + 1] * bb[k + 1]; p2 += ri[k + 2] * bb[k + 2]; p3 += ri[k + 3] * bb[k + 3];
        }
        for (; k <= hi; k++) p0 += ri[k] * bb[k];
        b[i] = (b[i] - ((p0 + p1) + (p2 + p3))) * ri[0];
    }
}

/* Banded LU WITH partial pivoting (LAPACK dgbtf2, unblocked), for the equilibrium only: about the
 * quasi-static state the static tangent K0 + Om^2 K2 - J_x is indefinite where a span turns above
 * its own lateral critical speed (the centrifugal -Om^2 M of the turning frame exceeds its bending
 * stiffness; gyroscopic coupling keeps the motion stable, not the static tangent), so the
 * pivot-free band_lu does not apply. Column storage AB[(kv + i - j) + j ldab], kv = 2 bw,
 * ldab = 3 bw + 1 (row exchanges widen U to 2 bw). B is the row band of the matrix (n x W).
 * 0: ok, 1: a zero pivot. */
static int band_lu_piv(const double *B, int n, int bw, double *AB, int *ipiv) {
    int W = 2 * bw + 1, kv = 2 * bw, ldab = 3 * bw + 1, i, j, c, ju = 0;
#define AB_(r, cc) AB[(size_t)(kv + (r) - (cc)) + (size_t)(cc) * ldab]
    memset(AB, 0, sizeof(double) * (size_t)n * ldab);
    for (i = 0; i < n; i++)
        for (c = 0; c < W; c++) { j = i + c - bw; if (j >= 0 && j < n) AB_(i, j) = B[(size_t)i * W + c]; }
    for (j = 0; j < n; j++) {
        int km = bw < n - 1 - j ? bw : n - 1 - j, p = 0, jp;
        double amax = fabs(AB_(j, j)), piv;
        for (i = 1; i <= km; i++) if (fabs(AB_(j + i, j)) > amax) { amax = fabs(AB_(j + i, j)); p = i; }
        jp = j + p;
        ipiv[j] = jp;
        if (!(amax > 0.0) || !isfinite(amax)) return 1;
        if (j + bw + p > ju) ju = j + bw + p < n - 1 ? j + bw + p : n - 1;
        if (jp != j) for (c = j; c <= ju; c++) { double t = AB_(j, c); AB_(j, c) = AB_(jp, c); AB_(jp, c) = t; }
        piv = 1.0 / AB_(j, j);
        for (i = 1; i <= km; i++) AB_(j + i, j) *= piv;
        for (c = j + 1; c <= ju; c++) {
            double u = AB_(j, c);
            if (u != 0.0) for (i = 1; i <= km; i++) AB_(j + i, c) -= AB_(j + i, j) * u;
        }
    }
    return 0;
}

static void band_solve_piv(const double *AB, const int *ipiv, int n, int bw, double *b) {
    int kv = 2 * bw, ldab = 3 * bw + 1, i, j;
    for (j = 0; j < n - 1; j++) {
        int km = bw < n - 1 - j ? bw : n - 1 - j, l = ipiv[j];
        double t;
        if (l != j) { t = b[l]; b[l] = b[j]; b[j] = t; }
        t = b[j];
        for (i = 1; i <= km; i++) b[j + i] -= AB_(j + i, j) * t;
    }
    for (j = n - 1; j >= 0; j--) {
        int lo = j - kv > 0 ? j - kv : 0;
        double t = (b[j] /= AB_(j, j));
        for (i = lo; i < j; i++) b[i] -= AB_(i, j) * t;
    }
#undef AB_
}

static double dot(int n, const double *x, const double *y) {
    int i; double s = 0.0;
    for (i = 0; i < n; i++) s += x[i] * y[i];
    return s;
}

static double sdot(const int *idx, int m, const double *x, const double *y) {
    int i; double s = 0.0;
    for (i = 0; i < m; i++) s += x[idx[i]] * y[idx[i]];
    return s;
}

/* ------------------------------------------------------------------ laws */
static inline double at(const double *x, int k) { return k >= 0 ? x[k] : 0.0; }

static LawPar law_par(const FModel *M, int j) {
    LawPar p;
    p.j0 = M->j0[j]; p.lk = M->lk[j]; p.lc = M->lc[j]; p.kc = M->kc[j]; p.cc = M->cc[j]; p.Re = M->Re[j];
    p.mus = M->mus[j]; p.mud = M->mud[j]; p.xi = M->xi[j]; p.vr = M->vr[j];
    return p;
}

/* candidate j at the state (x, v, Om): local (F_x, F_y, T_z), N, G, tangent D (or NULL) */
static void wall(const DSInstance *d, int j, const double *x, const double *v, double Om, double F[3], double *N,
                 double *G, double *D) {
    const FModel *M = &d->M;
    const int *q = M->cdof + 3 * j;
    LawPar p = law_par(M, j);
    double nearw;
    law_body(&p, VAL(d, VR_MU_SCALE), VAL(d, VR_CONTACT_DAMPING_SCALE), M->c_s[3 * j] + at(x, q[0]),
             M->c_s[3 * j + 1] + at(x, q[1]), at(v, q[0]), at(v, q[1]), at(v, q[2]), Om, 1, F, N, G, D, &nearw);
}

static void bit_local(const DSInstance *d, double w, double wd, double om_bit, double *WOB, double *TOB) {
    const FModel *M = &d->M;
    ds_bit_law(d->S + d->o_val, M->bit_s[2], M->WOB_s, M->c_ax, M->R_b, w, wd, om_bit, WOB, TOB);
}

/* bit penetration into the rock (> 0: in contact); -1 when k_bit = 0 */
static double bit_pen(const DSInstance *d, const double *x) {
    const FModel *M = &d->M;
    double k = VAL(d, VR_K_BIT);
    if (k <= 0.0) return -1.0;
    return at(x, M->bdof[2]) + M->WOB_s / k + (VAL(d, VR_WOB_SET) - M->WOB_s) * (M->c_ax + 1.0 / k);
}

/* bit tangent by forward differences on (w, wd, thd, Om) (as the reduced core):
   Db[0..3] = d(-WOB)/d(.), Db[4..7] = d(-TOB)/d(.) */
static void bit_tangent(const DSInstance *d, const double *x, const double *v, double Om, double Db[8]) {
    const FModel *M = &d->M;
    double xb[4], hb[4], W0, T0, W1, T1;
    int k;
    xb[0] = M->bit_s[2] + at(x, M->bdof[2]); xb[1] = at(v, M->bdof[2]); xb[2] = at(v, M->bdof[3]); xb[3] = Om;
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

/* f = f_bias + sum_j S_j^T F_j + S_bit^T F_bit at (x, v, Om); aux = WOB, TOB, N_max, n_contacts */
static void forces(DSInstance *d, const double *x, const double *v, double Om, double *f) {
    const FModel *M = &d->M;
    int j, nc = M->nc;
    double Nmax = 0.0, ncont = 0.0, WOB, TOB, pmax = 0.0;
    int jN = -1, jP = -1;
    memcpy(f, M->f_bias, sizeof(double) * M->n);
    for (j = 0; j < nc; j++) {
        const int *q = M->cdof + 3 * j;
        double F[3], N, G;
        wall(d, j, x, v, Om, F, &N, &G, NULL);
        if (q[0] >= 0) f[q[0]] += F[0];
        if (q[1] >= 0) f[q[1]] += F[1];
        if (q[2] >= 0) f[q[2]] += F[2];
        if (N > Nmax) { Nmax = N; jN = j; }
        if (G > 0.0) { ncont += 1.0; if (G > pmax * M->j0[j]) { pmax = G / M->j0[j]; jP = j; } }
    }
    bit_local(d, M->bit_s[2] + at(x, M->bdof[2]), at(v, M->bdof[2]), Om + at(v, M->bdof[3]), &WOB, &TOB);
    if (M->bdof[2] >= 0) f[M->bdof[2]] -= WOB;
    if (M->bdof[3] >= 0) f[M->bdof[3]] -= TOB;
    d->S[d->o_aux + 0] = WOB; d->S[d->o_aux + 1] = TOB; d->S[d->o_aux + 2] = Nmax; d->S[d->o_aux + 3] = ncont;
    d->S[d->o_aux + 9] = jN; d->S[d->o_aux + 10] = pmax; d->S[d->o_aux + 11] = jP;
    d->S[d->o_aux + 4] += 1.0;
}

/* contact signature of the state: the sign of G at every candidate and of the bit penetration
   (a change of it means the iteration matrix lost or gained a contact stiffness) */
static void signature(const DSInstance *d, const double *x, double *sig) {
    const FModel *M = &d->M;
    int j;
    for (j = 0; j < M->nc; j++) {
        const int *q = M->cdof + 3 * j;
        double u = M->c_s[3 * j] + at(x, q[0]), w = M->c_s[3 * j + 1] + at(x, q[1]);
        sig[j] = u * u + w * w > M->j0[j] * M->j0[j] ? 1.0 : 0.0;
    }
    sig[M->nc] = bit_pen(d, x) > 0.0 ? 1.0 : 0.0;
}

/* top-drive equation */
static double td_torque(const DSInstance *d, const double *x) {
    return d->M.T_s + sdot(d->M.Tnz, d->M.nT, d->M.T_row, x);
}
static double phi(const DSInstance *d, const double *x, double Om) {
    if ((int)VAL(d, VR_DRIVE_MODE) == 1) return (VAL(d, VR_TORQUE_MOTOR) - td_torque(d, x)) / VAL(d, VR_J_TD);
    return (VAL(d, VR_OMEGA_TD_SET) - Om) / VAL(d, VR_TAU_TD);
}

/* ------------------------------------------------------------------ iteration matrix */
/* add s * D (rows: the candidate's dofs rq, columns: cq) into band A */
static inline void band_add(double *A, int W, int bw, int r, int c, double v) {
    if (r >= 0 && c >= 0) A[(size_t)r * W + (c - r + bw)] += v;
}

/* A = mk M + ck (sd C0 + Om G - J_v) + kk (K0 + Om^2 K2 - J_x) with the local tangents at (x, v, Om);
   cO = dg/dOm = 2 Om K2 x + G v - df/dOm (when cO != NULL); records the contact signature */
static void assemble(DSInstance *d, double *A, const double *x, const double *v, double Om, double mk, double ck,
                     double kk, double *cO) {
    const FModel *M = &d->M;
    int n = M->n, W = M->W, bw = M->bw, j, k;
    size_t e, nW = (size_t)n * W;
    double sd = VAL(d, VR_DAMPING_SCALE), O2 = Om * Om, Db[8];
    for (e = 0; e < nW; e++)
        A[e] = mk * M->Mb[e] + (ck * (sd * M->C0b[e] + Om * M->Gb[e]) + kk * (M->K0b[e] + O2 * M->K2b[e]));
    if (cO) {
        band_mv(M, M->K2b, x, cO);
        band_mv(M, M->Gb, v, d->tmp2);
        for (k = 0; k < n; k++) cO[k] = 2.0 * Om * cO[k] + d->tmp2[k];
    }
    for (j = 0; j < M->nc; j++) {
        const int *q = M->cdof + 3 * j;
        double F[3], N, G, D[ND];
        int a;
        wall(d, j, x, v, Om, F, &N, &G, D);
        for (a = 0; a < 3; a++) {
            band_add(A, W, bw, q[a], q[0], -kk * D[2 * a] - ck * D[6 + 3 * a]);
            band_add(A, W, bw, q[a], q[1], -kk * D[2 * a + 1] - ck * D[6 + 3 * a + 1]);
            band_add(A, W, bw, q[a], q[2], -ck * D[6 + 3 * a + 2]);
            if (cO && q[a] >= 0) cO[q[a]] -= D[15 + a];
        }
    }
    bit_tangent(d, x, v, Om, Db);
    {
        int w = M->bdof[2], t = M->bdof[3];
        band_add(A, W, bw, w, w, -kk * Db[0] - ck * Db[1]);
        band_add(A, W, bw, w, t, -ck * Db[2]);
        band_add(A, W, bw, t, w, -kk * Db[4] - ck * Db[5]);
        band_add(A, W, bw, t, t, -ck * Db[6]);
        if (cO) { if (w >= 0) cO[w] -= Db[3]; if (t >= 0) cO[t] -= Db[7]; }
    }
    signature(d, x, d->S + d->o_sig);
}

static double c_beta(const DSInstance *d) { double a = d->M.alpha; return 0.25 * (1.0 - a) * (1.0 - a); }
static double c_gamma(const DSInstance *d) { return 0.5 - d->M.alpha; }

static int factor_body(DSInstance *d, double h, const double *x1, const double *v1, double Om1, double *A, double *z,
                       double bb, double al, double ga, int mode1);

/* the bordered iteration matrix at the iterate (x1, v1, Om1) for step h: LU of S, z = S^-1 c and the
   Schur complement d - b^T z. 0: ok, 1: non-positive pivot */
static int factor(DSInstance *d, double h, const double *x1, const double *v1, double Om1) {
    int mode1 = (int)VAL(d, VR_DRIVE_MODE) == 1, r;
    double al = d->M.alpha, ga = c_gamma(d), bb = c_beta(d) * h * h;
    clock_t c0 = d->prof ? clock() : 0;
    r = factor_body(d, h, x1, v1, Om1, d->work, d->S + d->o_z, bb, al, ga, mode1);
    if (d->prof) d->t_fac += (double)(clock() - c0) / CLOCKS_PER_SEC;
    return r;
}

static int factor_body(DSInstance *d, double h, const double *x1, const double *v1, double Om1, double *A, double *z,
                       double bb, double al, double ga, int mode1) {
    FModel *M = &d->M;
    int n = M->n, i;
    double s;
    assemble(d, A, x1, v1, Om1, 1.0, (1.0 + al) * ga * h, (1.0 + al) * bb, d->cO);
    d->S[d->o_aux + 8] += 1.0;
    d->S[d->o_jvalid] = 0.0;
    if (band_lu(A, n, M->bw) != 0) return 1;
    band_pack(A, n, M->bw, d->S + d->o_lu);
    for (i = 0; i < n; i++) z[i] = (1.0 + al) * (M->r_theta[i] + 0.5 * h * d->cO[i]);
    band_solve(d->S + d->o_lu, n, M->bw, z);
    /* Schur complement of the top-drive row: d - b^T z, b = beta h^2 T_row / J_td (drive_mode 1) */
    if (mode1) s = 1.0 - bb / VAL(d, VR_J_TD) * sdot(M->Tnz, M->nT, M->T_row, z);
    else s = 1.0 + 0.5 * h / VAL(d, VR_TAU_TD);
    if (!(fabs(s) > 1e-300) || !isfinite(s)) return 1;
    d->S[d->o_schur] = s;
    d->S[d->o_hJ] = h;
    d->S[d->o_OmJ] = Om1;
    d->S[d->o_sdJ] = VAL(d, VR_DAMPING_SCALE);
    d->S[d->o_jvalid] = 1.0;
    d->S[d->o_gen] += 1.0;
    return 0;
}

/* (da, dw) = -(bordered matrix)^-1 (R1, R2) with the stored factors */
static void bordered_solve(DSInstance *d, double h, const double *R1, double R2, double *da, double *dw) {
    FModel *M = &d->M;
    int n = M->n, i;
    const double *z = d->S + d->o_z;
    double bb = c_beta(d) * h * h, by = 0.0, w;
    for (i = 0; i < n; i++) da[i] = -R1[i];
    band_solve(d->S + d->o_lu, n, M->bw, da);
    if ((int)VAL(d, VR_DRIVE_MODE) == 1) by = bb / VAL(d, VR_J_TD) * sdot(M->Tnz, M->nT, M->T_row, da);
    w = (-R2 - by) / d->S[d->o_schur];
    for (i = 0; i < n; i++) da[i] -= z[i] * w;
    *dw = w;
}

/* ------------------------------------------------------------------ integrator */
#define KAPPA 0.03
#define MAXIT 10
#define THETA_STALE 0.3

/* x1, v1, Om1 from the unknowns (a1, w1) */
static void predict(const DSInstance *d, double h, const double *a1, double w1, double *x1, double *v1, double *Om1) {
    const FModel *M = &d->M;
    int n = M->n, i;
    const double *x0 = d->S + d->o_x, *v0 = d->S + d->o_v, *a0 = d->S + d->o_a;
    double be = c_beta(d), ga = c_gamma(d), h2 = h * h;
    for (i = 0; i < n; i++) {
        x1[i] = x0[i] + h * v0[i] + h2 * ((0.5 - be) * a0[i] + be * a1[i]);
        v1[i] = v0[i] + h * ((1.0 - ga) * a0[i] + ga * a1[i]);
    }
    *Om1 = d->S[d->o_om] + 0.5 * h * (d->S[d->o_omd] + w1);
}

/* g = K(Om) x + C(Om) v + r_theta w - f(x, v, Om) into g (f is left in d->f) */
static void g_of(DSInstance *d, const double *x, const double *v, double Om, double w, double *g) {
    const FModel *M = &d->M;
    int n = M->n, i;
    forces(d, x, v, Om, d->f);
    band_linear(M, x, v, NULL, Om, VAL(d, VR_DAMPING_SCALE), g);
    for (i = 0; i < n; i++) g[i] += M->r_theta[i] * w - d->f[i];
}

/* the HHT residual R = M a1 + (1 + alpha) g1 - alpha g0, g1 = g(x1, v1, Om1, w1) into g (as g_of),
   in one pass over the five bands (the values of g_of and band_mv, operation for operation) */
static void residual(DSInstance *d, const double *x, const double *v, const double *a, double Om, double w,
                     const double *g0, double *g, double *R) {
    const FModel *M = &d->M;
    int n = M->n, bw = M->bw, W = M->W, i, k;
    double O2 = Om * Om, sd = VAL(d, VR_DAMPING_SCALE), al = M->alpha, *f = d->f;
    forces(d, x, v, Om, f);
    if ((int)VAL(d, VR_DRIVE_MODE) == 0 && Om == VAL(d, VR_OMEGA_TD_SET) && d->Keff) {
        /* at the set speed (drive_mode 0: Omega stays there exactly): three bands instead of five,
           K(Om) and C(Om) combined once per (Om, sd); the path depends only on the state and the
           inputs, so a replay gives the same numbers */
        if (!d->keyValid || d->keyOm != Om || d->keySd != sd) {
            size_t e, nW = (size_t)n * W;
            for (e = 0; e < nW; e++) {
                d->Keff[e] = M->K0b[e] + O2 * M->K2b[e];
                d->Ceff[e] = sd * M->C0b[e] + Om * M->Gb[e];
            }
            d->keyOm = Om; d->keySd = sd; d->keyValid = 1;
        }
        i = 0;
        while (i < n) { /* interior rows two at a time (six independent sums; each row's in its order) */
            size_t r = (size_t)i * W;
            const double *kk = d->Keff + r, *cc = d->Ceff + r, *m = M->Mb + r;
            const double *xx = x + i - bw, *vv = v + i - bw, *aa = a + i - bw;
            double sk = 0.0, sc = 0.0, sm = 0.0, gi;
            if (i >= bw && i + 1 < n - bw) {
                double tk = 0.0, tc = 0.0, tm = 0.0, gj;
                for (k = 0; k < W; k++) {
                    sk += kk[k] * xx[k]; sc += cc[k] * vv[k]; sm += m[k] * aa[k];
                    tk += kk[W + k] * xx[k + 1]; tc += cc[W + k] * vv[k + 1]; tm += m[W + k] * aa[k + 1];
                }
                gj = tk + tc;
                gj += M->r_theta[i + 1] * w - f[i + 1];
                g[i + 1] = gj;
                R[i + 1] = tm + ((1.0 + al) * gj - al * g0[i + 1]);
            } else {
                int lo = band_lo(i, bw), hi = band_hi(i, bw, n, W);
                for (k = lo; k < hi; k++) {
                    sk += kk[k] * xx[k];
                    sc += cc[k] * vv[k];
                    sm += m[k] * aa[k];
                }
            }
            gi = sk + sc;
            gi += M->r_theta[i] * w - f[i];
            g[i] = gi;
            R[i] = sm + ((1.0 + al) * gi - al * g0[i]);
            i += i >= bw && i + 1 < n - bw ? 2 : 1;
        }
        return;
    }
    for (i = 0; i < n; i++) {
        size_t r = (size_t)i * W;
        const double *k0 = M->K0b + r, *k2 = M->K2b + r, *c0 = M->C0b + r, *gb = M->Gb + r, *m = M->Mb + r;
        const double *xx = x + i - bw, *vv = v + i - bw, *aa = a + i - bw;
        int lo = band_lo(i, bw), hi = band_hi(i, bw, n, W);
        double s0 = 0.0, s2 = 0.0, sc = 0.0, sg = 0.0, sm = 0.0, gi;
        for (k = lo; k < hi; k++) {
            s0 += k0[k] * xx[k];
            s2 += k2[k] * xx[k];
            sc += c0[k] * vv[k];
            sg += gb[k] * vv[k];
            sm += m[k] * aa[k];
        }
        gi = (s0 + O2 * s2) + (sd * sc + Om * sg) + 0.0;
        gi += M->r_theta[i] * w - f[i];
        g[i] = gi;
        R[i] = sm + ((1.0 + al) * gi - al * g0[i]);
    }
}


/* one HHT-alpha step of size h. 0: accepted (state advanced); 1: error too large (*err);
   2: Newton failed (or a non-positive pivot) with a fresh iteration matrix.
   The iteration matrix is refactored at the first iterate when it is missing, was built for
   another step size or damping scale, or the last step converged slowly; and at the current
   iterate when Newton diverges or would not converge within MAXIT on a matrix not built in this
   step (an impact: the contact stiffness is absent at the predictor but present at the iterates). */
static int try_step(DSInstance *d, double h, double *err) {
    FModel *M = &d->M;
    int n = M->n, i, it, converged = 0, fresh = 0;
    double *x1 = d->x1, *v1 = d->v1, *R = d->R, *da = d->da, *a1 = d->xp, w1, Om1 = 0.0, dw, prev = 0.0;
    const double *a0 = d->S + d->o_a, *ap = d->S + d->o_ap, *g0 = d->S + d->o_g;
    double al = M->alpha, be = c_beta(d), omd0 = d->S[d->o_omd], hp = d->S[d->o_hp];
    double rho = hp > 0.0 ? h / hp : 0.0, rtol = VAL(d, VR_RTOL), xref = M->q_ref, theta = 0.0;
    if (rho > 2.0) rho = 2.0;
    /* predictor: linear extrapolation of the accelerations of the last two steps */
    for (i = 0; i < n; i++) a1[i] = a0[i] + rho * (a0[i] - ap[i]);
    w1 = omd0 + rho * (omd0 - ap[n]);
    for (it = 0; it < MAXIT; it++) {
        double nrm = 0.0, R2, xn = 0.0;
        predict(d, h, a1, w1, x1, v1, &Om1);
        if (it == 0) {
            int need = d->S[d->o_jvalid] == 0.0 || d->S[d->o_hJ] != h || d->S[d->o_jstale] != 0.0 ||
                       d->S[d->o_sdJ] != VAL(d, VR_DAMPING_SCALE);
            if (need) {
                if (factor(d, h, x1, v1, Om1) != 0) return 2;
                fresh = 1;
            }
            d->S[d->o_jstale] = 0.0;
        }
        if (d->prof) { clock_t c0 = clock(); residual(d, x1, v1, a1, Om1, w1, g0, d->tmp, R); d->t_res += (double)(clock() - c0) / CLOCKS_PER_SEC; }
        else residual(d, x1, v1, a1, Om1, w1, g0, d->tmp, R);
        R2 = w1 - phi(d, x1, Om1);
        d->S[d->o_aux + 5] += 1.0;
        if (d->prof) { clock_t c0 = clock(); bordered_solve(d, h, R, R2, da, &dw); d->t_solve += (double)(clock() - c0) / CLOCKS_PER_SEC; }
        else bordered_solve(d, h, R, R2, da, &dw);
        for (i = 0; i < n; i++) {
            double t = be * h * h * da[i];
            nrm += M->mdiag[i] * t * t;
            xn += M->mdiag[i] * x1[i] * x1[i];
        }
        nrm = sqrt(nrm) / (rtol * (sqrt(xn) + xref));
        { double t = 0.5 * h * dw / (rtol * (fabs(Om1) + 1.0)); nrm = sqrt(nrm * nrm + t * t); }
        if (!isfinite(nrm)) return 2;
        if (prev > 0.0) {
            theta = nrm / prev;
            int slow = theta >= 1.0 || pow(theta, MAXIT - 1 - it) / (1.0 - theta) * nrm > KAPPA;
            if (fresh && theta >= 1.0) return 2; /* diverging on a matrix of this step */
            if (slow && !fresh) {
                /* diverging, or too slow to converge within MAXIT, on an older matrix */
                if (factor(d, h, x1, v1, Om1) != 0) return 2; /* at this iterate; redo its increment */
                fresh = 1;
                prev = 0.0;
                bordered_solve(d, h, R, R2, da, &dw);
                nrm = 0.0;
                for (i = 0; i < n; i++) { double t = be * h * h * da[i]; nrm += M->mdiag[i] * t * t; }
                nrm = sqrt(nrm) / (rtol * (sqrt(xn) + xref));
                { double t = 0.5 * h * dw / (rtol * (fabs(Om1) + 1.0)); nrm = sqrt(nrm * nrm + t * t); }
                if (!isfinite(nrm)) return 2;
            }
        }
        for (i = 0; i < n; i++) a1[i] += da[i];
        w1 += dw;
        if (prev > 0.0) {
            if (theta / (1.0 - theta) * nrm <= KAPPA) { converged = 1; break; }
        } else if (nrm <= 1e-3 * KAPPA) { converged = 1; break; }
        prev = nrm;
    }
    if (!converged) return 2;
    if (it >= 3 || theta > THETA_STALE) d->S[d->o_jstale] = 1.0;
    predict(d, h, a1, w1, x1, v1, &Om1);
    /* local error: |beta - 1/6| h^2 |a1 - a0|_M / (rtol (|x1|_M + x_ref)) and the Omega term */
    /* the norms |a1 - a0|_M, |x1|_M from the upper half of M (symmetric) in one pass */
    for (i = 0; i < n; i++) d->tmp2[i] = a1[i] - a0[i];
    {
        double ea, ex;
        band_quad2(M, M->Mb, d->tmp2, x1, &ea, &ex);
        double e = fabs(be - 1.0 / 6.0) * h * h * sqrt(ea > 0.0 ? ea : 0.0) / (rtol * (sqrt(ex > 0.0 ? ex : 0.0) + xref));
        double eo = h / 12.0 * (w1 - omd0) / (rtol * (fabs(Om1) + 1.0)), el = 0.0, c = fabs(be - 1.0 / 6.0) * h * h;
        int j;
        /* local error at every stop: the same estimate on the node's lateral (u, v) displacement
           against rtol times its radial clearance j0. The global M-norm alone lets one node's error
           be rtol |x|_M / sqrt(m_node): paper-3d, a few um per step at a 38 kg bit node, the
           penetration scale itself (k_c = 1e9 N/m: kN of contact force), and a kicked run with
           1 ms steps went into a spurious violent whirl that 50 us steps do not show */
        for (j = 0; j < M->nc; j++) {
            const int *q = M->cdof + 3 * j;
            double du = q[0] >= 0 ? a1[q[0]] - a0[q[0]] : 0.0, dv = q[1] >= 0 ? a1[q[1]] - a0[q[1]] : 0.0;
            double t = M->j0[j] > 0.0 ? c * sqrt(du * du + dv * dv) / (rtol * M->j0[j]) : 0.0;
            if (t > el) el = t;
        }
        *err = sqrt(e * e + eo * eo);
        if (el > *err) *err = el;
    }
    if (!isfinite(*err)) return 2;
    if (*err > 1.0) return 1;
    /* accepted: g1 from R = 0, g1 = (alpha g0 - M a1)/(1 + alpha) (to the Newton tolerance) */
    if (al != 0.0) { /* g1 enters the next residual only through alpha g1 */
        band_mv(M, M->Mb, a1, da);
        for (i = 0; i < n; i++) d->S[d->o_g + i] = (al * g0[i] - da[i]) / (1.0 + al);
    } else memcpy(d->S + d->o_g, d->tmp, sizeof(double) * n); /* g at the last iterate (unused: alpha = 0) */
    memcpy(d->S + d->o_ap, a0, sizeof(double) * n);
    d->S[d->o_ap + n] = omd0;
    d->S[d->o_hp] = h;
    memcpy(d->S + d->o_x, x1, sizeof(double) * n);
    memcpy(d->S + d->o_v, v1, sizeof(double) * n);
    memcpy(d->S + d->o_a, a1, sizeof(double) * n);
    d->S[d->o_om] = Om1;
    d->S[d->o_omd] = w1;
    return 0;
}

/* consistent acceleration M a = -g(x, v, Om, w) with w = phi, at the current state; by the
   banded LU of M (in the LU area: the iteration matrix is refactored by the next step) */
static int consistent_accel(DSInstance *d) {
    FModel *M = &d->M;
    int n = M->n, i;
    double *x = d->S + d->o_x, *v = d->S + d->o_v, *a = d->S + d->o_a, Om = d->S[d->o_om], w, *A = d->work;
    w = phi(d, x, Om);
    g_of(d, x, v, Om, w, d->S + d->o_g);
    memcpy(A, M->Mb, sizeof(double) * (size_t)n * M->W);
    d->S[d->o_jvalid] = 0.0;
    if (band_lu(A, n, M->bw) != 0) return 1;
    band_pack(A, n, M->bw, d->S + d->o_lu);
    for (i = 0; i < n; i++) a[i] = -d->S[d->o_g + i];
    band_solve(d->S + d->o_lu, n, M->bw, a);
    d->S[d->o_omd] = w;
    return 0;
}

/* ------------------------------------------------------------------ stick-slip index */
static double omega_bit(const DSInstance *d) { return d->S[d->o_om] + at(d->S + d->o_v, d->M.bdof[3]); }

#include "ds_ssi.h"


/* ------------------------------------------------------------------ outputs */
static int is_contact_output(const DSInstance *d, unsigned vr) {
    return vr == VR_CONTACT_FORCE_MAX || vr == VR_N_CONTACTS ||
           (vr >= VR_DYN_BASE && vr < (unsigned)(VR_DYN_BASE + 2 * d->M.nout + N_FOUT - 1)); /* not the residual */
}

static void update_outputs(DSInstance *d) {
    FModel *M = &d->M;
    const double *x = d->S + d->o_x, *v = d->S + d->o_v;
    double Om = d->S[d->o_om], WOB, TOB, u, w;
    bit_local(d, M->bit_s[2] + at(x, M->bdof[2]), at(v, M->bdof[2]), Om + at(v, M->bdof[3]), &WOB, &TOB);
    VAL(d, VR_OMEGA_BIT) = omega_bit(d);
    VAL(d, VR_OMEGA_SURFACE) = Om;
    VAL(d, VR_TORQUE_SURFACE) = td_torque(d, x);
    VAL(d, VR_TOB) = TOB;
    VAL(d, VR_WOB) = WOB;
    VAL(d, VR_HOOK_LOAD) = M->H_s + sdot(M->Hnz, M->nH, M->H_row, x);
    u = M->bit_s[0] + at(x, M->bdof[0]);
    w = M->bit_s[1] + at(x, M->bdof[1]);
    VAL(d, VR_BIT_LATERAL) = sqrt(u * u + w * w);
    VAL(d, VR_BIT_AXIAL) = at(x, M->bdof[2]);
    VAL(d, VR_SSI) = ssi_value(d);
    VAL(d, VR_SUBSTEPS) = d->S[d->o_nsteps];
    d->S[d->o_cstale] = 1.0;
    d->S[d->o_estale] = 1.0;
}

/* the contact group and the energy, evaluated at the current state when read */
static void contact_outputs(DSInstance *d) {
    FModel *M = &d->M;
    int k;
    const double *x = d->S + d->o_x, *v = d->S + d->o_v;
    double Om = d->S[d->o_om];
    forces(d, x, v, Om, d->f);
    VAL(d, VR_CONTACT_FORCE_MAX) = d->S[d->o_aux + 2] > 0.0 ? d->S[d->o_aux + 2] : 0.0;
    VAL(d, VR_N_CONTACTS) = d->S[d->o_aux + 3];
    {
        int jN = (int)d->S[d->o_aux + 9], jP = (int)d->S[d->o_aux + 11];
        double *fo = d->S + d->o_fout;
        fo[0] = d->S[d->o_aux + 10];
        fo[1] = jP >= 0 ? M->md[jP] : 0.0;
        fo[2] = jN >= 0 && d->S[d->o_aux + 2] > 0.0 ? M->md[jN] : 0.0;
        fo[3] = M->bit_s[0] + at(x, M->bdof[0]);
        fo[4] = M->bit_s[1] + at(x, M->bdof[1]);
    }
    for (k = 0; k < M->nout; k++) {
        int jj = M->out_idx[k];
        const int *q = M->cdof + 3 * jj;
        double u = M->c_s[3 * jj] + at(x, q[0]), w = M->c_s[3 * jj + 1] + at(x, q[1]), F[3], N, G;
        wall(d, jj, x, v, Om, F, &N, &G, NULL);
        d->S[d->o_dyn + k] = sqrt(u * u + w * w);
        d->S[d->o_dyn + M->nout + k] = N > 0.0 ? N : 0.0;
    }
    d->S[d->o_cstale] = 0.0;
}

/* the energy output, evaluated at the current state when read (three band products: not at every
   communication point where only the contact outputs are read) */
static void energy_output(DSInstance *d) {
    FModel *M = &d->M;
    int n = M->n, i, j;
    const double *x = d->S + d->o_x, *v = d->S + d->o_v;
    double Om = d->S[d->o_om], E = 0.0, kb = VAL(d, VR_K_BIT), *kx = d->tmp, *mv = d->tmp2;
    /* energy in the frame turning at Omega: 1/2 v^T M v + 1/2 x^T (K0 + Om^2 K2) x - f_bias^T x + U
       (the reduced core's definition in physical coordinates) */
    band_mv(M, M->K2b, x, kx);
    band_mv(M, M->Mb, v, mv);
    for (i = 0; i < n; i++) E += 0.5 * v[i] * mv[i] + 0.5 * Om * Om * x[i] * kx[i] - M->f_bias[i] * x[i];
    band_mv(M, M->K0b, x, kx);
    for (i = 0; i < n; i++) E += 0.5 * x[i] * kx[i];
    for (j = 0; j < M->nc; j++) {
        const int *q = M->cdof + 3 * j;
        double u = M->c_s[3 * j] + at(x, q[0]), w = M->c_s[3 * j + 1] + at(x, q[1]);
        E += contact_potential(M->kc[j], M->lk[j], sqrt(u * u + w * w) - M->j0[j]);
    }
    if (kb > 0.0) {
        double w_rock = M->bit_s[2] - M->WOB_s / kb - (VAL(d, VR_WOB_SET) - M->WOB_s) * (M->c_ax + 1.0 / kb);
        E += bit_potential(kb, M->bit_s[2] + at(x, M->bdof[2]) - w_rock);
    }
    VAL(d, VR_ENERGY) = E;
    d->S[d->o_estale] = 0.0;
}

/* ------------------------------------------------------------------ variables */
int ds_set(DSInstance *d, unsigned vr, double value) {
    int mode = ds_mode(d);
    if (ds_check_set(d, vr, value, &VARS) != DS_OK) return DS_ERROR;
    if (VAL(d, vr) != value && (mode == DS_MODE_STEP || mode == DS_MODE_INIT)) {
        int no_effect = vr == VR_RTOL || vr == VR_H_MAX || vr == VR_SSI_WINDOW || vr == VR_MAX_SUBSTEPS;
        if (!no_effect) {
            d->S[d->o_dirty] = 2.0;    /* consistent acceleration redone at the next step */
            d->S[d->o_jstale] = 1.0;   /* and the iteration matrix */
            d->S[d->o_cstale] = 1.0;
            d->S[d->o_estale] = 1.0;
        }
    }
    VAL(d, vr) = value;
    return DS_OK;
}

int ds_get(DSInstance *d, unsigned vr, double *value) {
    int no = d->M.nout;
    if (d->S[d->o_cstale] != 0.0 && is_contact_output(d, vr)) contact_outputs(d);
    if (d->S[d->o_estale] != 0.0 && vr == VR_ENERGY) energy_output(d);
    if (vr >= 1 && vr <= VR_N_FIXED) { *value = VAL(d, vr); return DS_OK; }
    if (vr >= VR_DYN_BASE && vr - VR_DYN_BASE < (unsigned)(2 * no)) { *value = d->S[d->o_dyn + vr - VR_DYN_BASE]; return DS_OK; }
    if (vr >= VR_DYN_BASE + 2 * no && vr - VR_DYN_BASE - 2 * no < (unsigned)N_FOUT) {
        *value = d->S[d->o_fout + vr - VR_DYN_BASE - 2 * no];
        return DS_OK;
    }
    ds_log(d, DS_ERROR, "logStatusError", "value reference %u does not exist", vr);
    return DS_ERROR;
}

/* ------------------------------------------------------------------ life cycle */
static void layout(DSInstance *d) {
    int n = d->M.n, nc = d->M.nc;
    size_t o = 3;
    d->o_val = o; o += VR_N_FIXED;
    d->o_x = o; o += n; d->o_v = o; o += n; d->o_a = o; o += n; d->o_g = o; o += n;
    d->o_ap = o; o += n + 1;
    d->o_om = o++; d->o_omd = o++; d->o_h = o++; d->o_nsteps = o++; d->o_hp = o++;
    d->o_jvalid = o++; d->o_jstale = o++; d->o_dirty = o++; d->o_cstale = o++; d->o_estale = o++;
    d->o_ssi = o; o += 3 + 5 * DS_NB;
    d->o_dyn = o; o += 2 * d->M.nout;
    d->o_fout = o; o += N_FOUT;
    /* aux: WOB, TOB, N_max, n_contacts, then counters: force evaluations, Newton iterations,
       rejected steps, failed Newton solves, factorisations */
    d->o_aux = o; o += N_AUX;
    /* caches (not in the rollback copy): the factored iteration matrix and what it was built for */
    d->o_cache = o;
    d->o_lu = o; o += (size_t)n * d->M.W;
    d->o_z = o; o += n;
    d->o_sig = o; o += nc + 1;
    d->o_hJ = o++; d->o_OmJ = o++; d->o_sdJ = o++; d->o_schur = o++; d->o_gen = o++;
    d->L = o;
}

/* Newton on the equilibrium g(x) = (K0 + Om^2 K2) x - f(x, 0, Om) = 0 at the speed Om (the
   transient laws at rest in the turning frame: wall law with mu(v_g = Om R_e), bit law), from the
   current x, on the banded tangent K - J_x (in the LU area) with backtracking on the residual
   norm. *res: the residual norm |g| [N] at the returned x, *iters += the iterations.
   0: converged: full Newton step below 1e-10 of |x|_Md + x_ref, or residual below tol;
   1: not converged. */
static int equilibrium_at(DSInstance *d, double Om, int maxit, double tol, double *res, int *iters, double *AB,
                          int *ipiv) {
    FModel *M = &d->M;
    int n = M->n, i, it;
    double *x = d->S + d->o_x, *zero = d->v1, *A = d->S + d->o_lu, *R = d->R, *dx = d->da, nr, nt = 0.0;
    memset(zero, 0, sizeof(double) * n);
    d->S[d->o_jvalid] = 0.0;
    g_of(d, x, zero, Om, 0.0, R); /* r_theta w with w = 0: the equilibrium at constant speed */
    nr = sqrt(dot(n, R, R));
    *res = nr;
    for (it = 0; it < maxit; it++) {
        double lam = 1.0, sx = 0.0, sn = 0.0;
        if (nr <= tol) return 0;
        ++*iters;
        assemble(d, A, x, zero, Om, 0.0, 0.0, 1.0, NULL);
        if (band_lu_piv(A, n, M->bw, AB, ipiv) != 0) return 1;
        for (i = 0; i < n; i++) dx[i] = -R[i];
        band_solve_piv(AB, ipiv, n, M->bw, dx);
        memcpy(d->x1, x, sizeof(double) * n);
        for (;;) {
            for (i = 0; i < n; i++) x[i] = d->x1[i] + lam * dx[i];
            g_of(d, x, zero, Om, 0.0, R);
            nt = sqrt(dot(n, R, R));
            if (nt <= (1.0 - 1e-4 * lam) * nr || lam < 1e-4) break;
            lam *= 0.5;
        }
        nr = nt;
        *res = nr;
        for (i = 0; i < n; i++) { sx += M->mdiag[i] * dx[i] * dx[i]; sn += M->mdiag[i] * x[i] * x[i]; }
        if (lam == 1.0 && sqrt(sx) < 1e-10 * (sqrt(sn) + M->q_ref)) return 0;
    }
    return nr <= tol ? 0 : 1;
}

/* Pseudo-transient continuation (Psi-tc, Kelley & Keyes 1998) of the same equilibrium g(x) = 0 from
   the current x: the steps of implicit Euler on the pseudo-dynamics M dx/dtau = -g(x),
   (M / dtau + K - J_x) dx = -g(x), x += dx, with the pseudo-time step dtau [s^2] grown by switched
   evolution relaxation, dtau *= |g_old| / |g_new|, at least by PTC_GROW when |g| fell and at most by
   PTC_GROW_MAX; a step that more than doubles |g| (or is not finite) is rejected and retried with
   dtau / 4. As dtau grows the steps become Newton's. Unlike Newton's line search along one
   linearised direction, M / dtau bounds every step at the pseudo-dynamics' time scale: on paper-3d
   at 200 rpm the upper string rolls round the casing wall by up to 3 rad, and a slide s along the
   wall leaves its circle by s^2 / (2 j0) in the Cartesian dofs (24 kN at k_c = 1e9 N/m for 2.5 mm in
   casing 1), while nodes cross the wall (stiffness 0 to k_c over ~5e-11 m): Newton advances by
   millimetres per iteration there, Psi-tc converges (docs/fmu-validation.md §5). Same arguments and
   result as equilibrium_at; maxit counts the factorisations (rejected steps included). */
#define PTC_TAU0 1e-6
#define PTC_GROW 1.5
#define PTC_GROW_MAX 10.0
#define PTC_ITERS 6000
static int equilibrium_ptc(DSInstance *d, double Om, int maxit, double tol, double *res, int *iters, double *AB,
                           int *ipiv) {
    FModel *M = &d->M;
    int n = M->n, i, it;
    double *x = d->S + d->o_x, *zero = d->v1, *A = d->S + d->o_lu, *R = d->R, *dx = d->da, *R0 = d->tmp;
    double nr, nt, tau = PTC_TAU0;
    memset(zero, 0, sizeof(double) * n);
    d->S[d->o_jvalid] = 0.0;
    g_of(d, x, zero, Om, 0.0, R);
    nr = sqrt(dot(n, R, R));
    *res = nr;
    for (it = 0; it < maxit && nr > tol; it++) {
        double g;
        ++*iters;
        assemble(d, A, x, zero, Om, 1.0 / tau, 0.0, 1.0, NULL);
        if (band_lu_piv(A, n, M->bw, AB, ipiv) != 0) { tau *= 0.25; continue; }
        for (i = 0; i < n; i++) dx[i] = -R[i];
        band_solve_piv(AB, ipiv, n, M->bw, dx);
        memcpy(d->x1, x, sizeof(double) * n);
        memcpy(R0, R, sizeof(double) * n);
        for (i = 0; i < n; i++) x[i] = d->x1[i] + dx[i];
        g_of(d, x, zero, Om, 0.0, R);
        nt = sqrt(dot(n, R, R));
        if (!(nt <= 2.0 * nr)) { /* rejected (also NaN): back to the step start */
            memcpy(x, d->x1, sizeof(double) * n);
            memcpy(R, R0, sizeof(double) * n);
            tau *= 0.25;
            continue;
        }
        g = nr / nt;
        if (nt < nr && g < PTC_GROW) g = PTC_GROW;
        tau *= g > PTC_GROW_MAX ? PTC_GROW_MAX : g;
        nr = nt;
        *res = nr;
    }
    return nr <= tol ? 0 : 1;
}

/* The equilibrium at the initial speed, from x = 0 (the quasi-static state, where the static
   friction mu_s of the quasi-static solver acts instead of the transient mu(v_g)). Newton first;
   when it fails (hundreds of stops whose stiffness switches from 0 to k_c over 1/(pi lam_k) ~ 5e-11 m:
   the line search stalls when a step moves nodes across the wall), by continuation in the stop
   stiffness as the reduced core and the quasi-static solver: k_c scaled by s = 1e-4, 30 s, ... 1,
   each stage from the equilibrium of the softer one (a failed stage retried with the square root
   of the factor; a failed first stage with s = 1e-3, 1e-2, 0.1); k_c restored exactly afterwards.
   Converged when the residual |g| is below 1e-9 |f_bias| + 1e-6 N (or the full Newton step is
   negligible). When that fails too, by pseudo-transient continuation from x = 0 (equilibrium_ptc).
   Where plain Newton or the k_c continuation converges, their equilibrium is returned as before.
   *res the final residual [N], *iters the Newton iterations (pseudo-transient steps included),
   *start the first continuation factor (0: plain Newton, -1: pseudo-transient continuation).
   0: converged, 1: not. */
#define PLAIN_ITERS 300
static int equilibrium(DSInstance *d, double *res, int *iters, double *start_out) {
    FModel *M = &d->M;
    int n = M->n, nc = M->nc, j, r = 1;
    double *x = d->S + d->o_x, Om = d->S[d->o_om], start, *kc0, *xs;
    double tol = 1e-9 * sqrt(dot(n, M->f_bias, M->f_bias)) + 1e-6, *AB;
    int *ipiv;
    *iters = 0; *start_out = 0.0;
    kc0 = (double *)malloc(sizeof(double) * ((size_t)nc + n + 1 + (size_t)n * (3 * M->bw + 1)));
    ipiv = (int *)malloc(sizeof(int) * (size_t)n);
    if (!kc0 || !ipiv) { free(kc0); free(ipiv); *res = -1.0; return 1; }
    xs = kc0 + nc;
    AB = xs + n;
    /* plain Newton first, with up to PLAIN_ITERS iterations: where the string has several equilibria
       (above the speed at which K0 + Om^2 K2 turns indefinite, e.g. a vertical top section that can
       rest centred or on the casing) Newton from x = 0 reaches the one nearest the quasi-static
       state, the one the reduced core's Newton from q = 0 reaches; the continuation from soft stops
       may land on another (docs/fmu-validation.md §7). short-3d at 60 rpm: 170 iterations. */
    if (equilibrium_at(d, Om, PLAIN_ITERS, tol, res, iters, AB, ipiv) == 0) { free(kc0); free(ipiv); return 0; }
    memcpy(kc0, M->kc, sizeof(double) * nc);
    for (start = 1e-4; r != 0 && start < 0.5; start *= 10.0) {
        double scale = start, fac = 30.0;
        *start_out = start;
        memset(x, 0, sizeof(double) * n);
        for (j = 0; j < nc; j++) M->kc[j] = kc0[j] * scale;
        r = equilibrium_at(d, Om, 60, tol, res, iters, AB, ipiv);
        while (r == 0 && scale < 1.0) {
            double next = scale * fac > 1.0 ? 1.0 : scale * fac;
            memcpy(xs, x, sizeof(double) * n);
            for (j = 0; j < nc; j++) M->kc[j] = kc0[j] * next;
            if (equilibrium_at(d, Om, 60, tol, res, iters, AB, ipiv) == 0) scale = next;
            else if ((fac = sqrt(fac)) < 1.1) r = 1;
            else memcpy(x, xs, sizeof(double) * n);
        }
    }
    memcpy(M->kc, kc0, sizeof(double) * nc);
    if (r != 0) {
        /* both stalled (paper-3d at 200 rpm / 10 kN): pseudo-transient continuation from x = 0 */
        *start_out = -1.0;
        memset(x, 0, sizeof(double) * n);
        r = equilibrium_ptc(d, Om, PTC_ITERS, tol, res, iters, AB, ipiv);
    }
    free(kc0);
    free(ipiv);
    return r;
}

static int exit_init_body(DSInstance *d);

int ds_exit_init(DSInstance *d) {
    clock_t c0 = clock();
    int r = exit_init_body(d);
    if (d->prof) d->t_init += (double)(clock() - c0) / CLOCKS_PER_SEC;
    return r;
}

static int exit_init_body(DSInstance *d) {
    int n = d->M.n, k;
    if (check_params(d) != DS_OK) return DS_ERROR;
    d->S[1] = d->S[2];
    memset(d->S + d->o_x, 0, sizeof(double) * 4 * n);
    d->S[d->o_fout + 5] = 0.0;
    d->S[d->o_om] = VAL(d, VR_OMEGA_TD_SET);
    if ((int)VAL(d, VR_INIT_EQUILIBRIUM) == 1) {
        double res, start, fb = sqrt(dot(n, d->M.f_bias, d->M.f_bias));
        int iters;
        if (equilibrium(d, &res, &iters, &start) != 0) {
            ds_log(d, DS_ERROR, "logStatusError",
                   "initial equilibrium at omega = %g rad/s not found: residual %.3g N (%.3g of the static loads "
                   "%.3g N) after %d Newton iterations with k_c and pseudo-transient continuation; set "
                   "init_equilibrium = 0 to start from the quasi-static state", d->S[d->o_om], res,
                   res / (fb > 0.0 ? fb : 1.0), fb, iters);
            return DS_ERROR;
        }
        d->S[d->o_fout + 5] = res;
        ds_log(d, DS_OK, "logEvents", "initial equilibrium at omega = %g rad/s: residual %.3g N (%.3g of the static "
               "loads), %d Newton iterations%s", d->S[d->o_om], res, res / (fb > 0.0 ? fb : 1.0), iters,
               start > 0.0 ? " with k_c continuation" : start < 0.0 ? " with pseudo-transient continuation" : "");
    }
    k = (int)VAL(d, VR_KICK_MODE);
    if (k >= 1) d->S[d->o_v + k - 1] = VAL(d, VR_KICK_QD);
    d->S[d->o_jvalid] = 0.0;
    d->S[d->o_jstale] = 0.0;
    d->S[d->o_h] = 0.0;
    d->S[d->o_hp] = 0.0;
    d->S[d->o_dirty] = 0.0;
    if (consistent_accel(d) != 0) {
        ds_log(d, DS_ERROR, "logStatusError", "mass matrix: a non-positive pivot in its banded LU");
        return DS_ERROR;
    }
    memset(d->S + d->o_ap, 0, sizeof(double) * (n + 1));
    ssi_sample(d, d->S[1]);
    update_outputs(d);
    contact_outputs(d);
    energy_output(d);
    return DS_OK;
}

static void save_step_start(DSInstance *d) { memcpy(d->S0, d->S, sizeof(double) * d->o_cache); }

/* saved: the state block was copied at the step start (save_step_start); when not, no sub-step
   was accepted and the state is that of the step start already (a rejected or failed try changes
   only counters and the validity flags of the iteration matrix) */
static int step_discarded(DSInstance *d, double t, double at_t, double ht, int saved) {
    ds_log_discarded(d, t, at_t, ht);
    if (saved) memcpy(d->S, d->S0, sizeof(double) * d->o_cache);
    d->S[d->o_jvalid] = 0.0; /* the iteration matrix is refactored by the next step */
    return DS_DISCARD;
}

static int do_step_body(DSInstance *d, double t, double H);

int ds_do_step(DSInstance *d, double t, double H) {
    clock_t c0;
    int r;
    if (!d->prof) return do_step_body(d, t, H);
    c0 = clock();
    r = do_step_body(d, t, H);
    d->t_step += (double)(clock() - c0) / CLOCKS_PER_SEC;
    return r;
}

static int do_step_body(DSInstance *d, double t, double H) {
    double rem = H, ht, hmax = VAL(d, VR_H_MAX), err = 0.0, elapsed = 0.0, max_sub = VAL(d, VR_MAX_SUBSTEPS);
    long nsub = 0;
    int saved = 0;
    if (ds_check_step_args(d, t, H) != DS_OK) return DS_ERROR;
    if (check_params(d) != DS_OK) { ds_set_mode(d, DS_MODE_ERROR); return DS_ERROR; }
    /* the rollback copy (~5 n doubles) only when the step can need it: before a consistent
       acceleration, or before a try that is not the whole communication step (a single accepted
       try ends the step; a failed one leaves the state as it was) */
    if (d->S[d->o_dirty] != 0.0) {
        save_step_start(d);
        saved = 1;
        if (consistent_accel(d) != 0) return step_discarded(d, t, t, 0.0, saved);
        d->S[d->o_hp] = 0.0; /* no extrapolation across an input jump */
    }
    d->S[d->o_dirty] = 0.0;
    ht = d->S[d->o_h];
    if (!(ht > 0.0) || ht > hmax) ht = hmax;
    while (rem > 0.0) {
        double N = ceil(rem / ht * (1.0 - 1e-12)), h;
        int r;
        if (N < 1.0) N = 1.0;
        h = rem / N;
        if (!saved && N > 1.0) { save_step_start(d); saved = 1; }
        r = try_step(d, h, &err);
        if (r == 0) {
            double fac = 0.9 * pow(err > 1e-8 ? err : 1e-8, -1.0 / 3.0);
            if (N == 1.0) rem = 0.0; else { rem -= h; if (rem < 1e-12 * H) rem = 0.0; }
            elapsed = H - rem;
            d->S[d->o_nsteps] += 1.0;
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
            d->S[d->o_jvalid] = 0.0;
        }
        if (ht < 1e-13 * (1.0 + fabs(t)) || (double)++nsub > max_sub) return step_discarded(d, t, t + elapsed, ht, saved);
    }
    d->S[d->o_h] = ht;
    d->S[1] = t + H;
    update_outputs(d);
    return DS_OK;
}

DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log, void *log_env,
                   int logging_on) {
    DSInstance *d = ds_alloc_instance(instance_name, log, log_env, logging_on);
    int n;
    if (!d) return NULL;
    if (load_model(d, resource_location) != DS_OK) { ds_free(d); return NULL; }
    n = d->M.n;
    layout(d);
    d->S = (double *)calloc(d->L, sizeof(double));
    d->S0 = (double *)calloc(d->o_cache, sizeof(double));
    d->x1 = (double *)calloc(n, sizeof(double));
    d->v1 = (double *)calloc(n, sizeof(double));
    d->R = (double *)calloc(n, sizeof(double));
    d->da = (double *)calloc(n, sizeof(double));
    d->f = (double *)calloc(n, sizeof(double));
    d->tmp = (double *)calloc(n, sizeof(double));
    d->tmp2 = (double *)calloc(n, sizeof(double));
    d->cO = (double *)calloc(n, sizeof(double));
    d->xp = (double *)calloc(n + 1, sizeof(double));
    d->work = (double *)calloc((size_t)n * d->M.W, sizeof(double));
    d->Keff = (double *)malloc(sizeof(double) * (size_t)n * d->M.W); /* optional: NULL -> five-band path */
    d->Ceff = d->Keff ? (double *)malloc(sizeof(double) * (size_t)n * d->M.W) : NULL;
    if (!d->Ceff) { free(d->Keff); d->Keff = NULL; }
    d->keyValid = 0;
    d->prof = getenv("DS_DEBUG") != NULL;
    if (!d->S || !d->S0 || !d->x1 || !d->v1 || !d->R || !d->da || !d->f || !d->tmp || !d->tmp2 || !d->cO || !d->xp || !d->work)
        return ds_out_of_memory(d);
    ds_reset(d);
    return d;
}

void ds_free(DSInstance *d) {
    if (!d) return;
    if (d->S && getenv("DS_DEBUG")) {
        const double *a = d->S + d->o_aux;
        fprintf(stderr, "ds(full): steps %.0f force_evals %.0f newton %.0f rejected %.0f failed %.0f factorisations %.0f\n",
                d->S[d->o_nsteps], a[4], a[5], a[6], a[7], a[8]);
        fprintf(stderr, "ds(full) cpu: init %.4f s doStep %.4f s residual %.4f s solve %.4f s factor %.4f s\n",
                d->t_init, d->t_step, d->t_res, d->t_solve, d->t_fac);
    }
    free(d->M.blob); free(d->M.iblob); free(d->M.dblk); free(d->M.idblk);
    free(d->S); free(d->S0); free(d->x1); free(d->v1); free(d->R); free(d->da); free(d->f); free(d->tmp);
    free(d->tmp2); free(d->cO); free(d->xp); free(d->Keff); free(d->Ceff); free(d->work); free(d->name);
    free(d);
}

/* ------------------------------------------------------------------ FMU state */
#define DS_CORE_STATE_MAGIC DF_STATE_MAGIC
static void ds_core_restored(DSInstance *d) { (void)d; } /* everything is in S */
#include "ds_state.h"
