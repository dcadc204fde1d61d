/* The boilerplate of a drillstring model core (C99) that is the same in the reduced core
 * (drillstring_model.c) and the full-order core (full_model.c): logging and the life-cycle mode and
 * time accessors (ds_log.h), the parameter checks of the shared variables (docs/fmu.md, "Variables"), the value
 * reference table, defaults and setup, the communication-step arguments, the discard message and
 * the instance's name. The physics, the integrators and the equilibria stay in each core.
 *
 * Included by each core right after its struct DSInstance, which has the fields name, log, log_env,
 * logging_on, S and o_val, o_om, o_ssi (state block offsets), and M (its model data) with n, nout,
 * resource_id, Omega0, T_s, WOB_s, k_bit0, c_bit0; with DS_NB (bins of the stick-slip window),
 * DS_N_DYN(d) (how many value references follow VR_DYN_BASE: the core's dynamic outputs) and
 * DS_KICK_NOTE (text after the kick_mode range in its error message) defined before. Needs
 * <stdarg.h>, <stdio.h>, <stdlib.h>, <string.h> and the generated "variables.h". */
#ifndef DS_CORE_COMMON_H
#define DS_CORE_COMMON_H

#define VAL(d, vr) ((d)->S[(d)->o_val + (vr) - 1])

#include "ds_log.h"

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
    if (VAL(d, VR_KICK_MODE) < 0.0 || VAL(d, VR_KICK_MODE) > d->M.n) { ds_log(d, DS_ERROR, "logStatusError", "kick_mode: got %g; expected 0..%d%s", VAL(d, VR_KICK_MODE), d->M.n, DS_KICK_NOTE); return DS_ERROR; }
    return DS_OK;
}

/* ------------------------------------------------------------------ variables */
int ds_is_valid_vr(const DSInstance *d, unsigned vr, int want_integer) {
    if (vr >= 1 && vr <= VR_N_FIXED) return DS_IS_INT[vr - 1] == (want_integer ? 1 : 0);
    if (want_integer) return 0;
    return vr >= VR_DYN_BASE && vr < (unsigned)(VR_DYN_BASE + DS_N_DYN(d));
}

static const DSVarTable VARS = {VR_N_FIXED, DS_MIN, DS_MAX, DS_IS_INT, DS_CAUSALITY, DS_VARIABILITY, DS_NAME};

uint64_t ds_resource_id(const DSInstance *d) { return d->M.resource_id; }

/* ------------------------------------------------------------------ defaults, setup */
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

/* ------------------------------------------------------------------ doStep boilerplate */
/* DS_OK when the communication step H > 0 is finite and t is the FMU time (to 1e-9 relative);
   otherwise logs which argument is wrong and returns DS_ERROR */
static int ds_check_step_args(DSInstance *d, double t, double H) {
    if (!(H > 0.0) || !isfinite(H)) {
        ds_log(d, DS_ERROR, "logStatusError", "communicationStepSize: got %g; expected a finite number > 0", H);
        return DS_ERROR;
    }
    if (!isfinite(t) || fabs(t - d->S[1]) > 1e-9 * (1.0 + fabs(t))) {
        ds_log(d, DS_ERROR, "logStatusError", "currentCommunicationPoint: got %.17g; expected the FMU time %.17g", t, d->S[1]);
        return DS_ERROR;
    }
    return DS_OK;
}

/* the Discard message of a doStep from t whose integrator failed at at_t with step size ht */
static void ds_log_discarded(DSInstance *d, double t, double at_t, double ht) {
    ds_log(d, DS_DISCARD, "logStatusDiscard",
           "integrator failed at t = %.9g (step size %g, rtol %g, max_substeps %.0f): step from t = %.9g discarded, "
           "state rolled back to it; retry with a shorter communication step", at_t, ht, VAL(d, VR_RTOL),
           VAL(d, VR_MAX_SUBSTEPS), t);
}

/* ------------------------------------------------------------------ instance */
/* A zeroed instance with its logger and a copy of its name ("drillstring" when NULL); NULL when
   out of memory. The core loads its model into it and frees it with ds_free. */
static DSInstance *ds_alloc_instance(const char *instance_name, ds_log_fn log, void *log_env, int logging_on) {
    DSInstance *d = (DSInstance *)calloc(1, sizeof(DSInstance));
    if (!d) return NULL;
    d->log = log; d->log_env = log_env; d->logging_on = logging_on;
    d->name = (char *)malloc(strlen(instance_name ? instance_name : "drillstring") + 1);
    if (!d->name) { free(d); return NULL; }
    strcpy(d->name, instance_name ? instance_name : "drillstring");
    return d;
}

/* an instance whose work areas could not be allocated: logged (Fatal), freed; returns NULL */
static DSInstance *ds_out_of_memory(DSInstance *d) {
    ds_log(d, DS_FATAL, "logStatusFatal", "out of memory");
    ds_free(d);
    return NULL;
}

#endif
