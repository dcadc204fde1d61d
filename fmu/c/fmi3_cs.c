/* FMI 3.0 Co-Simulation layer of a model core (model_core.h): the drillstring and the controller.
 * Every entry point checks the instance and its state first; wrong-state calls and invalid
 * arguments return fmi3Error with a logged reason and change nothing. A failure of the model
 * itself puts the instance in the Error state; an integrator failure in doStep returns fmi3Discard
 * with the state rolled back to the start of the step. resourcePath is a native path (passed on
 * as it is). The instantiationToken is checked against DS_SOURCE_ID (ds_config.h) and the
 * identity of the resources (ds_check_token). The independent variable time (value reference 0)
 * is readable with fmi3GetFloat64; Get/Set of zero variables of any type return fmi3OK. */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model_core.h"

#include "ds_config.h" /* generated at build time: #define DS_SOURCE_ID "..." */

typedef struct {
    DSInstance *ds;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logMessage;
} Inst;

static void log_adapter(void *env, const char *name, int status, const char *category, const char *msg) {
    Inst *k = (Inst *)env;
    (void)name;
    if (k && k->logMessage) k->logMessage(k->env, (fmi3Status)status, category, msg);
}

#define M_INST (1 << DS_MODE_INSTANTIATED)
#define M_INIT (1 << DS_MODE_INIT)
#define M_STEP (1 << DS_MODE_STEP)
#define M_TERM (1 << DS_MODE_TERMINATED)
#define M_ERR (1 << DS_MODE_ERROR)
#define M_ANY (M_INST | M_INIT | M_STEP | M_TERM | M_ERR)

static const char *mode_name(int m) {
    static const char *names[] = {"Instantiated", "InitializationMode", "StepMode", "Terminated", "Error"};
    return (m >= 0 && m <= 4) ? names[m] : "unknown";
}

static int bad(fmi3Instance c, const char *fn, int mask) {
    Inst *k = (Inst *)c;
    int m;
    if (!k || !k->ds) return 1;
    m = ds_mode(k->ds);
    if (!((1 << m) & mask)) {
        ds_log(k->ds, DS_ERROR, "logStatusError", "%s: not allowed in state %s", fn, mode_name(m));
        return 1;
    }
    return 0;
}

static fmi3Status unsupported(fmi3Instance c, const char *fn) {
    Inst *k = (Inst *)c;
    if (k && k->ds) ds_log(k->ds, DS_ERROR, "logStatusError", "%s: not supported by this Co-Simulation FMU", fn);
    return fmi3Error;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    (void)nCategories; (void)categories;
    if (bad(instance, "fmi3SetDebugLogging", M_ANY)) return fmi3Error;
    ds_set_logging(((Inst *)instance)->ds, loggingOn);
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                          fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Model Exchange is not supported");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                               fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Scheduled Execution is not supported");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
                                         fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Inst *k;
    (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables; (void)intermediateUpdate;
    if (!instanceName || !instanceName[0]) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "fmi3InstantiateCoSimulation: missing instance name");
        return NULL;
    }
    if (eventModeUsed || nRequiredIntermediateVariables > 0) {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                                   "fmi3InstantiateCoSimulation: event mode and intermediate variables are not supported");
        return NULL;
    }
    k = (Inst *)calloc(1, sizeof(Inst));
    if (!k) return NULL;
    k->env = instanceEnvironment;
    k->logMessage = logMessage;
    k->ds = ds_new(instanceName, resourcePath, log_adapter, k, loggingOn);
    if (!k->ds) { free(k); return NULL; }
    if (ds_check_token(k->ds, instantiationToken, DS_SOURCE_ID) != DS_OK) { ds_free(k->ds); free(k); return NULL; }
    return k;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Inst *k = (Inst *)instance;
    if (!k) return;
    ds_free(k->ds);
    free(k);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)stopTimeDefined; (void)stopTime;
    if (bad(instance, "fmi3EnterInitializationMode", M_INST)) return fmi3Error;
    ds_setup(((Inst *)instance)->ds, startTime, toleranceDefined, tolerance);
    ds_set_mode(((Inst *)instance)->ds, DS_MODE_INIT);
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    DSInstance *d;
    if (bad(instance, "fmi3ExitInitializationMode", M_INIT)) return fmi3Error;
    d = ((Inst *)instance)->ds;
    if (ds_exit_init(d) != DS_OK) return fmi3Error;
    ds_set_mode(d, DS_MODE_STEP);
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (bad(instance, "fmi3Terminate", M_INIT | M_STEP)) return fmi3Error;
    ds_set_mode(((Inst *)instance)->ds, DS_MODE_TERMINATED);
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    if (bad(instance, "fmi3Reset", M_ANY)) return fmi3Error;
    ds_reset(((Inst *)instance)->ds);
    return fmi3OK;
}

