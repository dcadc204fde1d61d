/* Drillstring FMU model core (C99). Equations: docs/fmu.md.
 *
 *   m qdd + (s_d c0 + Omega g) qd + (k0 + Omega^2 k2) q + r_theta dOmega/dt
 *       = f_bias + sum_j P_j^T F_j(P_j q, P_j qd, Omega) + P_bit^T F_bit
 *   dOmega/dt = (omega_td_set - Omega)/tau_td            (drive_mode 0)
 *             = (torque_motor - T_td(q))/J_td            (drive_mode 1)
 *
 * integrated by the trapezoidal (Newmark average-acceleration) rule with Newton iterations on a
 * cached LU of the analytic/finite-difference Jacobian, and adaptive sub-steps inside each
 * communication step (error estimate h^2/12 (a1 - a0), Zienkiewicz-Xie).
 */
#include "drillstring_model.h"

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
#define DS_STATE_MAGIC 0x44534653u /* "DSFS" */
#define PI 3.14159265358979323846

typedef struct {
    int n, nc, nout, m_identity, k0_diagonal;
    int *out_idx;
    /* scalars */
    double Omega0, T_s, H_s, WOB_s, TOB_s, R_b, k_bit0, c_bit0, c_ax, q_ref;
    double *m, *c0, *g, *k0, *k2, *r_theta, *f_bias, *T_row, *H_row;
    double *P_bit, *bit_s; /* 4 x n rows (u, v, w, theta_z), static (4) */
    double *P_c, *c_s;     /* (3 nc) x n rows (u, v, theta_z per node), static (3 nc) */
    double *j0, *Re, *kc, *lk, *cc, *lc, *mus, *mud, *vr;
    double *m_lu; int *m_piv; /* LU of m */
    double *blob;             /* all doubles, owned */
    int *iblob;
} DSModel;

struct DSInstance {
    char *name;
    ds_log_fn log;
    void *log_env;
    int logging_on;
    DSModel M;
    /* state block */
    double *S;
    size_t L;
    size_t o_val, o_q, o_v, o_a, o_om, o_omd, o_h, o_nsteps, o_jvalid, o_jh, o_lu, o_piv, o_ssi,
        o_dyn, o_aux;
    /* workspace (no allocation in doStep) */
    double *y, *yd, *F, *f, *R, *x, *x0, *dx, *q1, *v1, *tmp, *Jq, *Jv, *JO, *B;
    int *piv;
};

/* ------------------------------------------------------------------ logging */
void ds_log(DSInstance *d, int status, const char *category, const char *fmt, ...) {
    char buf[1024];
    va_list ap;
    if (!d || !d->log) return;
    if (!d->logging_on && status == DS_OK) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    d->log(d->log_env, d->name, status, category, buf);
}

void ds_set_logging(DSInstance *d, int on) { d->logging_on = on; }
int ds_mode(const DSInstance *d) { return (int)d->S[0]; }
void ds_set_mode(DSInstance *d, int mode) { d->S[0] = (double)mode; }
double ds_time(const DSInstance *d) { return d->S[1]; }

/* ------------------------------------------------------------------ resources */
static uint64_t fnv1a(const unsigned char *p, size_t n) {
    uint64_t h = 1469598103934665603ull;
    size_t i;
    for (i = 0; i < n; i++) { h ^= p[i]; h *= 1099511628211ull; }
    return h;
}

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* file:// URI or path -> path of drillstring.bin (malloc'ed) */
static char *resource_file(const char *loc) {
    const char *p = loc;
    size_t n, i, k = 0;
    char *out;
    if (!loc) return NULL;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (strncmp(p, "localhost/", 10) == 0) p += 9;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    n = strlen(p);
    out = (char *)malloc(n + 32);
    if (!out) return NULL;
    for (i = 0; i < n; i++) {
        if (p[i] == '%' && i + 2 < n + 0 && hexval(p[i + 1]) >= 0 && hexval(p[i + 2]) >= 0) {
            out[k++] = (char)(hexval(p[i + 1]) * 16 + hexval(p[i + 2]));
            i += 2;
        } else {
            out[k++] = p[i];
        }
    }
    while (k > 0 && out[k - 1] == '/') k--;
    memcpy(out + k, "/drillstring.bin", 17);
    return out;
}

static int lu_factor(double *A, int *piv, int n);
static void lu_solve(const double *A, const int *piv, int n, double *b);

static int load_model(DSInstance *d, const char *loc) {
    DSModel *M = &d->M;
    char *path = resource_file(loc);
    FILE *fp;
    long fsize;
    unsigned char *buf = NULL;
    uint32_t version, n_int;
    uint64_t n_dbl, stored, expect;
    size_t pos, need;
    int n, nc, nout, i;
    double *p;
    if (!path) { ds_log(d, DS_ERROR, "logStatusError", "no resource location given"); return DS_ERROR; }
    fp = fopen(path, "rb");
    if (!fp) {
        ds_log(d, DS_ERROR, "logStatusError", "cannot open resource file %s", path);
        free(path);
        return DS_ERROR;
    }
    fseek(fp, 0, SEEK_END);
    fsize = ftell(fp);
    fseek(fp, 0, SEEK_SET);
    if (fsize < 8 + 4 + 4 + 8 + 8) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s truncated (%ld bytes)", path, fsize);
        fclose(fp); free(path); return DS_ERROR;
    }
    buf = (unsigned char *)malloc((size_t)fsize);
    if (!buf || fread(buf, 1, (size_t)fsize, fp) != (size_t)fsize) {
        ds_log(d, DS_ERROR, "logStatusError", "cannot read resource file %s", path);
        fclose(fp); free(buf); free(path); return DS_ERROR;
    }
    fclose(fp);
    if (memcmp(buf, DS_MAGIC, 8) != 0) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: bad magic (not a drillstring FMU data file)", path);
        free(buf); free(path); return DS_ERROR;
    }
    memcpy(&version, buf + 8, 4);
    memcpy(&n_int, buf + 12, 4);
    memcpy(&n_dbl, buf + 16, 8);
    if (version != DS_FORMAT_VERSION) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: format version %u, expected %u", path,
               (unsigned)version, DS_FORMAT_VERSION);
        free(buf); free(path); return DS_ERROR;
    }
    if (n_int < DS_N_INT_FIXED || n_int > 100000000u || n_dbl > 1000000000ull) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: corrupt header", path);
        free(buf); free(path); return DS_ERROR;
    }
    need = 24 + 4 * (size_t)n_int + 8 * (size_t)n_dbl + 8;
    if ((size_t)fsize != need) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: size %ld bytes, header announces %lu (truncated or corrupt)",
               path, fsize, (unsigned long)need);
        free(buf); free(path); return DS_ERROR;
    }
    memcpy(&stored, buf + need - 8, 8);
    if (fnv1a(buf, need - 8) != stored) {
        ds_log(d, DS_ERROR, "logStatusError", "resource file %s: checksum mismatch (corrupt)", path);
        free(buf); free(path); return DS_ERROR;
    }
    M->iblob = (int *)malloc(sizeof(int) * n_int);
    M->blob = (double *)malloc(sizeof(double) * (size_t)(n_dbl ? n_dbl : 1));
    if (!M->iblob || !M->blob) { free(buf); free(path); return DS_FATAL; }
    pos = 24;
    for (i = 0; i < (int)n_int; i++) { int32_t v; memcpy(&v, buf + pos, 4); M->iblob[i] = v; pos += 4; }
    memcpy(M->blob, buf + pos, 8 * (size_t)n_dbl);
    free(buf);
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
    for (i = 0; i < nout; i++)
        if (M->out_idx[i] < 0 || M->out_idx[i] >= nc) {
            ds_log(d, DS_ERROR, "logStatusError", "resources: output node index %d out of range", M->out_idx[i]);
            return DS_ERROR;
        }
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
    for (i = 0; i < (int)n_dbl; i++)
        if (!isfinite(M->blob[i])) {
            ds_log(d, DS_ERROR, "logStatusError", "resources: non-finite value at double %d", i);
            return DS_ERROR;
        }
    if (!(M->q_ref > 0.0) || !(M->R_b > 0.0)) {
        ds_log(d, DS_ERROR, "logStatusError", "resources: q_ref and R_b must be > 0");
        return DS_ERROR;
    }
    M->m_lu = (double *)malloc(sizeof(double) * n * n);
    M->m_piv = (int *)malloc(sizeof(int) * n);
    if (!M->m_lu || !M->m_piv) return DS_FATAL;
    memcpy(M->m_lu, M->m, sizeof(double) * n * n);
    if (lu_factor(M->m_lu, M->m_piv, n) != 0) {
        ds_log(d, DS_ERROR, "logStatusError", "resources: reduced mass matrix is singular");
        return DS_ERROR;
    }
    return DS_OK;
}

