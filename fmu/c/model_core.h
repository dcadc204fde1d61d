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

/* The floating-point contract (docs/fmu.md, "Builds from sources"): every operation is rounded as
   written, a*b + c is never contracted into a fused multiply-add, whatever the compiler flags
   (-std=gnu99, CMake's C_STANDARD 99 and clang allow contraction by default), so that a build from
   sources/ gives the numbers of the shipped binary on every x86-64 CPU. Every source file of an
   FMU includes this header before its first function; GCC ignores the STDC pragma (and warns),
   its optimize pragma holds for every function that follows, the AVX2 clones included. */
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("fp-contract=off")
#else
#pragma STDC FP_CONTRACT OFF
#endif

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>
#include "variables.h"

/* The model-core functions are internal to the shared library: hidden, so that two FMUs loaded
   into one process (RTLD_GLOBAL included) never bind to each other's ds_* functions, whatever the
   build flags. Only the fmi2* / fmi3* entry points are exported. */
#if defined(__GNUC__) && !defined(_WIN32) && !defined(__CYGWIN__)
#define DS_INTERNAL __attribute__((visibility("hidden")))
#else
#define DS_INTERNAL
#endif

/* status codes: same numbers as fmi2Status and fmi3Status */
enum { DS_OK = 0, DS_WARNING = 1, DS_DISCARD = 2, DS_ERROR = 3, DS_FATAL = 4 };

/* life-cycle modes shared by both FMI wrappers */
enum { DS_MODE_INSTANTIATED = 0, DS_MODE_INIT = 1, DS_MODE_STEP = 2, DS_MODE_TERMINATED = 3,
       DS_MODE_ERROR = 4 };

typedef void (*ds_log_fn)(void *env, const char *instance_name, int status, const char *category,
                          const char *message);

typedef struct DSInstance DSInstance;

/* Create an instance from its resources directory (a native path: the FMI 2 layer converts its
   file:// URI, the FMI 3 resourcePath is one; a core without resources accepts NULL). Returns
   NULL after logging the reason when the resources are missing, truncated or corrupt. */
DS_INTERNAL DSInstance *ds_new(const char *instance_name, const char *resource_location, ds_log_fn log,
                   void *log_env, int logging_on);
DS_INTERNAL void ds_free(DSInstance *d);
DS_INTERNAL void ds_set_logging(DSInstance *d, int on);
DS_INTERNAL void ds_log(DSInstance *d, int status, const char *category, const char *fmt, ...);

DS_INTERNAL int ds_mode(const DSInstance *d);
DS_INTERNAL void ds_set_mode(DSInstance *d, int mode);

/* defaults of all variables; keeps the model data */
DS_INTERNAL void ds_reset(DSInstance *d);
DS_INTERNAL void ds_setup(DSInstance *d, double start_time, int tolerance_defined, double tolerance);
DS_INTERNAL int ds_exit_init(DSInstance *d);

/* variable access by value reference (Real and Integer variables are both held as doubles) */
DS_INTERNAL int ds_is_valid_vr(const DSInstance *d, unsigned vr, int want_integer);
DS_INTERNAL int ds_set(DSInstance *d, unsigned vr, double value);
DS_INTERNAL int ds_get(DSInstance *d, unsigned vr, double *value);

/* 64-bit identity of the resources the instance read (0 for a core without resources): the
   second half of the instantiation token (docs/fmu.md, "Instantiation token"), so that a model
   description and resources of different exports are refused at instantiation. */
DS_INTERNAL uint64_t ds_resource_id(const DSInstance *d);

/* advance from t to t + h (the host's t must equal the instance time). DS_OK; DS_DISCARD when the
   integrator could not complete the step: the state is rolled back to t (nothing changed, a
   host may retry with a shorter step); DS_ERROR for an invalid argument (no change) or, with the
   instance in DS_MODE_ERROR, a failure of the model itself. */
DS_INTERNAL int ds_do_step(DSInstance *d, double t, double h);
DS_INTERNAL double ds_time(const DSInstance *d);