static fmi3Status get_values(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, double *out, int integer, const char *fn) {
    DSInstance *d;
    size_t i;
    if (bad(c, fn, M_INIT | M_STEP | M_TERM | M_ERR)) return fmi3Error;
    d = ((Inst *)c)->ds;
    if (nvr > 0 && (!vr || !out)) { ds_log(d, DS_ERROR, "logStatusError", "%s: null array", fn); return fmi3Error; }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 0 && !integer) { out[i] = ds_time(d); continue; } /* the independent variable time */
        if (!ds_is_valid_vr(d, vr[i], integer)) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: value reference %u is not a %s variable", fn, vr[i], integer ? "Int32" : "Float64");
            return fmi3Error;
        }
        if (ds_get(d, vr[i], out + i) != DS_OK) return fmi3Error;
    }
    return fmi3OK;
}

static fmi3Status set_values(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const double *val, int integer, const char *fn) {
    DSInstance *d;
    size_t i;
    if (bad(c, fn, M_INST | M_INIT | M_STEP)) return fmi3Error;
    d = ((Inst *)c)->ds;
    if (nvr > 0 && (!vr || !val)) { ds_log(d, DS_ERROR, "logStatusError", "%s: null array", fn); return fmi3Error; }
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 0 && !integer) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: time (value reference 0) is the independent variable; cannot be set", fn);
            return fmi3Error;
        }
        if (!ds_is_valid_vr(d, vr[i], integer)) {
            ds_log(d, DS_ERROR, "logStatusError", "%s: value reference %u is not a %s variable", fn, vr[i], integer ? "Int32" : "Float64");
            return fmi3Error;
        }
        if (ds_set(d, vr[i], val[i]) != DS_OK) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
    (void)nValueReferences;
    if (nValues != nValueReferences) return unsupported(instance, "fmi3GetFloat64 with arrays");
    return get_values(instance, valueReferences, nValueReferences, values, 0, "fmi3GetFloat64");
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
    (void)nValueReferences;
    if (nValues != nValueReferences) return unsupported(instance, "fmi3SetFloat64 with arrays");
    return set_values(instance, valueReferences, nValueReferences, values, 0, "fmi3SetFloat64");
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
    size_t i;
    double v;
    if (nValues != nValueReferences) return unsupported(instance, "fmi3GetInt32 with arrays");
    if (nValueReferences == 0) return bad(instance, "fmi3GetInt32", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    for (i = 0; i < nValueReferences; i++) {
        if (get_values(instance, valueReferences + i, 1, &v, 1, "fmi3GetInt32") != fmi3OK) return fmi3Error;
        values[i] = (fmi3Int32)v;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues) {
    size_t i;
    if (nValues != nValueReferences) return unsupported(instance, "fmi3SetInt32 with arrays");
    if (nValueReferences == 0) return bad(instance, "fmi3SetInt32", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    for (i = 0; i < nValueReferences; i++) {
        double v = (double)values[i];
        if (set_values(instance, valueReferences + i, 1, &v, 1, "fmi3SetInt32") != fmi3OK) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    DSInstance *d;
    if (bad(instance, "fmi3GetFMUState", M_INST | M_INIT | M_STEP | M_TERM)) return fmi3Error;
    d = ((Inst *)instance)->ds;
    if (!FMUState) return fmi3Error;
    if (*FMUState) { ds_state_update(d, *FMUState); return fmi3OK; }
    *FMUState = ds_state_alloc_copy(d);
    return *FMUState ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    if (bad(instance, "fmi3SetFMUState", M_ANY)) return fmi3Error;
    return ds_state_restore(((Inst *)instance)->ds, FMUState) == DS_OK ? fmi3OK : fmi3Error;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    if (!instance) return fmi3Error;
    if (FMUState) { ds_state_free(*FMUState); *FMUState = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)FMUState;
    if (bad(instance, "fmi3SerializedFMUStateSize", M_ANY)) return fmi3Error;
    *size = ds_state_size(((Inst *)instance)->ds);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[], size_t size) {
    if (bad(instance, "fmi3SerializeFMUState", M_ANY)) return fmi3Error;
    return ds_state_serialize(((Inst *)instance)->ds, FMUState, (unsigned char *)serializedState, size) == DS_OK ? fmi3OK : fmi3Error;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size, fmi3FMUState *FMUState) {
    if (bad(instance, "fmi3DeserializeFMUState", M_ANY)) return fmi3Error;
    *FMUState = ds_state_deserialize(((Inst *)instance)->ds, (const unsigned char *)serializedState, size);
    return *FMUState ? fmi3OK : fmi3Error;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    if (bad(instance, "fmi3EnterStepMode", M_STEP)) return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    DSInstance *d;
    int r;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (bad(instance, "fmi3DoStep", M_STEP)) return fmi3Error;
    d = ((Inst *)instance)->ds;
    r = ds_do_step(d, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = ds_time(d);
    return r == DS_OK ? fmi3OK : r == DS_DISCARD ? fmi3Discard : fmi3Error;
}

/* ---- not supported by a Co-Simulation-only FMU without events (generated stubs) ---- */
fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EnterEventMode");
}

fmi3Status fmi3GetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float32 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetFloat32", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetFloat32");
}

fmi3Status fmi3GetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int8 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetInt8", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetInt8");
}