/* ------------------------------------------------------------------ dense LU */
static int lu_factor(double *A, int *piv, int n) {
    int i, j, k, p;
    for (k = 0; k < n; k++) {
        double amax = 0.0;
        p = k;
        for (i = k; i < n; i++) if (fabs(A[i * n + k]) > amax) { amax = fabs(A[i * n + k]); p = i; }
        piv[k] = p;
        if (amax == 0.0 || !isfinite(amax)) return 1;
        if (p != k) for (j = 0; j < n; j++) { double t = A[k * n + j]; A[k * n + j] = A[p * n + j]; A[p * n + j] = t; }
        for (i = k + 1; i < n; i++) {
            double l = A[i * n + k] / A[k * n + k];
            double *ri = A + i * n, *rk = A + k * n;
            ri[k] = l;
            for (j = k + 1; j < n; j++) ri[j] -= l * rk[j];
        }
    }
    return 0;
}

static void lu_solve(const double *A, const int *piv, int n, double *b) {
    int i, j;
    for (i = 0; i < n; i++) { int p = piv[i]; if (p != i) { double t = b[i]; b[i] = b[p]; b[p] = t; } }
    for (i = 1; i < n; i++) { double s = b[i]; const double *r = A + i * n; for (j = 0; j < i; j++) s -= r[j] * b[j]; b[i] = s; }
    for (i = n - 1; i >= 0; i--) { double s = b[i]; const double *r = A + i * n; for (j = i + 1; j < n; j++) s -= r[j] * b[j]; b[i] = s / r[i]; }
}

/* y = A x (A rows x cols) */
static void matvec(const double *A, const double *x, double *y, int rows, int cols) {
    int i, j;
    for (i = 0; i < rows; i++) { const double *r = A + (size_t)i * cols; double s = 0.0; for (j = 0; j < cols; j++) s += r[j] * x[j]; y[i] = s; }
}
/* y += A^T x */
static void matvec_t_add(const double *A, const double *x, double *y, int rows, int cols) {
    int i, j;
    for (i = 0; i < rows; i++) { const double *r = A + (size_t)i * cols; double xi = x[i]; if (xi == 0.0) continue; for (j = 0; j < cols; j++) y[j] += r[j] * xi; }
}

/* ------------------------------------------------------------------ laws */
#define VAL(d, vr) ((d)->S[(d)->o_val + (vr) - 1])

/* eq. 4: regularised Coulomb law, mu(0) = 0, peak mu_s, limit mu_d */
static double mu_law(double vg, double mu_s, double mu_d, double v_r) {
    double xi, a, den;
    if (mu_s <= 0.0 || v_r <= 0.0) return 0.0;
    if (mu_d > mu_s) mu_d = mu_s;
    xi = sqrt(1.0 - mu_d / mu_s);
    if (mu_d <= 0.0) return 0.0;
    a = (1.0 - xi) / (2.0 * v_r * mu_d);
    den = 1.0 + a * fabs(vg);
    return vg / (2.0 * v_r) * ((1.0 - xi) / den + (1.0 + xi) / (den * den));
}

static double reg_step(double c, double lam, double G) { return 0.5 * c * ((2.0 / PI) * atan(PI * lam * G) + 1.0); }

/* wall contact at candidate j: local forces (Fx, Fy, Tz) in the nodal frame; N normal force, G gap */
static void contact_local(const DSInstance *d, int j, double u, double v, double ud, double vd, double thd,
                          double Om, double out[3], double *N_out, double *G_out) {
    const DSModel *M = &d->M;
    double r = sqrt(u * u + v * v), G, Gd, N, vg, mu, nx, ny;
    double msc = VAL(d, VR_MU_SCALE), csc = VAL(d, VR_CONTACT_DAMPING_SCALE);
    if (r < 1e-15) r = 1e-15;
    nx = u / r; ny = v / r;
    G = r - M->j0[j];
    Gd = (u * ud + v * vd) / r;
    N = reg_step(M->kc[j], M->lk[j], G) * G + reg_step(csc * M->cc[j], M->lc[j], G) * Gd;
    vg = (u * vd - v * ud) / r + (Om + thd) * M->Re[j];
    mu = mu_law(vg, msc * M->mus[j], msc * M->mud[j], M->vr[j]);
    /* F = -N n - mu N t, t = (-ny, nx); T = -mu N Re */
    out[0] = -N * nx + mu * N * ny;
    out[1] = -N * ny - mu * N * nx;
    out[2] = -mu * N * M->Re[j];
    if (N_out) *N_out = N;
    if (G_out) *G_out = G;
}

static double softplus_ramp(double x, double eps) { return 0.5 * (x + sqrt(x * x + eps * eps)); }
static double smooth_heav(double x, double eps) { return 0.5 * (1.0 + x / sqrt(x * x + eps * eps)); }
#define BIT_EPS 1e-7

/* bit-rock: w, wd axial displacement/velocity of the bit (total, nodal frame), omega_bit.
   Returns WOB (>= 0) and TOB (resisting, sign of omega_bit). */
