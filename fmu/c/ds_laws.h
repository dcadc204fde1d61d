/* The local laws shared by the drillstring model cores (C99; docs/fmu.md): the wall contact of
 * eqs. 2-4 with its analytic tangent, the regularised Coulomb coefficient of eq. 4, the contact
 * potential (energy output) and the bit-rock law. Included by drillstring_model.c (reduced, modal
 * coordinates) and full_model.c (full order, physical coordinates), so that both integrate the
 * same laws, operation for operation. Every function is static inline and pure: no state, no
 * globals; the bit law reads the parameters from the value block of the variable table
 * (val[vr - 1], value references of variables.h). Include after model_core.h. */
#ifndef DS_LAWS_H
#define DS_LAWS_H

#include <math.h>

#ifndef PI
#define PI 3.14159265358979323846
#endif
#define ND 18 /* local tangent per candidate: Dq 3x2 (u, v), Dv 3x3 (ud, vd, thd), DO 3 */

#if defined(__GNUC__)
#define ALWAYS_INLINE static inline __attribute__((always_inline))
#define NOINLINE __attribute__((noinline))
#else
#define ALWAYS_INLINE static inline
#define NOINLINE
#endif

/* eq. 4: regularised Coulomb law, mu(0) = 0, peak mu_s, limit mu_d (bit law) */
static inline double mu_law(double vg, double mu_s, double mu_d, double v_r) {
    double xi, a, den;
    if (mu_s <= 0.0 || v_r <= 0.0) return 0.0;
    if (mu_d > mu_s) mu_d = mu_s;
    xi = sqrt(1.0 - mu_d / mu_s);
    if (mu_d <= 0.0) return 0.0;
    a = (1.0 - xi) / (2.0 * v_r * mu_d);
    den = 1.0 + a * fabs(vg);
    return vg / (2.0 * v_r) * ((1.0 - xi) / den + (1.0 + xi) / (den * den));
}

/* Wall contact at candidate j (eqs. 2-4), local (u, v) total displacement, velocities (ud, vd, thd):
 *   r = |(u, v)|, n = (u, v)/r, G = r - j0, Gd = (u ud + v vd)/r, w_t = (u vd - v ud)/r,
 *   K_c(G) = k_c/2 [(2/pi) atan(pi lam_k G) + 1],  C_c(G) likewise with c_c, lam_c,
 *   N = K_c G + C_c Gd,  v_g = w_t + (Om + thd) R_e,  mu = mu(v_g),
 *   F = -N n - mu N t (t = (-n_y, n_x)),  T_z = -mu N R_e.
 * Out: F[3] = (F_x, F_y, T_z), N, G. With D (ND values): the analytic tangent
 *   D[0..5] = d(F_x, F_y, T_z)/d(u, v) (row-major 3x2), D[6..14] = d(...)/d(ud, vd, thd) (3x3),
 *   D[15..17] = d(...)/dOm, using dn_x/du = n_y^2/r, dn_x/dv = dn_y/du = -n_x n_y/r, dn_y/dv = n_x^2/r,
 *   dGd/du = -n_y w_t/r, dGd/dv = n_x w_t/r, dw_t/du = n_y Gd/r, dw_t/dv = -n_x Gd/r,
 *   dK_c/dG = k_c lam_k/(1 + (pi lam_k G)^2).
 * s(x) = (2/pi) atan(x) + 1 (0 ... 2). For |x| > 1e4 (lam_k = 7e9 1/m: every node more than
 * ~5e-13 m off the wall or into it) by the asymptotic series atan(x) = sign(x) pi/2 - 1/x + 1/(3x^3)
 * - ..., whose next term 1/(5x^5) < 2e-21 is below double precision; off the wall (x < -1e4) this
 * also avoids the cancellation of (2/pi) atan(x) + 1. One division instead of an atan.
 *
 * law_body is branch-free (selects, no calls) so that the loop over the candidates in law_loop
 * is vectorised by the compiler. With exact = 0 it uses the asymptotic s(x) and sets *near_out
 * (nonzero: |x| <= 1e4, within ~5e-13 m of the wall), for which the caller redoes the candidate
 * with exact = 1 (the arctangent). The two paths perform the same operations otherwise, so a
 * candidate's result does not depend on which one computed it. */
