/* Top-drive controller FMU model core (C99): PI on the surface speed with anti-windup and a
 * torque limit, and the torque-feedback "soft torque" variant (parameter `mode`).
 *
 * It provides the model-core API of fmu/c/drillstring_model.h (the same function names and
 * semantics), so the project's generic FMI layers fmu/c/fmi2_cs.c and fmu/c/fmi3_cs.c serve it
 * unchanged; the wrappers include "drillstring_model.h", which the build of
 * cosim/controller_fmu.py generates as a one-line include of this header. The value references
 * come from the generated "variables.h" of this directory (cosim/controller_fmu.py).
 *
 * One instance = one contiguous block of doubles (mode, time, variable values, integrator,
 * mean torque): FMU state save/restore and serialisation copy it, so restored runs replay bit
 * for bit. No globals, no resources. The control law: docs/cosim.md, "Top-drive controller".
 */
#ifndef CONTROLLER_MODEL_H
#define CONTROLLER_MODEL_H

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

/* Create an instance (the controller needs no resources: resource_location may be NULL). */
DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log,
                   void *log_env, int logging_on);
void ds_free(DSInstance *d);
void ds_set_logging(DSInstance *d, int on);
void ds_log(DSInstance *d, int status, const char *category, const char *fmt, ...);

int ds_mode(const DSInstance *d);
void ds_set_mode(DSInstance *d, int mode);

/* defaults of all variables */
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

#endif
