/* FMI 2.0 Co-Simulation layer of a model core (model_core.h): the drillstring and the controller.
 * Every entry point checks the instance and its state first; wrong-state calls and invalid
 * arguments return fmi2Error with a logged reason and change nothing. A failure of the model
 * itself puts the instance in the Error state (only Get*, SetFMUstate, Reset, FreeInstance then);
 * an integrator failure in doStep returns fmi2Discard with the state rolled back to the start of
 * the step. The GUID is checked against DS_SOURCE_ID (ds_config.h, generated at build time) and
 * the identity of the resources (ds_check_token). */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model_core.h"

#include "ds_config.h" /* generated at build time: #define DS_SOURCE_ID "..." */

static int hexval(char c) {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

/* fmuResourceLocation (a file URI, RFC 3986: file:///dir, file://localhost/dir or file:/dir,
   percent-encoded) -> native path (malloc'ed); a location without scheme is taken as a path */
static char *uri_to_path(const char *loc) {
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
    out = (char *)malloc(n + 1);
    if (!out) return NULL;
    for (i = 0; i < n; i++) {
        if (p[i] == '%' && i + 2 < n && hexval(p[i + 1]) >= 0 && hexval(p[i + 2]) >= 0) {
            out[k++] = (char)(hexval(p[i + 1]) * 16 + hexval(p[i + 2]));
            i += 2;
        } else {
            out[k++] = p[i];
        }
    }
    out[k] = 0;
    return out;
}

typedef struct {
    DSInstance *ds;
    fmi2CallbackFunctions cb;
    char *name;
} Comp;

static void log_adapter(void *env, const char *name, int status, const char *category, const char *msg) {
    Comp *c = (Comp *)env;
    if (c && c->cb.logger) c->cb.logger(c->cb.componentEnvironment, name, (fmi2Status)status, category, "%s", msg);
}

#define M_INST (1 << DS_MODE_INSTANTIATED)
#define M_INIT (1 << DS_MODE_INIT)
#define M_STEP (1 << DS_MODE_STEP)
#define M_TERM (1 << DS_MODE_TERMINATED)
#define M_ERR (1 << DS_MODE_ERROR)

static const char *mode_name(int m) {
    static const char *names[] = {"Instantiated", "InitializationMode", "StepComplete", "Terminated", "Error"};
    return (m >= 0 && m <= 4) ? names[m] : "unknown";
}

/* check the instance and that its mode is in mask */
static int bad(fmi2Component c, const char *fn, int mask) {
    Comp *k = (Comp *)c;
    int m;
    if (!k || !k->ds) return 1;
    m = ds_mode(k->ds);
    if (!((1 << m) & mask)) {
        ds_log(k->ds, DS_ERROR, "logStatusError", "%s: not allowed in state %s", fn, mode_name(m));
        return 1;
    }
    return 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    if (bad(c, "fmi2SetDebugLogging", M_INST | M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    ds_set_logging(((Comp *)c)->ds, loggingOn);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Comp *k;
    char *path;
    (void)visible;
    if (!functions || !functions->logger) return NULL;
    if (!instanceName || !instanceName[0]) {
        functions->logger(functions->componentEnvironment, "drillstring", fmi2Error, "logStatusError", "%s",
                          "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError", "%s",
                          "fmi2Instantiate: this FMU supports Co-Simulation only");
        return NULL;
    }
    k = (Comp *)calloc(1, sizeof(Comp));
    if (!k) return NULL;
    k->cb = *functions;
    path = uri_to_path(fmuResourceLocation);
    if (fmuResourceLocation && !path) { free(k); return NULL; }
    k->ds = ds_new(instanceName, path, log_adapter, k, loggingOn);
    free(path);
    if (!k->ds) { free(k); return NULL; }
    if (ds_check_token(k->ds, fmuGUID, DS_SOURCE_ID) != DS_OK) { ds_free(k->ds); free(k); return NULL; }
    return k;
}

void fmi2FreeInstance(fmi2Component c) {
    Comp *k = (Comp *)c;
    if (!k) return;
    ds_free(k->ds);
    free(k);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)stopTimeDefined; (void)stopTime;
    if (bad(c, "fmi2SetupExperiment", M_INST)) return fmi2Error;
    ds_setup(((Comp *)c)->ds, startTime, toleranceDefined, tolerance);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    if (bad(c, "fmi2EnterInitializationMode", M_INST)) return fmi2Error;
    ds_set_mode(((Comp *)c)->ds, DS_MODE_INIT);
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    DSInstance *d;
    if (bad(c, "fmi2ExitInitializationMode", M_INIT)) return fmi2Error;
    d = ((Comp *)c)->ds;
    if (ds_exit_init(d) != DS_OK) return fmi2Error;
    ds_set_mode(d, DS_MODE_STEP);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (bad(c, "fmi2Terminate", M_INIT | M_STEP)) return fmi2Error;
    ds_set_mode(((Comp *)c)->ds, DS_MODE_TERMINATED);
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    if (bad(c, "fmi2Reset", M_INST | M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    ds_reset(((Comp *)c)->ds);
    return fmi2OK;
}

static fmi2Status get_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, double *out, int integer,
                             const char *fn) {
    DSInstance *d;
    size_t i;
    if (bad(c, fn, M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    d = ((Comp *)c)->ds;
    if (nvr > 0 && (!vr || !out)) { ds_log(d, DS_ERROR, "logStatusError", "%s: null array", fn); return fmi2Error; }
    for (i = 0; i < nvr; i++) {
        if (!ds_is_valid_vr(d, vr[i], integer)) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: value reference %u is not a %s variable", fn, vr[i], integer ? "Integer" : "Real");
            return fmi2Error;
        }
        if (ds_get(d, vr[i], out + i) != DS_OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    return get_values(c, vr, nvr, value, 0, "fmi2GetReal");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    double v;
    size_t i;
    for (i = 0; i < nvr; i++) {
        if (get_values(c, vr + i, 1, &v, 1, "fmi2GetInteger") != fmi2OK) return fmi2Error;
        value[i] = (fmi2Integer)v;
    }
    if (nvr == 0 && bad(c, "fmi2GetInteger", M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (bad(c, "fmi2GetBoolean", M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    if (nvr) { ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2GetBoolean: no Boolean variables"); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    if (bad(c, "fmi2GetString", M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    if (nvr) { ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2GetString: no String variables"); return fmi2Error; }
    return fmi2OK;
}

static fmi2Status set_values(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const double *val, int integer,
                             const char *fn) {
    DSInstance *d;
    size_t i;
    if (bad(c, fn, M_INST | M_INIT | M_STEP)) return fmi2Error;
    d = ((Comp *)c)->ds;
    if (nvr > 0 && (!vr || !val)) { ds_log(d, DS_ERROR, "logStatusError", "%s: null array", fn); return fmi2Error; }
    for (i = 0; i < nvr; i++) {
        if (!ds_is_valid_vr(d, vr[i], integer)) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: value reference %u is not a %s variable", fn, vr[i], integer ? "Integer" : "Real");
            return fmi2Error;
        }
        if (ds_set(d, vr[i], val[i]) != DS_OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    return set_values(c, vr, nvr, value, 0, "fmi2SetReal");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    size_t i;
    if (nvr == 0) return bad(c, "fmi2SetInteger", M_INST | M_INIT | M_STEP) ? fmi2Error : fmi2OK;
    for (i = 0; i < nvr; i++) {
        double v = (double)value[i];
        if (set_values(c, vr + i, 1, &v, 1, "fmi2SetInteger") != fmi2OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (bad(c, "fmi2SetBoolean", M_INST | M_INIT | M_STEP)) return fmi2Error;
    if (nvr) { ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2SetBoolean: no Boolean variables"); return fmi2Error; }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    if (bad(c, "fmi2SetString", M_INST | M_INIT | M_STEP)) return fmi2Error;
    if (nvr) { ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2SetString: no String variables"); return fmi2Error; }
    return fmi2OK;
}

/* FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    DSInstance *d;
    if (bad(c, "fmi2GetFMUstate", M_INST | M_INIT | M_STEP | M_TERM)) return fmi2Error;
    d = ((Comp *)c)->ds;
    if (!FMUstate) return fmi2Error;
    if (*FMUstate) { ds_state_update(d, *FMUstate); return fmi2OK; }
    *FMUstate = ds_state_alloc_copy(d);
    return *FMUstate ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    if (bad(c, "fmi2SetFMUstate", M_INST | M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    return ds_state_restore(((Comp *)c)->ds, FMUstate) == DS_OK ? fmi2OK : fmi2Error;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    if (!c) return fmi2Error;
    if (FMUstate) { ds_state_free(*FMUstate); *FMUstate = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    (void)FMUstate;
    if (bad(c, "fmi2SerializedFMUstateSize", M_INST | M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    *size = ds_state_size(((Comp *)c)->ds);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size) {
    if (bad(c, "fmi2SerializeFMUstate", M_INST | M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    return ds_state_serialize(((Comp *)c)->ds, FMUstate, (unsigned char *)serializedState, size) == DS_OK ? fmi2OK : fmi2Error;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate *FMUstate) {
    if (bad(c, "fmi2DeSerializeFMUstate", M_INST | M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    *FMUstate = ds_state_deserialize(((Comp *)c)->ds, (const unsigned char *)serializedState, size);
    return *FMUstate ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    if (c && ((Comp *)c)->ds) ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2GetDirectionalDerivative: not provided");
    return fmi2Error;
}

/* Model Exchange: not supported */
#define NOT_ME(fn) ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", fn ": Model Exchange is not supported")
fmi2Status fmi2EnterEventMode(fmi2Component c) { if (!c) return fmi2Error; NOT_ME("fmi2EnterEventMode"); return fmi2Error; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) { (void)e; if (!c) return fmi2Error; NOT_ME("fmi2NewDiscreteStates"); return fmi2Error; }
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { if (!c) return fmi2Error; NOT_ME("fmi2EnterContinuousTimeMode"); return fmi2Error; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean nos, fmi2Boolean *e, fmi2Boolean *t) { (void)nos; (void)e; (void)t; if (!c) return fmi2Error; NOT_ME("fmi2CompletedIntegratorStep"); return fmi2Error; }
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) { (void)time; if (!c) return fmi2Error; NOT_ME("fmi2SetTime"); return fmi2Error; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) { (void)x; (void)nx; if (!c) return fmi2Error; NOT_ME("fmi2SetContinuousStates"); return fmi2Error; }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real der[], size_t nx) { (void)der; (void)nx; if (!c) return fmi2Error; NOT_ME("fmi2GetDerivatives"); return fmi2Error; }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real ev[], size_t ni) { (void)ev; (void)ni; if (!c) return fmi2Error; NOT_ME("fmi2GetEventIndicators"); return fmi2Error; }
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) { (void)x; (void)nx; if (!c) return fmi2Error; NOT_ME("fmi2GetContinuousStates"); return fmi2Error; }
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) { (void)x; (void)nx; if (!c) return fmi2Error; NOT_ME("fmi2GetNominalsOfContinuousStates"); return fmi2Error; }

/* Co-Simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c && ((Comp *)c)->ds) ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    if (c && ((Comp *)c)->ds) ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2GetRealOutputDerivatives: not supported");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    DSInstance *d;
    int r;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (bad(c, "fmi2DoStep", M_STEP)) return fmi2Error;
    d = ((Comp *)c)->ds;
    r = ds_do_step(d, currentCommunicationPoint, communicationStepSize);
    return r == DS_OK ? fmi2OK : r == DS_DISCARD ? fmi2Discard : fmi2Error;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    if (c && ((Comp *)c)->ds) ds_log(((Comp *)c)->ds, DS_ERROR, "logStatusError", "fmi2CancelStep: doStep never returns fmi2Pending");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) { (void)s; (void)value; (void)c; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (bad(c, "fmi2GetRealStatus", M_INIT | M_STEP | M_TERM | M_ERR)) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *value = ds_time(((Comp *)c)->ds); return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) { (void)c; (void)s; (void)value; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c;
    if (s == fmi2Terminated && value) { *value = fmi2False; return fmi2OK; }
    return fmi2Discard;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) { (void)c; (void)s; (void)value; return fmi2Discard; }