static inline double step_shape(double x) {
    if (x > 1e4 || x < -1e4) {
        double ix = 1.0 / x, t = (2.0 / PI) * ix * (ix * ix * (1.0 / 3.0) - 1.0);
        return x > 0.0 ? 2.0 + t : t;
    }
    return (2.0 / PI) * atan(x) + 1.0;
}

ALWAYS_INLINE double step_shape_far(double x) {
    double ix = 1.0 / x, t = (2.0 / PI) * ix * (ix * ix * (1.0 / 3.0) - 1.0);
    return x > 0.0 ? 2.0 + t : t;
}

typedef struct { double j0, lk, lc, kc, cc, Re, mus, mud, xi, vr; } LawPar;

ALWAYS_INLINE void law_body(const LawPar *p, double msc, double csc, double u, double v, double ud, double vd,
                            double thd, double Om, int exact, double F[3], double *N_out, double *G_out, double *D,
                            double *near_out) {
    double r2 = u * u + v * v, r, ir, nx, ny, G, Gd, wt, xk, xc, atk, atc, Kc, Cc, N, vg, mu, dmu;
    double mus = msc * p->mus, mud = msc * p->mud, a, av, den, c1, c2, vr2, ok;
    r = sqrt(r2);
    r = r < 1e-15 ? 1e-15 : r;
    ir = 1.0 / r; /* one division: 1/r */
    nx = u * ir; ny = v * ir;
    G = r - p->j0;
    Gd = (u * ud + v * vd) * ir;
    wt = (u * vd - v * ud) * ir;
    xk = PI * p->lk * G;
    xc = PI * p->lc * G;
    if (exact) { atk = step_shape(xk); atc = p->lc == p->lk ? atk : step_shape(xc); }
    else { double ac = step_shape_far(xc); atk = step_shape_far(xk); atc = p->lc == p->lk ? atk : ac; }
    { double nk = fabs(xk) <= 1e4 ? 1.0 : 0.0, nl = fabs(xc) <= 1e4 ? 1.0 : 0.0; *near_out = nk + nl; }
    Kc = 0.5 * p->kc * atk;
    Cc = 0.5 * (csc * p->cc) * atc;
    N = Kc * G + Cc * Gd;
    vg = wt + (Om + thd) * p->Re;
    /* eq. 4 with xi = sqrt(1 - mu_d/mu_s): mu = v/(2 v_r) (c1 + c2), D = 1 + a|v|, c1 = (1 - xi)/D,
       c2 = (1 + xi)/D^2, a = (1 - xi)/(2 v_r mu_d); dmu/dv = [c1 + c2 - a|v| (c1 + 2 c2)/D]/(2 v_r);
       mu = 0 when mu_s <= 0, v_r <= 0 or mu_d <= 0 (mu_d is capped at mu_s) */
    mud = mud > mus ? mus : mud;
    ok = mus > 0.0 ? 1.0 : 0.0;
    ok = p->vr > 0.0 ? ok : 0.0;
    ok = mud > 0.0 ? ok : 0.0;
    vr2 = ok != 0.0 ? 2.0 * p->vr : 1.0;
    a = (1.0 - p->xi) / (vr2 * (ok != 0.0 ? mud : 1.0));
    av = a * fabs(vg);
    den = 1.0 / (1.0 + av); /* one division: 1/D */
    c1 = (1.0 - p->xi) * den;
    c2 = (1.0 + p->xi) * (den * den);
    mu = ok * (vg / vr2 * (c1 + c2));
    F[0] = -N * nx + mu * N * ny;
    F[1] = -N * ny - mu * N * nx;
    F[2] = -mu * N * p->Re;
    *N_out = N;
    *G_out = G;
    if (D) {
        double Re = p->Re, dK = p->kc * p->lk / (1.0 + xk * xk), dC = csc * p->cc * p->lc / (1.0 + xc * xc);
        double dNdG = dK * G + Kc + dC * Gd, dN0, dN1, dN2, dN3, dv0, dv1;
        double nxy = nx * ny * ir, dnx0 = ny * ny * ir, dny1 = nx * nx * ir, ax, ay, dm, mx = -nx + mu * ny, my = -ny - mu * nx;
        dmu = ok * ((c1 + c2 - av * (c1 + 2.0 * c2) * den) / vr2);
        dN0 = dNdG * nx - Cc * ny * wt * ir; dN1 = dNdG * ny + Cc * nx * wt * ir;
        dN2 = Cc * nx; dN3 = Cc * ny;
        dv0 = ny * Gd * ir; dv1 = -nx * Gd * ir;
        /* d/du: dn_x = ny^2/r, dn_y = -nx ny/r */
        dm = dmu * dv0; ax = dnx0; ay = -nxy;
        D[0] = dN0 * mx + N * (-ax + dm * ny + mu * ay);
        D[2] = dN0 * my + N * (-ay - dm * nx - mu * ax);
        D[4] = -Re * (dm * N + mu * dN0);
        /* d/dv: dn_x = -nx ny/r, dn_y = nx^2/r */
        dm = dmu * dv1; ax = -nxy; ay = dny1;
        D[1] = dN1 * mx + N * (-ax + dm * ny + mu * ay);
        D[3] = dN1 * my + N * (-ay - dm * nx - mu * ax);
        D[5] = -Re * (dm * N + mu * dN1);
        /* d/dud (dv_g = -ny), d/dvd (dv_g = nx), d/dthd (dv_g = Re, dN = 0) */
        dm = dmu * -ny;
        D[6] = dN2 * mx + N * (dm * ny); D[9] = dN2 * my + N * (-dm * nx); D[12] = -Re * (dm * N + mu * dN2);
        dm = dmu * nx;
        D[7] = dN3 * mx + N * (dm * ny); D[10] = dN3 * my + N * (-dm * nx); D[13] = -Re * (dm * N + mu * dN3);
        dm = dmu * Re;
        D[8] = N * (dm * ny); D[11] = N * (-dm * nx); D[14] = -Re * (dm * N);
        D[15] = N * dmu * Re * ny; D[16] = -N * dmu * Re * nx; D[17] = -Re * dmu * Re * N;
    }
}