static void bit_local(const DSInstance *d, double w, double wd, double om_bit, double *WOB, double *TOB) {
    const DSModel *M = &d->M;
    double k = VAL(d, VR_K_BIT), c = VAL(d, VR_CONTACT_DAMPING_SCALE) * VAL(d, VR_C_BIT);
    double wob_set = VAL(d, VR_WOB_SET), Rb = M->R_b;
    double w_rock, pen, F, T;
    if (k <= 0.0) { *WOB = 0.0; *TOB = 0.0; return; }
    w_rock = M->bit_s[2] - M->WOB_s / k - (wob_set - M->WOB_s) * (M->c_ax + 1.0 / k);
    pen = w - w_rock;
    F = k * softplus_ramp(pen, BIT_EPS) + c * wd * smooth_heav(pen, BIT_EPS);
    if (F < 0.0) F = 0.0;
    if ((int)VAL(d, VR_BIT_LAW) == 1) {
        double eps = VAL(d, VR_CUT_EPS), zeta = VAL(d, VR_CUT_ZETA), mg = VAL(d, VR_CUT_MU_GAMMA);
        double rop = VAL(d, VR_ROP), wr = VAL(d, VR_OMEGA_REG), dmax, deff, Wc, Tc, Tf;
        if (eps <= 0.0 || zeta <= 0.0 || wr <= 0.0) { T = 0.0; }
        else {
            dmax = F / (Rb * zeta * eps);
            deff = (2.0 * PI * rop * dmax) / (fabs(om_bit) * dmax + 2.0 * PI * rop + 1e-300);
            Wc = Rb * zeta * eps * deff;
            Tc = 0.5 * Rb * Rb * eps * deff;
            Tf = 0.5 * Rb * mg * (F - Wc);
            T = (Tc + Tf) * om_bit / sqrt(om_bit * om_bit + wr * wr);
        }
    } else {
        T = F * Rb * mu_law(om_bit * Rb, VAL(d, VR_MU_BS), VAL(d, VR_MU_BD), VAL(d, VR_V_RB));
    }
    *WOB = F;
    *TOB = T;
}

/* ------------------------------------------------------------------ forces */
/* f = f_bias + sum_j P_j^T F_j + P_bit^T F_bit at (q, qd, Om). With jac: Jq, Jv (n x n) and JO (n),
   the derivatives of f. Also fills aux: [WOB, TOB, N_max, n_contacts]. */
static void forces(DSInstance *d, const double *q, const double *qd, double Om, double *f, int jac) {
    DSModel *M = &d->M;
    int n = M->n, nc = M->nc, j, k, a, b;
    double *y = d->y, *yd = d->yd, *F = d->F, Nmax = 0.0, ncont = 0.0;
    double bq[4], bv[4], WOB, TOB, Fb[4];
    memcpy(f, M->f_bias, sizeof(double) * n);
    if (nc > 0) {
        matvec(M->P_c, q, y, 3 * nc, n);
        matvec(M->P_c, qd, yd, 3 * nc, n);
        for (j = 0; j < nc; j++) {
            double N, G, u = M->c_s[3 * j] + y[3 * j], v = M->c_s[3 * j + 1] + y[3 * j + 1];
            contact_local(d, j, u, v, yd[3 * j], yd[3 * j + 1], yd[3 * j + 2], Om, F + 3 * j, &N, &G);
            if (N > Nmax) Nmax = N;
            if (G > 0.0) ncont += 1.0;
        }
        matvec_t_add(M->P_c, F, f, 3 * nc, n);
    }
    matvec(M->P_bit, q, bq, 4, n);
    matvec(M->P_bit, qd, bv, 4, n);
    bit_local(d, M->bit_s[2] + bq[2], bv[2], Om + bv[3], &WOB, &TOB);
    Fb[0] = 0.0; Fb[1] = 0.0; Fb[2] = -WOB; Fb[3] = -TOB;
    matvec_t_add(M->P_bit, Fb, f, 4, n);
    d->S[d->o_aux + 0] = WOB; d->S[d->o_aux + 1] = TOB; d->S[d->o_aux + 2] = Nmax; d->S[d->o_aux + 3] = ncont;
    if (!jac) return;
    /* Jacobians: local finite differences, projected: J = sum P_j^T D_j P_j */
    memset(d->Jq, 0, sizeof(double) * n * n);
    memset(d->Jv, 0, sizeof(double) * n * n);
    memset(d->JO, 0, sizeof(double) * n);
    for (j = 0; j < nc; j++) {
        double x[6], F0[3], F1[3], Dq[9], Dv[9], DO[3], hs[6];
        double u = M->c_s[3 * j] + y[3 * j], v = M->c_s[3 * j + 1] + y[3 * j + 1];
        double G = sqrt(u * u + v * v) - M->j0[j];
        const double *Pj = M->P_c + (size_t)3 * j * n;
        double *Bq = d->B, *Bv = d->B + 3 * n;
        if (reg_step(1.0, M->lk[j], G) < 1e-10 && reg_step(1.0, M->lc[j], G) < 1e-10) continue;
        x[0] = u; x[1] = v; x[2] = yd[3 * j]; x[3] = yd[3 * j + 1]; x[4] = yd[3 * j + 2]; x[5] = Om;
        hs[0] = hs[1] = 1e-9 * (1.0 + 1e3 * M->j0[j]);
        hs[2] = hs[3] = 1e-4 * (M->vr[j] > 0 ? M->vr[j] : 1e-3);
        hs[4] = hs[5] = hs[2] / (M->Re[j] > 0 ? M->Re[j] : 1.0);
        contact_local(d, j, x[0], x[1], x[2], x[3], x[4], x[5], F0, NULL, NULL);
        for (k = 0; k < 6; k++) {
            double xs[6];
            memcpy(xs, x, sizeof xs);
            xs[k] += hs[k];
            contact_local(d, j, xs[0], xs[1], xs[2], xs[3], xs[4], xs[5], F1, NULL, NULL);
            for (a = 0; a < 3; a++) {
                double der = (F1[a] - F0[a]) / hs[k];
                if (k < 2) Dq[a * 3 + k] = der;
                else if (k < 5) Dv[a * 3 + (k - 2)] = der;
                else DO[a] = der;
            }
        }
        for (a = 0; a < 3; a++) Dq[a * 3 + 2] = 0.0;
        /* B = D P_j (3 x n), J += P_j^T B */
        for (a = 0; a < 3; a++)
            for (k = 0; k < n; k++) {
                Bq[a * n + k] = Dq[a * 3] * Pj[k] + Dq[a * 3 + 1] * Pj[n + k];
                Bv[a * n + k] = Dv[a * 3] * Pj[k] + Dv[a * 3 + 1] * Pj[n + k] + Dv[a * 3 + 2] * Pj[2 * n + k];
            }
        for (a = 0; a < 3; a++) {
            const double *pa = Pj + a * n;
            for (k = 0; k < n; k++) {
                double pk = pa[k];
                double *jq = d->Jq + k * n, *jv = d->Jv + k * n;
                const double *bq_ = Bq + a * n, *bv_ = Bv + a * n;
                if (pk == 0.0) continue;
                for (b = 0; b < n; b++) { jq[b] += pk * bq_[b]; jv[b] += pk * bv_[b]; }
                d->JO[k] += pk * DO[a];
            }
        }
    }
    {   /* bit: variables (w, wd, thd, Om) -> (F_w, T) */
        double xb[4], hb[4], W0, T0, W1, T1, Dw[2][4];
        const double *Pw = M->P_bit + 2 * n, *Pt = M->P_bit + 3 * n;
        xb[0] = M->bit_s[2] + bq[2]; xb[1] = bv[2]; xb[2] = bv[3]; xb[3] = Om;
        hb[0] = 1e-9; hb[1] = 1e-6; hb[2] = hb[3] = 1e-6;
        bit_local(d, xb[0], xb[1], xb[3] + xb[2], &W0, &T0);
        for (k = 0; k < 4; k++) {
            double xs[4];
            memcpy(xs, xb, sizeof xs);
            xs[k] += hb[k];
            bit_local(d, xs[0], xs[1], xs[3] + xs[2], &W1, &T1);
            Dw[0][k] = -(W1 - W0) / hb[k];
            Dw[1][k] = -(T1 - T0) / hb[k];
        }
        for (k = 0; k < n; k++) {
            for (b = 0; b < n; b++) {
                d->Jq[k * n + b] += Pw[k] * Dw[0][0] * Pw[b] + Pt[k] * Dw[1][0] * Pw[b];
                d->Jv[k * n + b] += Pw[k] * (Dw[0][1] * Pw[b] + Dw[0][2] * Pt[b]) + Pt[k] * (Dw[1][1] * Pw[b] + Dw[1][2] * Pt[b]);
            }
            d->JO[k] += Pw[k] * Dw[0][3] + Pt[k] * Dw[1][3];
        }
    }
}