fmi3Status fmi3GetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt8 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetUInt8", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetUInt8");
}

fmi3Status fmi3GetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int16 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetInt16", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetInt16");
}

fmi3Status fmi3GetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt16 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetUInt16", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetUInt16");
}

fmi3Status fmi3GetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt32 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetUInt32", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetUInt32");
}

fmi3Status fmi3GetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Int64 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetInt64", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetInt64");
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetUInt64", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetUInt64");
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Boolean values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetBoolean", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetBoolean");
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3String values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetString", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetString");
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3GetBinary", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetBinary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Clock values[]) {
    (void)valueReferences; (void)values;
    if (nValueReferences == 0) return bad(instance, "fmi3GetClock", M_INIT | M_STEP | M_TERM | M_ERR) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3GetClock");
}

fmi3Status fmi3SetFloat32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float32 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetFloat32", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetFloat32");
}

fmi3Status fmi3SetInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int8 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetInt8", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetInt8");
}

fmi3Status fmi3SetUInt8(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt8 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetUInt8", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetUInt8");
}

fmi3Status fmi3SetInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int16 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetInt16", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetInt16");
}

fmi3Status fmi3SetUInt16(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt16 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetUInt16", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetUInt16");
}

fmi3Status fmi3SetUInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt32 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetUInt32", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetUInt32");
}

fmi3Status fmi3SetInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int64 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetInt64", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetInt64");
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetUInt64", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetUInt64");
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Boolean values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetBoolean", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetBoolean");
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3String values[], size_t nValues) {
    (void)valueReferences; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetString", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetString");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (nValueReferences == 0) return bad(instance, "fmi3SetBinary", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetBinary");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Clock values[]) {
    (void)valueReferences; (void)values;
    if (nValueReferences == 0) return bad(instance, "fmi3SetClock", M_INST | M_INIT | M_STEP) ? fmi3Error : fmi3OK;
    return unsupported(instance, "fmi3SetClock");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t* nDependencies) {
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[], fmi3ValueReference independents[], size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EnterConfigurationMode");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3ExitConfigurationMode");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)intervals; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return unsupported(instance, "fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3Float64 shifts[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)shifts;
    return unsupported(instance, "fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 intervals[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)intervals;
    return unsupported(instance, "fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Float64 shifts[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)shifts;
    return unsupported(instance, "fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)nValueReferences;
    (void)valueReferences; (void)counters; (void)resolutions;
    return unsupported(instance, "fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate, fmi3Boolean* terminateSimulation, fmi3Boolean* nominalsOfContinuousStatesChanged, fmi3Boolean* valuesOfContinuousStatesChanged, fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return unsupported(instance, "fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    
    return unsupported(instance, "fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint, fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return unsupported(instance, "fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    (void)time;
    return unsupported(instance, "fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[], size_t nContinuousStates) {
    (void)derivatives; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators) {
    (void)eventIndicators; (void)nEventIndicators;
    return unsupported(instance, "fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates) {
    (void)continuousStates; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nContinuousStates) {
    (void)nominals; (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators) {
    (void)nEventIndicators;
    return unsupported(instance, "fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates) {
    (void)nContinuousStates;
    return unsupported(instance, "fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)nValueReferences;
    (void)valueReferences; (void)orders; (void)values; (void)nValues;
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return unsupported(instance, "fmi3ActivateModelPartition");
}