/* FMU state: an opaque copy of the state block */
DS_INTERNAL size_t ds_state_size(const DSInstance *d); /* bytes of a serialised state */
DS_INTERNAL void *ds_state_alloc_copy(const DSInstance *d);
DS_INTERNAL int ds_state_restore(DSInstance *d, const void *state);
DS_INTERNAL void ds_state_update(const DSInstance *d, void *state);
DS_INTERNAL void ds_state_free(void *state);
DS_INTERNAL int ds_state_serialize(const DSInstance *d, const void *state, unsigned char *buf, size_t size);
DS_INTERNAL void *ds_state_deserialize(DSInstance *d, const unsigned char *buf, size_t size);

/* The instantiation token (FMI 2 GUID) of an FMU: "{ssssssss-ssss-ssss-rrrr-rrrrrrrrrrrr}", s the
   16 hex digits of the source identity source_id (a hash of the C sources and the generated
   headers, DS_SOURCE_ID of ds_config.h), r the resource identity ds_resource_id (fmu/build.py
   token() writes the same string into modelDescription.xml). out holds 40 chars. */
static inline void ds_token(const char *source_id, uint64_t resource_id, char *out) {
    snprintf(out, 40, "{%.8s-%.4s-%.4s-%04x-%012llx}", source_id, source_id + 8, source_id + 12,
             (unsigned)(resource_id >> 48), (unsigned long long)(resource_id & 0xffffffffffffULL));
}

/* 0 when token was generated for this binary and the resources instance d read; else logs which
   half differs and returns DS_ERROR */
static inline int ds_check_token(DSInstance *d, const char *token, const char *source_id) {
    char expect[40];
    ds_token(source_id, ds_resource_id(d), expect);
    if (token && strcmp(token, expect) == 0) return DS_OK;
    if (!token || strncmp(token, expect, 20) != 0)
        ds_log(d, DS_ERROR, "logStatusError", "instantiation token %s does not match the binary (expected %.20s...)",
               token ? token : "(null)", expect);
    else
        ds_log(d, DS_ERROR, "logStatusError", "instantiation token %s: the resources belong to another export "
               "(their identity gives %s); model description and resources must come from the same FMU", token, expect);
    return DS_ERROR;
}

/* The variable tables of a core, from its generated variables.h (fmu/variables.py c_tables). */
typedef struct {
    unsigned n; /* variables 1..n */
    const double *min, *max;
    const unsigned char *is_int, *causality, *variability;
    const char *const *name;
} DSVarTable;

/* The checks every core makes before setting variable vr (1-based, vr <= n) to value: it exists
   and is not an output (causality 1), the value is finite and within [min, max], a fixed
   parameter (variability 2) is set before initialisation ends, an Integer is integral. Logs the
   reason (variable, value, expectation); returns DS_OK or DS_ERROR (nothing is changed). */
static inline int ds_check_set(DSInstance *d, unsigned vr, double value, const DSVarTable *t) {
    int mode = ds_mode(d);
    const char *nm;
    if (vr < 1 || vr > t->n) {
        ds_log(d, DS_ERROR, "logStatusError", "value reference %u: not an input or parameter; cannot be set", vr);
        return DS_ERROR;
    }
    nm = t->name[vr - 1];
    if (t->causality[vr - 1] == 1) {
        ds_log(d, DS_ERROR, "logStatusError", "%s (value reference %u) is an output; cannot be set", nm, vr);
        return DS_ERROR;
    }
    if (!isfinite(value)) {
        ds_log(d, DS_ERROR, "logStatusError", "%s: got %g; expected a finite number", nm, value);
        return DS_ERROR;
    }
    if (t->variability[vr - 1] == 2 && mode != DS_MODE_INSTANTIATED && mode != DS_MODE_INIT) {
        ds_log(d, DS_ERROR, "logStatusError", "%s is a fixed parameter; set it before initialization ends", nm);
        return DS_ERROR;
    }
    if (t->is_int[vr - 1] && value != floor(value)) {
        ds_log(d, DS_ERROR, "logStatusError", "%s: got %g; expected an integer", nm, value);
        return DS_ERROR;
    }
    if (!(value >= t->min[vr - 1] && value <= t->max[vr - 1])) {
        ds_log(d, DS_ERROR, "logStatusError", "%s: got %.17g; expected %.15g <= %s <= %.15g", nm, value,
               t->min[vr - 1], nm, t->max[vr - 1]);
        return DS_ERROR;
    }
    return DS_OK;
}

#endif