/* top-drive equation dOmega/dt = phi(q, Om) */
static double td_torque(const DSInstance *d, const double *q) {
    const DSModel *M = &d->M;
    int i; double s = M->T_s;
    for (i = 0; i < M->n; i++) s += M->T_row[i] * q[i];
    return s;
}
static double phi(const DSInstance *d, const double *q, double Om) {
    if ((int)VAL(d, VR_DRIVE_MODE) == 1) return (VAL(d, VR_TORQUE_MOTOR) - td_torque(d, q)) / VAL(d, VR_J_TD);
    return (VAL(d, VR_OMEGA_TD_SET) - Om) / VAL(d, VR_TAU_TD);
}

/* linear part: out = c(Om) qd + k(Om) q */
static void linear_part(const DSInstance *d, const double *q, const double *qd, double Om, double *out) {
    const DSModel *M = &d->M;
    int n = M->n, i, j;
    double sd = VAL(d, VR_DAMPING_SCALE), O2 = Om * Om;
    for (i = 0; i < n; i++) {
        const double *c = M->c0 + i * n, *g = M->g + i * n, *k2 = M->k2 + i * n, *k0 = M->k0 + i * n;
        double s = 0.0;
        for (j = 0; j < n; j++) s += (sd * c[j] + Om * g[j]) * qd[j] + O2 * k2[j] * q[j];
        if (M->k0_diagonal) s += k0[i] * q[i];
        else for (j = 0; j < n; j++) s += k0[j] * q[j];
        out[i] = s;
    }
}

/* consistent acceleration and dOmega/dt at the current state */
static void consistent_accel(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, i;
    double *q = d->S + d->o_q, *v = d->S + d->o_v, *a = d->S + d->o_a, Om = d->S[d->o_om], omd;
    forces(d, q, v, Om, d->f, 0);
    linear_part(d, q, v, Om, d->tmp);
    omd = phi(d, q, Om);
    for (i = 0; i < n; i++) a[i] = d->f[i] - d->tmp[i] - M->r_theta[i] * omd;
    if (!M->m_identity) lu_solve(M->m_lu, M->m_piv, n, a);
    d->S[d->o_omd] = omd;
}

/* ------------------------------------------------------------------ integrator */
/* unknown x = [a1 (n), omd1]; from it q1, v1, Om1 */
static void predict(const DSInstance *d, double h, const double *x, double *q1, double *v1, double *Om1) {
    const DSModel *M = &d->M;
    int n = M->n, i;
    const double *q0 = d->S + d->o_q, *v0 = d->S + d->o_v, *a0 = d->S + d->o_a;
    for (i = 0; i < n; i++) {
        q1[i] = q0[i] + h * v0[i] + 0.25 * h * h * (a0[i] + x[i]);
        v1[i] = v0[i] + 0.5 * h * (a0[i] + x[i]);
    }
    *Om1 = d->S[d->o_om] + 0.5 * h * (d->S[d->o_omd] + x[n]);
}

static void residual(DSInstance *d, const double *x, const double *q1, const double *v1, double Om1, double *R, int jac) {
    DSModel *M = &d->M;
    int n = M->n, i;
    forces(d, q1, v1, Om1, d->f, jac);
    linear_part(d, q1, v1, Om1, d->tmp);
    if (M->m_identity) for (i = 0; i < n; i++) R[i] = x[i];
    else matvec(M->m, x, R, n, n);
    for (i = 0; i < n; i++) R[i] += d->tmp[i] + M->r_theta[i] * x[n] - d->f[i];
    R[n] = x[n] - phi(d, q1, Om1);
}

static int build_lu(DSInstance *d, double h, const double *q1, const double *v1, double Om1) {
    DSModel *M = &d->M;
    int n = M->n, N1 = n + 1, i, j;
    double *A = d->S + d->o_lu, sd = VAL(d, VR_DAMPING_SCALE), h2 = 0.5 * h, h4 = 0.25 * h * h;
    double O2 = Om1 * Om1;
    for (i = 0; i < n; i++) {
        double gv = 0.0, kq = 0.0;
        for (j = 0; j < n; j++) {
            double mij = M->m_identity ? (i == j ? 1.0 : 0.0) : M->m[i * n + j];
            double kij = M->k0_diagonal ? (i == j ? M->k0[i * n + i] : 0.0) : M->k0[i * n + j];
            A[i * N1 + j] = mij + h2 * (sd * M->c0[i * n + j] + Om1 * M->g[i * n + j] - d->Jv[i * n + j])
                          + h4 * (kij + O2 * M->k2[i * n + j] - d->Jq[i * n + j]);
            gv += M->g[i * n + j] * v1[j];
            kq += M->k2[i * n + j] * q1[j];
        }
        A[i * N1 + n] = M->r_theta[i] + h2 * (gv + 2.0 * Om1 * kq - d->JO[i]);
    }
    if ((int)VAL(d, VR_DRIVE_MODE) == 1) {
        double J = VAL(d, VR_J_TD);
        for (j = 0; j < n; j++) A[n * N1 + j] = h4 * M->T_row[j] / J;
        A[n * N1 + n] = 1.0;
    } else {
        for (j = 0; j < n; j++) A[n * N1 + j] = 0.0;
        A[n * N1 + n] = 1.0 + h2 / VAL(d, VR_TAU_TD);
    }
    if (lu_factor(A, d->piv, N1) != 0) return 1;
    for (i = 0; i < N1; i++) d->S[d->o_piv + i] = (double)d->piv[i];
    d->S[d->o_jvalid] = 1.0;
    d->S[d->o_jh] = h;
    return 0;
}