static inline double softplus_ramp(double x, double eps) { return 0.5 * (x + sqrt(x * x + eps * eps)); }
static inline double smooth_heav(double x, double eps) { return 0.5 * (1.0 + x / sqrt(x * x + eps * eps)); }
#define BIT_EPS 1e-7

/* bit-rock: w, wd axial displacement/velocity of the bit (total, nodal frame), omega_bit; val the
   value block (val[vr - 1]), w_static the bit's static axial position, WOB_s the static WOB,
   c_ax the axial static compliance at the bit [m/N], Rb the bit radius [m].
   Returns WOB (>= 0) and TOB (resisting, sign of omega_bit). */
static inline void ds_bit_law(const double *val, double w_static, double WOB_s, double c_ax, double Rb, double w,
                              double wd, double om_bit, double *WOB, double *TOB) {
#define BV(vr) (val[(vr) - 1])
    double k = BV(VR_K_BIT), c = BV(VR_CONTACT_DAMPING_SCALE) * BV(VR_C_BIT);
    double wob_set = BV(VR_WOB_SET);
    double w_rock, pen, F, T;
    if (k <= 0.0) { *WOB = 0.0; *TOB = 0.0; return; }
    w_rock = w_static - WOB_s / k - (wob_set - WOB_s) * (c_ax + 1.0 / k);
    pen = w - w_rock;
    F = k * softplus_ramp(pen, BIT_EPS) + c * wd * smooth_heav(pen, BIT_EPS);
    if (F < 0.0) F = 0.0;
    if ((int)BV(VR_BIT_LAW) == 1) {
        double eps = BV(VR_CUT_EPS), zeta = BV(VR_CUT_ZETA), mg = BV(VR_CUT_MU_GAMMA);
        double rop = BV(VR_ROP), wr = BV(VR_OMEGA_REG), dmax, deff, Wc, Tc, Tf;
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
        T = F * Rb * mu_law(om_bit * Rb, BV(VR_MU_BS), BV(VR_MU_BD), BV(VR_V_RB));
    }
#undef BV
    *WOB = F;
    *TOB = T;
}

/* stored energy of the wall law at penetration G: int_0^G K_c(s) s ds (energy outputs) */
static inline double contact_potential(double kc, double lk, double G) {
    double a = PI * lk;
    return 0.5 * kc * (0.5 * G * G + ((G * G + 1.0 / (a * a)) * atan(a * G) - G / a) / PI);
}

/* stored energy of the bit-rock spring at penetration x: int k softplus(x) dx */
static inline double bit_potential(double kb, double x) {
    double ep = BIT_EPS;
    return 0.25 * kb * (x * x + x * sqrt(x * x + ep * ep) + ep * ep * asinh(x / ep));
}

#endif
