/* Model-core API (C99), independent of the FMI version: the generic FMI layers fmi2_cs.c and
 * fmi3_cs.c serve any core that implements it. Two cores do: drillstring_model.c (the reduced
 * nonlinear drillstring, see docs/fmu.md) and controller/controller_model.c (the top-drive
 * controller, see docs/cosim.md). Each core takes its value references from the generated
 * "variables.h" of its build.
 *
 * One instance = read-only model data (the drillstring reads resources/drillstring.bin) + one
 * contiguous block of doubles holding everything that defines its state. FMU state save/restore
 * and serialisation copy that block, so a restored run replays bit for bit. No globals.
 */
#ifndef MODEL_CORE_H
#define MODEL_CORE_H

#include <math.h>
#include <stddef.h>
#include "variables.h"

/* status codes: same numbers as fmi2Status and fmi3Status */
enum { DS_OK = 0, DS_WARNING = 1, DS_DISCARD = 2, DS_ERROR = 3, DS_FATAL = 4 };

/* life-cycle modes shared by both FMI wrappers */
enum { DS_MODE_INSTANTIATED = 0, DS_MODE_INIT = 1, DS_MODE_STEP = 2, DS_MODE_TERMINATED = 3,
       DS_MODE_ERROR = 4 };

typedef void (*ds_log_fn)(void *env, const char *instance_name, int status, const char *category,
                          const char *message);

typedef struct DSInstance DSInstance;

/* Create an instance from its resources directory (a path, or a file:// URI; a core without
   resources accepts NULL). Returns NULL after logging the reason when the resources are missing,
   truncated or corrupt. */
DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log,
                   void *log_env, int logging_on);
void ds_free(DSInstance *d);
void ds_set_logging(DSInstance *d, int on);
void ds_log(DSInstance *d, int status, const char *category, const char *fmt, ...);

int ds_mode(const DSInstance *d);
void ds_set_mode(DSInstance *d, int mode);

/* defaults of all variables; keeps the model data */
void ds_reset(DSInstance *d);
void ds_setup(DSInstance *d, double start_time, int tolerance_defined, double tolerance);
int ds_exit_init(DSInstance *d);

/* variable access by value reference (Real and Integer variables are both held as doubles) */
int ds_is_valid_vr(const DSInstance *d, unsigned vr, int want_integer);
int ds_set(DSInstance *d, unsigned vr, double value);
int ds_get(DSInstance *d, unsigned vr, double *value);

/* advance from t to t + h (the host's t must equal the instance time) */
int ds_do_step(DSInstance *d, double t, double h);
double ds_time(const DSInstance *d);

/* FMU state: an opaque copy of the state block */
size_t ds_state_size(const DSInstance *d); /* bytes of a serialised state */
void *ds_state_alloc_copy(const DSInstance *d);
int ds_state_restore(DSInstance *d, const void *state);
void ds_state_update(const DSInstance *d, void *state);
void ds_state_free(void *state);
int ds_state_serialize(const DSInstance *d, const void *state, unsigned char *buf, size_t size);
void *ds_state_deserialize(DSInstance *d, const unsigned char *buf, size_t size);

/* The checks every core makes before setting variable vr (1-based, vr <= n) to value: it exists
   and is not an output (causality 1), the value is finite, a fixed parameter (variability 2) is set
   before initialisation ends, an Integer is integral. Logs the reason; returns DS_OK or DS_ERROR.
   causality, variability and is_int are the tables of the core's generated variables.h. */
static inline int ds_check_set(DSInstance *d, unsigned vr, double value, unsigned n, const unsigned char *causality,
                               const unsigned char *variability, const unsigned char *is_int) {
    int mode = ds_mode(d);
    if (vr < 1 || vr > n) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: not an input or parameter; cannot be set", vr);
        return DS_ERROR;
    }
    if (causality[vr - 1] == 1) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u is an output; cannot be set", vr);
        return DS_ERROR;
    }
    if (!isfinite(value)) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: got %g; expected a finite number", vr, value);
        return DS_ERROR;
    }
    if (variability[vr - 1] == 2 && mode != DS_MODE_INSTANTIATED && mode != DS_MODE_INIT) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u is a fixed parameter; set it before initialization ends", vr);
        return DS_ERROR;
    }
    if (is_int[vr - 1] && value != floor(value)) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: got %g; expected an integer", vr, value);
        return DS_ERROR;
    }
    return DS_OK;
}

#endif