#define KAPPA 0.01
#define MAXIT 8

static double wq(const DSInstance *d, double qi) { return VAL(d, VR_RTOL) * (fabs(qi) + d->M.q_ref); }
static double wO(const DSInstance *d, double Om) { return VAL(d, VR_RTOL) * (fabs(Om) + 1.0); }

/* one trapezoidal step of size h. 0: accepted (state advanced); 1: error too large (*err);
   2: Newton failed with a fresh Jacobian */
static int try_step(DSInstance *d, double h, double *err) {
    DSModel *M = &d->M;
    int n = M->n, N1 = n + 1, i, it, attempt, converged = 0;
    double *x = d->x, *dx = d->dx, *R = d->R, *q1 = d->q1, *v1 = d->v1, Om1 = 0.0;
    const double *a0 = d->S + d->o_a;
    double omd0 = d->S[d->o_omd], e, s;
    for (attempt = 0; attempt < 2 && !converged; attempt++) {
        int fresh = 0;
        memcpy(x, a0, sizeof(double) * n);
        x[n] = omd0;
        if (d->S[d->o_jvalid] == 0.0 || d->S[d->o_jh] != h || attempt == 1) {
            predict(d, h, x, q1, v1, &Om1);
            forces(d, q1, v1, Om1, d->f, 1);
            d->S[d->o_aux + 4] += 1.0;
            if (build_lu(d, h, q1, v1, Om1) != 0) { d->S[d->o_jvalid] = 0.0; return 2; }
            fresh = 1;
        }
        {
            double prev = 0.0;
            for (it = 0; it < MAXIT; it++) {
                double nrm = 0.0;
                predict(d, h, x, q1, v1, &Om1);
                residual(d, x, q1, v1, Om1, R, 0);
                d->S[d->o_aux + 5] += 1.0;
                for (i = 0; i < N1; i++) dx[i] = -R[i];
                lu_solve(d->S + d->o_lu, d->piv, N1, dx);
                for (i = 0; i < N1; i++) x[i] += dx[i];
                for (i = 0; i < n; i++) { double t = 0.25 * h * h * dx[i] / wq(d, q1[i]); nrm += t * t; }
                { double t = 0.5 * h * dx[n] / wO(d, Om1); nrm += t * t; }
                nrm = sqrt(nrm / N1);
                if (!isfinite(nrm)) break;
                if (nrm < KAPPA) { converged = 1; break; }
                if (it > 0 && nrm > 0.9 * prev) break;
                prev = nrm;
            }
        }
        if (!converged && fresh) return 2;
    }
    if (!converged) return 2;
    predict(d, h, x, q1, v1, &Om1);
    s = 0.0;
    for (i = 0; i < n; i++) { e = h * h / 12.0 * (x[i] - a0[i]) / wq(d, q1[i]); s += e * e; }
    e = h / 12.0 * (x[n] - omd0) / wO(d, Om1); s += e * e;
    *err = sqrt(s / N1);
    if (!isfinite(*err)) return 2;
    if (*err > 1.0) return 1;
    memcpy(d->S + d->o_q, q1, sizeof(double) * n);
    memcpy(d->S + d->o_v, v1, sizeof(double) * n);
    memcpy(d->S + d->o_a, x, sizeof(double) * n);
    d->S[d->o_om] = Om1;
    d->S[d->o_omd] = x[n];
    return 0;
}

/* ------------------------------------------------------------------ stick-slip index */
static double omega_bit(const DSInstance *d) {
    const DSModel *M = &d->M;
    int i; double s = d->S[d->o_om];
    const double *P = M->P_bit + 3 * M->n, *v = d->S + d->o_v;
    for (i = 0; i < M->n; i++) s += P[i] * v[i];
    return s;
}

/* ssi block: [last_t, last_w, have_last, then DS_NB x (id, min, max, integral, duration)] */
static void ssi_sample(DSInstance *d, double t) {
    double *b = d->S + d->o_ssi, w = omega_bit(d), bw = VAL(d, VR_SSI_WINDOW) / DS_NB;
    double id = floor((t - d->S[2]) / bw + 1e-9);
    double *slot = b + 3 + 5 * ((long)fmod(id, (double)DS_NB));
    if (slot[0] != id) { slot[0] = id; slot[1] = w; slot[2] = w; slot[3] = 0.0; slot[4] = 0.0; }
    if (w < slot[1]) slot[1] = w;
    if (w > slot[2]) slot[2] = w;
    if (b[2] != 0.0) { double dt = t - b[0]; slot[3] += 0.5 * (w + b[1]) * dt; slot[4] += dt; }
    b[0] = t; b[1] = w; b[2] = 1.0;
}

static double ssi_value(const DSInstance *d) {
    const double *b = d->S + d->o_ssi;
    double bw = VAL(d, VR_SSI_WINDOW) / DS_NB, cur = floor((d->S[1] - d->S[2]) / bw + 1e-9);
    double wmin = 1e300, wmax = -1e300, I = 0.0, T = 0.0, mean;
    int k, any = 0;
    for (k = 0; k < DS_NB; k++) {
        const double *s = b + 3 + 5 * k;
        if (s[0] < 0.0 || s[0] <= cur - DS_NB) continue;
        any = 1;
        if (s[1] < wmin) wmin = s[1];
        if (s[2] > wmax) wmax = s[2];
        I += s[3]; T += s[4];
    }
    if (!any) return 0.0;
    mean = T > 0.0 ? I / T : 0.5 * (wmin + wmax);
    if (fabs(mean) < 1e-9) return 0.0;
    return (wmax - wmin) / (2.0 * fabs(mean));
}

/* ------------------------------------------------------------------ outputs */
static double contact_potential(double kc, double lk, double G) {
    double a = PI * lk;
    return 0.5 * kc * (0.5 * G * G + ((G * G + 1.0 / (a * a)) * atan(a * G) - G / a) / PI);
}

