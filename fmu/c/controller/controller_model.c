/* Top-drive controller FMU model core (C99). The law (docs/cosim.md, "Top-drive controller"),
 * the same floating-point operations in the same order as cosim/controller.py:
 *
 *   omega_ref = omega_set                                           (mode 0, PI)
 *   omega_ref = omega_set - k_torque (torque_surface - T_bar)       (mode 1, soft torque)
 *   e = omega_ref - omega_surface
 *   raw = kp e + I + torque_ff,   torque_motor = min(max(raw, -torque_limit), torque_limit)
 *   sat = 0 if raw == torque_motor, else sign(raw)
 *   over [t, t + h], inputs held:  I += ki e h  unless sat e > 0       (anti-windup)
 *                                  T_bar += (1 - exp(-h / tau_torque)) (torque_surface - T_bar)
 *   I(t0) = T_bar(t0) = torque_init (the static surface torque: a bumpless start that does not
 *   depend on what a host feeds in before its first step).
 */
#include "model_core.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CTL_STATE_MAGIC 0x43544c53u /* "CTLS" */

/* state block: mode, time, start time, the variable values (index vr - 1), I, T_bar */
enum { O_MODE = 0, O_TIME = 1, O_T0 = 2, O_VAL = 3, O_I = O_VAL + VR_N_VARS, O_TBAR, L_STATE };

struct DSInstance {
    char *name;
    ds_log_fn log;
    void *log_env;
    int logging_on;
    double S[L_STATE];
};

#define VAL(d, vr) ((d)->S[O_VAL + (vr) - 1])

/* ------------------------------------------------------------------ logging, modes */
#include "ds_log.h" /* mode at S[O_MODE] = S[0], time at S[O_TIME] = S[1] */

/* ------------------------------------------------------------------ the control law */
static int soft(const DSInstance *d) { return VAL(d, VR_MODE) == 1.0; }

static double omega_ref(const DSInstance *d) {
    double ref = VAL(d, VR_OMEGA_SET);
    if (soft(d)) ref = VAL(d, VR_OMEGA_SET) - VAL(d, VR_K_TORQUE) * (VAL(d, VR_TORQUE_SURFACE) - d->S[O_TBAR]);
    return ref;
}

/* motor torque command for speed error e; *sat = saturation side (0 inside the limits) */
static double command(const DSInstance *d, double e, int *sat) {
    double raw = VAL(d, VR_KP) * e + d->S[O_I] + VAL(d, VR_TORQUE_FF);
    double lim = VAL(d, VR_TORQUE_LIMIT);
    double cmd = raw > -lim ? raw : -lim;
    cmd = cmd < lim ? cmd : lim;
    *sat = raw == cmd ? 0 : (raw > 0.0 ? 1 : -1);
    return cmd;
}

/* ------------------------------------------------------------------ parameters */
static int check_params(DSInstance *d) {
    struct { unsigned vr; const char *name; int strict; } lim[] = {
        {VR_KP, "kp", 1}, {VR_KI, "ki", 0}, {VR_K_TORQUE, "k_torque", 0},
        {VR_TAU_TORQUE, "tau_torque", 1}, {VR_TORQUE_LIMIT, "torque_limit", 1}};
    size_t i;
    for (i = 0; i < sizeof lim / sizeof lim[0]; i++) {
        double v = VAL(d, lim[i].vr);
        if (lim[i].strict ? !(v > 0.0) : !(v >= 0.0)) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: got %g; expected %s 0", lim[i].name, v,
                   lim[i].strict ? ">" : ">=");
            return DS_ERROR;
        }
    }
    if (VAL(d, VR_MODE) != 0.0 && VAL(d, VR_MODE) != 1.0) {
        ds_log(d, DS_ERROR, "logStatusError", "mode: got %g; expected 0 (PI) or 1 (soft torque)", VAL(d, VR_MODE));
        return DS_ERROR;
    }
    return DS_OK;
}

