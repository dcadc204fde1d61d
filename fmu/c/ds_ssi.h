/* The stick-slip index output of a drillstring model core (C99; docs/fmu.md, "ssi"), shared by
 * the reduced core (drillstring_model.c) and the full-order core (full_model.c): the bit speed is
 * binned over the trailing ssi_window in DS_NB bins of (min, max, time integral, duration) kept in
 * the state block at o_ssi (restored with the FMU state), and
 * ssi = (w_max - w_min) / (2 |w_mean|) over the bins inside the window (0 while the mean is 0).
 *
 * Included by each core after its DSInstance, VAL, DS_NB and `omega_bit(d)` (the core's bit
 * speed: top-drive speed plus the bit's theta_z velocity). */
#ifndef DS_SSI_H
#define DS_SSI_H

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

#endif