static void update_outputs(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, i, j, k;
    double *q = d->S + d->o_q, *v = d->S + d->o_v, Om = d->S[d->o_om];
    double bq[4], E = 0.0, hook = M->H_s, pen, kb = VAL(d, VR_K_BIT);
    forces(d, q, v, Om, d->f, 0);
    matvec(M->P_bit, q, bq, 4, n);
    VAL(d, VR_OMEGA_BIT) = omega_bit(d);
    VAL(d, VR_OMEGA_SURFACE) = Om;
    VAL(d, VR_TORQUE_SURFACE) = td_torque(d, q);
    VAL(d, VR_TOB) = d->S[d->o_aux + 1];
    VAL(d, VR_WOB) = d->S[d->o_aux + 0];
    for (i = 0; i < n; i++) hook += M->H_row[i] * q[i];
    VAL(d, VR_HOOK_LOAD) = hook;
    {
        double u = M->bit_s[0] + bq[0], w = M->bit_s[1] + bq[1];
        VAL(d, VR_BIT_LATERAL) = sqrt(u * u + w * w);
    }
    VAL(d, VR_BIT_AXIAL) = bq[2];
    VAL(d, VR_CONTACT_FORCE_MAX) = d->S[d->o_aux + 2] > 0.0 ? d->S[d->o_aux + 2] : 0.0;
    VAL(d, VR_N_CONTACTS) = d->S[d->o_aux + 3];
    VAL(d, VR_SSI) = ssi_value(d);
    /* energy in the frame turning at Omega */
    for (i = 0; i < n; i++) {
        double mv = 0.0, kq = 0.0;
        for (j = 0; j < n; j++) {
            mv += (M->m_identity ? (i == j ? v[j] : 0.0) : M->m[i * n + j] * v[j]);
            kq += Om * Om * M->k2[i * n + j] * q[j];
        }
        if (M->k0_diagonal) kq += M->k0[i * n + i] * q[i];
        else for (j = 0; j < n; j++) kq += M->k0[i * n + j] * q[j];
        E += 0.5 * v[i] * mv + 0.5 * q[i] * kq - M->f_bias[i] * q[i];
    }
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
    VAL(d, VR_SUBSTEPS) = d->S[d->o_nsteps];
    for (k = 0; k < M->nout; k++) {
        int jj = M->out_idx[k];
        double u = M->c_s[3 * jj] + d->y[3 * jj], w = M->c_s[3 * jj + 1] + d->y[3 * jj + 1], out3[3], N, G;
        contact_local(d, jj, u, w, d->yd[3 * jj], d->yd[3 * jj + 1], d->yd[3 * jj + 2], Om, out3, &N, &G);
        d->S[d->o_dyn + k] = sqrt(u * u + w * w);
        d->S[d->o_dyn + M->nout + k] = N > 0.0 ? N : 0.0;
    }
}

/* ------------------------------------------------------------------ parameters */
static int check_params(DSInstance *d) {
    struct { unsigned vr; const char *name; double lo; int strict; } lim[] = {
        {VR_TAU_TD, "tau_td", 0.0, 1}, {VR_J_TD, "J_td", 0.0, 1}, {VR_MU_SCALE, "mu_scale", 0.0, 0},
        {VR_DAMPING_SCALE, "damping_scale", 0.0, 0}, {VR_CONTACT_DAMPING_SCALE, "contact_damping_scale", 0.0, 0},
        {VR_MU_BS, "mu_bs", 0.0, 0}, {VR_MU_BD, "mu_bd", 0.0, 0}, {VR_V_RB, "v_rb", 0.0, 1},
        {VR_CUT_EPS, "cut_eps", 0.0, 0}, {VR_CUT_ZETA, "cut_zeta", 0.0, 1}, {VR_CUT_MU_GAMMA, "cut_mu_gamma", 0.0, 0},
        {VR_ROP, "rop", 0.0, 0}, {VR_OMEGA_REG, "omega_reg", 0.0, 1}, {VR_K_BIT, "k_bit", 0.0, 0},
        {VR_C_BIT, "c_bit", 0.0, 0}, {VR_RTOL, "rtol", 0.0, 1}, {VR_H_MAX, "h_max", 0.0, 1},
        {VR_SSI_WINDOW, "ssi_window", 0.0, 1}};
    size_t i;
    for (i = 0; i < sizeof lim / sizeof lim[0]; i++) {
        double v = VAL(d, lim[i].vr);
        if (lim[i].strict ? !(v > lim[i].lo) : !(v >= lim[i].lo)) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: got %g; expected %s %g", lim[i].name, v,
                   lim[i].strict ? ">" : ">=", lim[i].lo);
            return DS_ERROR;
        }
    }
    if (!(VAL(d, VR_RTOL) < 1.0)) { ds_log(d, DS_ERROR, "logStatusError", "rtol: got %g; expected < 1", VAL(d, VR_RTOL)); return DS_ERROR; }
    if (VAL(d, VR_MU_BD) > VAL(d, VR_MU_BS)) { ds_log(d, DS_ERROR, "logStatusError", "mu_bd: got %g; expected <= mu_bs = %g", VAL(d, VR_MU_BD), VAL(d, VR_MU_BS)); return DS_ERROR; }
    if (VAL(d, VR_DRIVE_MODE) != 0.0 && VAL(d, VR_DRIVE_MODE) != 1.0) { ds_log(d, DS_ERROR, "logStatusError", "drive_mode: got %g; expected 0 or 1", VAL(d, VR_DRIVE_MODE)); return DS_ERROR; }
    if (VAL(d, VR_BIT_LAW) != 0.0 && VAL(d, VR_BIT_LAW) != 1.0) { ds_log(d, DS_ERROR, "logStatusError", "bit_law: got %g; expected 0 or 1", VAL(d, VR_BIT_LAW)); return DS_ERROR; }
    if (VAL(d, VR_KICK_MODE) < 0.0 || VAL(d, VR_KICK_MODE) > d->M.n) { ds_log(d, DS_ERROR, "logStatusError", "kick_mode: got %g; expected 0..%d", VAL(d, VR_KICK_MODE), d->M.n); return DS_ERROR; }
    return DS_OK;
}

/* ------------------------------------------------------------------ variables */
int ds_is_valid_vr(const DSInstance *d, unsigned vr, int want_integer) {
    if (vr >= 1 && vr <= VR_N_FIXED) return DS_IS_INT[vr - 1] == (want_integer ? 1 : 0);
    if (want_integer) return 0;
    return vr >= VR_DYN_BASE && vr < (unsigned)(VR_DYN_BASE + 2 * d->M.nout + 2 * d->M.n);
}

int ds_set(DSInstance *d, unsigned vr, double value) {
    int mode = ds_mode(d);
    if (vr < 1 || vr > VR_N_FIXED) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: not an input or parameter; cannot be set", vr);
        return DS_ERROR;
    }
    if (DS_CAUSALITY[vr - 1] == 1) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u is an output; cannot be set", vr);
        return DS_ERROR;
    }
    if (!isfinite(value)) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: got %g; expected a finite number", vr, value);
        return DS_ERROR;
    }
    if (DS_VARIABILITY[vr - 1] == 2 && mode != DS_MODE_INSTANTIATED && mode != DS_MODE_INIT) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u is a fixed parameter; set it before initialization ends", vr);
        return DS_ERROR;
    }
    if (DS_IS_INT[vr - 1] && value != floor(value)) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: got %g; expected an integer", vr, value);
        return DS_ERROR;
    }
    VAL(d, vr) = value;
    return DS_OK;
}