/* ------------------------------------------------------------------ variables */
int ds_is_valid_vr(const DSInstance *d, unsigned vr, int want_integer) {
    (void)d;
    return vr >= 1 && vr <= VR_N_VARS && CTL_IS_INT[vr - 1] == (want_integer ? 1 : 0);
}

static const DSVarTable VARS = {VR_N_VARS, CTL_MIN, CTL_MAX, CTL_IS_INT, CTL_CAUSALITY, CTL_VARIABILITY, CTL_NAME};

uint64_t ds_resource_id(const DSInstance *d) { (void)d; return 0; } /* no resources */

int ds_set(DSInstance *d, unsigned vr, double value) {
    if (ds_check_set(d, vr, value, &VARS) != DS_OK) return DS_ERROR;
    VAL(d, vr) = value;
    return DS_OK;
}

int ds_get(DSInstance *d, unsigned vr, double *value) {
    int sat;
    switch (vr) {
    case VR_TORQUE_MOTOR: *value = command(d, omega_ref(d) - VAL(d, VR_OMEGA_SURFACE), &sat); return DS_OK;
    case VR_OMEGA_REF: *value = omega_ref(d); return DS_OK;
    case VR_TORQUE_MEAN: *value = d->S[O_TBAR]; return DS_OK;
    case VR_INTEGRAL: *value = d->S[O_I]; return DS_OK;
    default:
        if (vr >= 1 && vr <= VR_N_VARS) { *value = VAL(d, vr); return DS_OK; }
    }
    ds_log(d, DS_ERROR, "logStatusError", "value reference %u does not exist", vr);
    return DS_ERROR;
}

/* ------------------------------------------------------------------ life cycle */
void ds_reset(DSInstance *d) {
    int i;
    memset(d->S, 0, sizeof d->S);
    for (i = 0; i < VR_N_VARS; i++) d->S[O_VAL + i] = CTL_START[i];
    ds_set_mode(d, DS_MODE_INSTANTIATED);
}

void ds_setup(DSInstance *d, double start_time, int tolerance_defined, double tolerance) {
    (void)tolerance_defined; (void)tolerance; /* no integrator tolerance: the law is exact per step */
    d->S[O_TIME] = start_time;
    d->S[O_T0] = start_time;
}

int ds_exit_init(DSInstance *d) {
    if (check_params(d) != DS_OK) return DS_ERROR;
    d->S[O_TIME] = d->S[O_T0];
    d->S[O_I] = VAL(d, VR_TORQUE_INIT);
    d->S[O_TBAR] = VAL(d, VR_TORQUE_INIT);
    return DS_OK;
}

int ds_do_step(DSInstance *d, double t, double h) {
    double e;
    int sat;
    if (!(h > 0.0) || !isfinite(h)) {
        ds_log(d, DS_ERROR, "logStatusError", "communicationStepSize: got %g; expected a finite number > 0", h);
        return DS_ERROR;
    }
    if (!isfinite(t) || fabs(t - d->S[O_TIME]) > 1e-9 * (1.0 + fabs(t))) {
        ds_log(d, DS_ERROR, "logStatusError", "currentCommunicationPoint: got %.17g; expected the FMU time %.17g", t,
               d->S[O_TIME]);
        return DS_ERROR;
    }
    if (check_params(d) != DS_OK) { ds_set_mode(d, DS_MODE_ERROR); return DS_ERROR; } /* a model error */
    e = omega_ref(d) - VAL(d, VR_OMEGA_SURFACE);
    (void)command(d, e, &sat);
    if (!((double)sat * e > 0.0)) d->S[O_I] += VAL(d, VR_KI) * e * h; /* anti-windup */
    if (soft(d)) d->S[O_TBAR] += (1.0 - exp(-h / VAL(d, VR_TAU_TORQUE))) * (VAL(d, VR_TORQUE_SURFACE) - d->S[O_TBAR]);
    d->S[O_TIME] = t + h;
    return DS_OK;
}

DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log, void *log_env,
                   int logging_on) {
    const char *name = instance_name ? instance_name : "controller";
    DSInstance *d = (DSInstance *)calloc(1, sizeof(DSInstance));
    (void)resource_location;
    if (!d) return NULL;
    d->log = log; d->log_env = log_env; d->logging_on = logging_on;
    d->name = (char *)malloc(strlen(name) + 1);
    if (!d->name) { free(d); return NULL; }
    strcpy(d->name, name);
    ds_reset(d);
    return d;
}

void ds_free(DSInstance *d) {
    if (!d) return;
    free(d->name);
    free(d);
}

/* ------------------------------------------------------------------ FMU state */
/* serialised: u32 magic, u32 number of variables, u64 L, L doubles, u64 FNV-1a of the preceding bytes */
typedef struct { uint32_t magic; uint32_t n; uint64_t L; double S[L_STATE]; } CtlState;

static uint64_t fnv1a(const unsigned char *p, size_t n) {
    uint64_t h = 1469598103934665603ull;
    size_t i;
    for (i = 0; i < n; i++) { h ^= p[i]; h *= 1099511628211ull; }
    return h;
}

size_t ds_state_size(const DSInstance *d) { (void)d; return 16 + 8 * (size_t)L_STATE + 8; }

void *ds_state_alloc_copy(const DSInstance *d) {
    CtlState *s = (CtlState *)malloc(sizeof(CtlState));
    if (!s) return NULL;
    s->magic = CTL_STATE_MAGIC; s->n = VR_N_VARS; s->L = L_STATE;
    memcpy(s->S, d->S, sizeof d->S);
    return s;
}

void ds_state_update(const DSInstance *d, void *state) { memcpy(((CtlState *)state)->S, d->S, sizeof d->S); }

int ds_state_restore(DSInstance *d, const void *state) {
    const CtlState *s = (const CtlState *)state;
    if (!s || s->magic != CTL_STATE_MAGIC || s->L != L_STATE || s->n != VR_N_VARS) {
        ds_log(d, DS_ERROR, "logStatusError", "FMU state does not belong to this model");
        return DS_ERROR;
    }
    memcpy(d->S, s->S, sizeof d->S);
    return DS_OK;
}

void ds_state_free(void *state) { free(state); }

int ds_state_serialize(const DSInstance *d, const void *state, unsigned char *buf, size_t size) {
    const CtlState *s = (const CtlState *)state;
    uint64_t h;
    if (!s || !buf || size != ds_state_size(d) || s->L != L_STATE) return DS_ERROR;
    memcpy(buf, &s->magic, 4); memcpy(buf + 4, &s->n, 4); memcpy(buf + 8, &s->L, 8);
    memcpy(buf + 16, s->S, 8 * (size_t)L_STATE);
    h = fnv1a(buf, 16 + 8 * (size_t)L_STATE);
    memcpy(buf + 16 + 8 * (size_t)L_STATE, &h, 8);
    return DS_OK;
}

void *ds_state_deserialize(DSInstance *d, const unsigned char *buf, size_t size) {
    CtlState *s;
    uint32_t magic, n;
    uint64_t L, h;
    if (!buf || size != ds_state_size(d)) {
        ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state: got %lu bytes; expected %lu", (unsigned long)size,
               (unsigned long)ds_state_size(d));
        return NULL;
    }
    memcpy(&magic, buf, 4); memcpy(&n, buf + 4, 4); memcpy(&L, buf + 8, 8);
    if (magic != CTL_STATE_MAGIC || L != L_STATE || n != VR_N_VARS) {
        ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state does not belong to this model");
        return NULL;
    }
    memcpy(&h, buf + 16 + 8 * (size_t)L_STATE, 8);
    if (fnv1a(buf, 16 + 8 * (size_t)L_STATE) != h) {
        ds_log(d, DS_ERROR, "logStatusError", "serialized FMU state: checksum mismatch");
        return NULL;
    }
    s = (CtlState *)malloc(sizeof(CtlState));
    if (!s) return NULL;
    s->magic = magic; s->n = n; s->L = L;
    memcpy(s->S, buf + 16, 8 * (size_t)L_STATE);
    return s;
}