int ds_get(DSInstance *d, unsigned vr, double *value) {
    int n = d->M.n, no = d->M.nout;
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
    int n = d->M.n, N1 = n + 1;
    size_t o = 3;
    d->o_val = o; o += VR_N_FIXED;
    d->o_q = o; o += n; d->o_v = o; o += n; d->o_a = o; o += n;
    d->o_om = o++; d->o_omd = o++; d->o_h = o++; d->o_nsteps = o++; d->o_jvalid = o++; d->o_jh = o++;
    d->o_lu = o; o += (size_t)N1 * N1; d->o_piv = o; o += N1;
    d->o_ssi = o; o += 3 + 5 * DS_NB;
    d->o_dyn = o; o += 2 * d->M.nout;
    d->o_aux = o; o += 8; /* WOB, TOB, N_max, n_contacts, n_jac, n_newton, n_reject, n_fail */
    d->L = o;
}

void ds_reset(DSInstance *d) {
    int i;
    memset(d->S, 0, sizeof(double) * d->L);
    for (i = 0; i < VR_N_FIXED; i++) d->S[d->o_val + i] = DS_START[i];
    VAL(d, VR_OMEGA_TD_SET) = d->M.Omega0;
    VAL(d, VR_TORQUE_MOTOR) = d->M.T_s;
    VAL(d, VR_WOB_SET) = d->M.WOB_s;
    VAL(d, VR_K_BIT) = d->M.k_bit0;
    VAL(d, VR_C_BIT) = d->M.c_bit0;
    d->S[d->o_om] = d->M.Omega0;
    for (i = 0; i < DS_NB; i++) d->S[d->o_ssi + 3 + 5 * i] = -1.0;
    ds_set_mode(d, DS_MODE_INSTANTIATED);
}

void ds_setup(DSInstance *d, double start_time, int tolerance_defined, double tolerance) {
    d->S[1] = start_time;
    d->S[2] = start_time;
    if (tolerance_defined && tolerance > 0.0 && tolerance < 1.0) VAL(d, VR_RTOL) = tolerance;
}

/* Newton on the reduced equilibrium (k0 + Om^2 k2) q = f(q, 0, Om) at the initial speed */
static int equilibrium(DSInstance *d) {
    DSModel *M = &d->M;
    int n = M->n, i, j, it;
    double *q = d->S + d->o_q, *zero = d->v1, Om = d->S[d->o_om], *A = d->S + d->o_lu, r0 = -1.0;
    memset(zero, 0, sizeof(double) * n);
    for (it = 0; it < 60; it++) {
        double nr = 0.0, lam = 1.0, nrq = 0.0;
        forces(d, q, zero, Om, d->f, 1);
        linear_part(d, q, zero, Om, d->tmp);
        for (i = 0; i < n; i++) { d->R[i] = d->tmp[i] - d->f[i]; nr += d->R[i] * d->R[i]; }
        nr = sqrt(nr);
        if (r0 < 0.0) r0 = nr + 1e-300;
        for (i = 0; i < n; i++)
            for (j = 0; j < n; j++) {
                double kij = M->k0_diagonal ? (i == j ? M->k0[i * n + i] : 0.0) : M->k0[i * n + j];
                A[i * n + j] = kij + Om * Om * M->k2[i * n + j] - d->Jq[i * n + j];
            }
        if (lu_factor(A, d->piv, n) != 0) return 1;
        for (i = 0; i < n; i++) d->dx[i] = -d->R[i];
        lu_solve(A, d->piv, n, d->dx);
        /* backtracking on the residual norm */
        memcpy(d->x0, q, sizeof(double) * n);
        for (;;) {
            double nt = 0.0;
            for (i = 0; i < n; i++) q[i] = d->x0[i] + lam * d->dx[i];
            forces(d, q, zero, Om, d->f, 0);
            linear_part(d, q, zero, Om, d->tmp);
            for (i = 0; i < n; i++) { double t = d->tmp[i] - d->f[i]; nt += t * t; }
            nt = sqrt(nt);
            if (nt <= (1.0 - 1e-4 * lam) * nr || lam < 1e-4) break;
            lam *= 0.5;
        }
        for (i = 0; i < n; i++) { double t = lam * d->dx[i] / (fabs(q[i]) + M->q_ref); nrq += t * t; }
        if (sqrt(nrq / n) < 1e-10) return 0;
    }
    return 1;
}

int ds_exit_init(DSInstance *d) {
    int n = d->M.n, k;
    if (check_params(d) != DS_OK) return DS_ERROR;
    d->S[1] = d->S[2];
    memset(d->S + d->o_q, 0, sizeof(double) * 3 * n);
    d->S[d->o_om] = VAL(d, VR_OMEGA_TD_SET);
    if ((int)VAL(d, VR_INIT_EQUILIBRIUM) == 1 && equilibrium(d) != 0) {
        memset(d->S + d->o_q, 0, sizeof(double) * n);
        ds_log(d, DS_WARNING, "logStatusWarning", "initial equilibrium not found; starting from the quasi-static state q = 0");
    }
    k = (int)VAL(d, VR_KICK_MODE);
    if (k >= 1) d->S[d->o_v + k - 1] = VAL(d, VR_KICK_QD);
    d->S[d->o_jvalid] = 0.0;
    d->S[d->o_h] = 0.0;
    consistent_accel(d);
    ssi_sample(d, d->S[1]);
    update_outputs(d);
    return DS_OK;
}

int ds_do_step(DSInstance *d, double t, double H) {
    double rem = H, ht, hmax = VAL(d, VR_H_MAX), err = 0.0, elapsed = 0.0;
    long nsub = 0;
    if (!(H > 0.0) || !isfinite(H)) {
        ds_log(d, DS_ERROR, "logStatusError", "communicationStepSize: got %g; expected a finite number > 0", H);
        return DS_ERROR;
    }
    if (!isfinite(t) || fabs(t - d->S[1]) > 1e-9 * (1.0 + fabs(t))) {
        ds_log(d, DS_ERROR, "logStatusError", "currentCommunicationPoint: got %.17g; expected the FMU time %.17g", t, d->S[1]);
        return DS_ERROR;
    }
    if (check_params(d) != DS_OK) return DS_ERROR;
    consistent_accel(d);
    ht = d->S[d->o_h];
    if (!(ht > 0.0) || ht > hmax) ht = hmax;
    while (rem > 0.0) {
        double N = ceil(rem / ht * (1.0 - 1e-12)), h;
        int r;
        if (N < 1.0) N = 1.0;
        h = rem / N;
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
            d->S[d->o_aux + 6] += 1.0;
            double fac = 0.9 * pow(err, -1.0 / 3.0);
            ht = h * (fac > 0.2 ? fac : 0.2);
        } else {
            d->S[d->o_aux + 7] += 1.0;
            ht = 0.25 * h;
            d->S[d->o_jvalid] = 0.0;
        }
        if (ht < 1e-13 * (1.0 + fabs(t)) || ++nsub > 2000000) {
            ds_log(d, DS_ERROR, "logStatusError", "integrator failed at t = %.9g: step size %g too small (rtol %g)",
                   t + elapsed, ht, VAL(d, VR_RTOL));
            return DS_ERROR;
        }
    }
    d->S[d->o_h] = ht;
    d->S[1] = t + H;
    update_outputs(d);
    return DS_OK;
}

DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log, void *log_env,
                   int logging_on) {
    DSInstance *d = (DSInstance *)calloc(1, sizeof(DSInstance));
    int n, nc, N1;
    if (!d) return NULL;
    d->log = log; d->log_env = log_env; d->logging_on = logging_on;
    d->name = (char *)malloc(strlen(instance_name ? instance_name : "drillstring") + 1);
    if (!d->name) { free(d); return NULL; }
    strcpy(d->name, instance_name ? instance_name : "drillstring");
    if (load_model(d, resource_location) != DS_OK) { ds_free(d); return NULL; }
    n = d->M.n; nc = d->M.nc; N1 = n + 1;
    layout(d);
    d->S = (double *)calloc(d->L, sizeof(double));
    d->y = (double *)calloc(3 * nc + 1, sizeof(double));
    d->yd = (double *)calloc(3 * nc + 1, sizeof(double));
    d->F = (double *)calloc(3 * nc + 1, sizeof(double));
    d->f = (double *)calloc(N1, sizeof(double));
    d->R = (double *)calloc(N1, sizeof(double));
    d->x = (double *)calloc(N1, sizeof(double));
    d->x0 = (double *)calloc(N1, sizeof(double));
    d->dx = (double *)calloc(N1, sizeof(double));
    d->q1 = (double *)calloc(N1, sizeof(double));
    d->v1 = (double *)calloc(N1, sizeof(double));
    d->tmp = (double *)calloc(N1, sizeof(double));
    d->Jq = (double *)calloc((size_t)n * n, sizeof(double));
    d->Jv = (double *)calloc((size_t)n * n, sizeof(double));
    d->JO = (double *)calloc(N1, sizeof(double));
    d->B = (double *)calloc(6 * (size_t)n, sizeof(double));
    d->piv = (int *)calloc(N1, sizeof(int));
    if (!d->S || !d->y || !d->yd || !d->F || !d->f || !d->R || !d->x || !d->x0 || !d->dx || !d->q1 || !d->v1 ||
        !d->tmp || !d->Jq || !d->Jv || !d->JO || !d->B || !d->piv) {
        ds_log(d, DS_FATAL, "logStatusFatal", "out of memory");
        ds_free(d);
        return NULL;
    }
    ds_reset(d);
    return d;
}

void ds_free(DSInstance *d) {
    if (!d) return;
    if (d->S && getenv("DS_DEBUG"))
        fprintf(stderr, "ds: steps %.0f jacobians %.0f newton %.0f rejected %.0f failed %.0f\n", d->S[d->o_nsteps],
                d->S[d->o_aux + 4], d->S[d->o_aux + 5], d->S[d->o_aux + 6], d->S[d->o_aux + 7]);
    free(d->M.blob); free(d->M.iblob); free(d->M.m_lu); free(d->M.m_piv);
    free(d->S); free(d->y); free(d->yd); free(d->F); free(d->f); free(d->R); free(d->x); free(d->x0);
    free(d->dx); free(d->q1); free(d->v1); free(d->tmp); free(d->Jq); free(d->Jv); free(d->JO); free(d->B);
    free(d->piv); free(d->name);
    free(d);
}

/* ------------------------------------------------------------------ FMU state */
/* serialised: u32 magic, u32 n, u64 L, L doubles, u64 fnv1a */
typedef struct { uint32_t magic; uint32_t n; uint64_t L; double *S; } DSState;

size_t ds_state_size(const DSInstance *d) { return 16 + 8 * d->L + 8; }

void *ds_state_alloc_copy(const DSInstance *d) {
    DSState *s = (DSState *)malloc(sizeof(DSState));
    if (!s) return NULL;
    s->S = (double *)malloc(sizeof(double) * d->L);
    if (!s->S) { free(s); return NULL; }
    s->magic = DS_STATE_MAGIC; s->n = (uint32_t)d->M.n; s->L = d->L;
    memcpy(s->S, d->S, sizeof(double) * d->L);
    return s;
}

void ds_state_update(const DSInstance *d, void *state) {
    DSState *s = (DSState *)state;
    memcpy(s->S, d->S, sizeof(double) * d->L);
}

int ds_state_restore(DSInstance *d, const void *state) {
    const DSState *s = (const DSState *)state;
    int i;
    if (!s || s->magic != DS_STATE_MAGIC || s->L != d->L || s->n != (uint32_t)d->M.n) {
        ds_log(d, DS_ERROR, "logStatusError", "FMU state does not belong to this model");
        return DS_ERROR;
    }
    memcpy(d->S, s->S, sizeof(double) * d->L);
    for (i = 0; i <= d->M.n; i++) d->piv[i] = (int)d->S[d->o_piv + i];
    return DS_OK;
}

void ds_state_free(void *state) {
    DSState *s = (DSState *)state;
    if (!s) return;
    free(s->S);
    free(s);
}

int ds_state_serialize(const DSInstance *d, const void *state, unsigned char *buf, size_t size) {
    const DSState *s = (const DSState *)state;
    uint64_t h;
    if (!s || size != ds_state_size(d) || s->L != d->L) return DS_ERROR;
    memcpy(buf, &s->magic, 4); memcpy(buf + 4, &s->n, 4); memcpy(buf + 8, &s->L, 8);
    memcpy(buf + 16, s->S, 8 * s->L);
    h = fnv1a(buf, 16 + 8 * s->L);
    memcpy(buf + 16 + 8 * s->L, &h, 8);
    return DS_OK;
}

void *ds_state_deserialize(DSInstance *d, const unsigned char *buf, size_t size) {
    DSState *s;
    uint32_t magic, n;
    uint64_t L, h;
    if (!buf || size < 24) { ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state too short (%lu bytes)", (unsigned long)size); return NULL; }
    memcpy(&magic, buf, 4); memcpy(&n, buf + 4, 4); memcpy(&L, buf + 8, 8);
    if (magic != DS_STATE_MAGIC || L != d->L || n != (uint32_t)d->M.n || size != ds_state_size(d)) {
        ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state does not belong to this model");
        return NULL;
    }
    memcpy(&h, buf + 16 + 8 * L, 8);
    if (fnv1a(buf, 16 + 8 * L) != h) { ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state: checksum mismatch"); return NULL; }
    s = (DSState *)malloc(sizeof(DSState));
    if (!s) return NULL;
    s->S = (double *)malloc(sizeof(double) * L);
    if (!s->S) { free(s); return NULL; }
    s->magic = magic; s->n = n; s->L = L;
    memcpy(s->S, buf + 16, 8 * L);
    return s;
}
