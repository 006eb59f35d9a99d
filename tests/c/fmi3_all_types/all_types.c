/* The bench's FMI 3.0 Co-Simulation test FMU (modelDescription.xml beside it): a variable of
 * every type, arrays, FMU states (serializable) and a Discard mode. Deterministic dynamics,
 * n = number of completed steps, t = time:
 *   x      += h (k u_f64 + 1)                      (explicit Euler, exact for constant input)
 *   y_f32   = (float)x * 0.5f + u_f32               (in float)
 *   y_<int> = u_<int> + n, wrapped to the type      (Int8 ... UInt64, the C conversion)
 *   y_bool  = u_bool xor (n odd)
 *   y_str   = label ":" u_str ":" n
 *   y_bin   = u_bin reversed, then the byte n mod 256
 *   y_mat[i][j] = (i + 1) u_vec[j] + offsets[j] + t (row-major, 2 x 3)
 *   y_mode  = u_mode mod 3 + 1
 *   steps   = n
 * discard_at >= 0: the step that would pass it ends there with fmi3Discard, lastSuccessfulTime
 * = discard_at (and x integrated up to it), terminateSimulation true; a step longer than
 * max_step is discarded without a move (lastSuccessfulTime = its start, not terminated: a master
 * may retry it shorter). Every misuse returns fmi3Error with a message. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define TOKEN "{a6e1f3c0-3b7d-4e0a-9d51-fmi3alltypes}"
#define TEXT 64

typedef enum { INSTANTIATED, INIT, STEP, TERMINATED } Mode;

typedef struct {
    /* plain data only: an FMU state is a copy of this struct */
    Mode mode;
    double time, k, discard_at, max_step, x;
    char label[TEXT], u_str[TEXT];
    int16_t offsets[3];
    double u_f64, u_vec[3];
    float u_f32;
    int8_t u_i8;
    uint8_t u_u8;
    int16_t u_i16;
    uint16_t u_u16;
    int32_t u_i32;
    uint32_t u_u32;
    int64_t u_i64, u_mode;
    uint64_t u_u64;
    bool u_bool;
    uint8_t u_bin[32];
    size_t u_bin_len;
    int32_t n;
} Data;

typedef struct {
    Data d;
    char name[TEXT];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
    char y_str[3 * TEXT];
    uint8_t y_bin[33];
} Instance;

#define STATE_MAGIC 0x33494d46u /* "FMI3" */

static fmi3Status fail(Instance *c, const char *message) {
    if (c != NULL && c->log != NULL) c->log(c->env, fmi3Error, "logStatusError", message);
    return fmi3Error;
}

static fmi3Status failf(Instance *c, const char *what, fmi3ValueReference vr) {
    char text[160];
    snprintf(text, sizeof text, "%s is not allowed for value reference %u.", what, vr);
    return fail(c, text);
}

static void start_values(Data *d) {
    memset(d, 0, sizeof *d);
    d->mode = INSTANTIATED;
    d->k = 2.0;
    d->discard_at = -1.0;
    d->max_step = 1e300;
    strcpy(d->label, "abc");
    d->offsets[0] = 1; d->offsets[1] = -2; d->offsets[2] = 3;
    d->u_f64 = 0.5; d->u_f32 = 0.25f;
    d->u_i8 = -100; d->u_u8 = 250; d->u_i16 = -32000; d->u_u16 = 65530;
    d->u_i32 = -2147483600; d->u_u32 = 4294967200u;
    d->u_i64 = INT64_MIN + 8; d->u_u64 = 18446744073709551500ull;
    d->u_bool = true;
    strcpy(d->u_str, "in");
    d->u_bin[0] = 0x0a; d->u_bin[1] = 0x0b; d->u_bin[2] = 0x0c; d->u_bin_len = 3;
    d->u_vec[0] = 1; d->u_vec[1] = 2; d->u_vec[2] = 3;
    d->u_mode = 2;
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    (void)loggingOn; (void)nCategories; (void)categories;
    return instance == NULL ? fmi3Error : fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Model Exchange is not supported.");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *c;
    (void)resourcePath; (void)visible; (void)loggingOn; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (instantiationToken == NULL || strcmp(instantiationToken, TOKEN) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "The instantiationToken does not match " TOKEN ".");
        return NULL;
    }
    if (eventModeUsed) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Event mode is not supported.");
        return NULL;
    }
    c = (Instance *)calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    snprintf(c->name, sizeof c->name, "%s", instanceName ? instanceName : "");
    c->env = instanceEnvironment;
    c->log = logMessage;
    start_values(&c->d);
    return c;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", "Scheduled Execution is not supported.");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *c = (Instance *)instance;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (c == NULL) return fmi3Error;
    if (c->d.mode != INSTANTIATED) return fail(c, "fmi3EnterInitializationMode: not in Instantiated.");
    c->d.time = startTime;
    c->d.mode = INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (c == NULL) return fmi3Error;
    if (c->d.mode != INIT) return fail(c, "fmi3ExitInitializationMode: not in Initialization Mode.");
    c->d.mode = STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    return fail((Instance *)instance, "fmi3EnterEventMode: no event mode.");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (c == NULL) return fmi3Error;
    c->d.mode = TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *c = (Instance *)instance;
    if (c == NULL) return fmi3Error;
    start_values(&c->d);
    return fmi3OK;
}

/* ---- getters and setters: one switch per type, values in order, arrays row-major ---- */

#define CHECK_GET(c, what)                                                            \
    if ((c) == NULL) return fmi3Error;                                                \
    if ((c)->d.mode == INSTANTIATED) return fail((c), what ": not before initialization.")

#define SCALAR_GETTER(Name, T, CASES)                                                 \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[],    \
                             size_t nvr, T values[], size_t nValues) {                \
        Instance *c = (Instance *)instance;                                           \
        const Data *d;                                                                \
        size_t i;                                                                     \
        CHECK_GET(c, "fmi3Get" #Name);                                                \
        d = &c->d;                                                                    \
        if (nValues != nvr) return fail(c, "fmi3Get" #Name ": nValues != nValueReferences."); \
        for (i = 0; i < nvr; i++) {                                                   \
            switch (vr[i]) {                                                          \
                CASES                                                                 \
                default: return failf(c, "fmi3Get" #Name, vr[i]);                     \
            }                                                                         \
        }                                                                             \
        (void)d;                                                                      \
        return fmi3OK;                                                                \
    }

#define SCALAR_SETTER(Name, T, CASES)                                                 \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[],    \
                             size_t nvr, const T values[], size_t nValues) {          \
        Instance *c = (Instance *)instance;                                           \
        Data *d;                                                                      \
        size_t i;                                                                     \
        if (c == NULL) return fmi3Error;                                              \
        d = &c->d;                                                                    \
        if (nValues != nvr) return fail(c, "fmi3Set" #Name ": nValues != nValueReferences."); \
        for (i = 0; i < nvr; i++) {                                                   \
            switch (vr[i]) {                                                          \
                CASES                                                                 \
                default: return failf(c, "fmi3Set" #Name, vr[i]);                     \
            }                                                                         \
        }                                                                             \
        return fmi3OK;                                                                \
    }

#define INPUT(vr, field) case vr: values[i] = d->field; break;
#define SET_INPUT(vr, field) case vr: d->field = values[i]; break;

SCALAR_GETTER(Float32, fmi3Float32,
    INPUT(11, u_f32)
    case 31: values[i] = (float)d->x * 0.5f + d->u_f32; break;)
SCALAR_SETTER(Float32, fmi3Float32, SET_INPUT(11, u_f32))

SCALAR_GETTER(Int8, fmi3Int8, INPUT(12, u_i8) case 32: values[i] = (int8_t)(d->u_i8 + d->n); break;)
SCALAR_SETTER(Int8, fmi3Int8, SET_INPUT(12, u_i8))
SCALAR_GETTER(UInt8, fmi3UInt8, INPUT(13, u_u8) case 33: values[i] = (uint8_t)(d->u_u8 + d->n); break;)
SCALAR_SETTER(UInt8, fmi3UInt8, SET_INPUT(13, u_u8))
SCALAR_GETTER(UInt16, fmi3UInt16, INPUT(15, u_u16) case 35: values[i] = (uint16_t)(d->u_u16 + d->n); break;)
SCALAR_SETTER(UInt16, fmi3UInt16, SET_INPUT(15, u_u16))
SCALAR_GETTER(Int32, fmi3Int32,
    INPUT(16, u_i32)
    case 36: values[i] = (int32_t)((uint32_t)d->u_i32 + (uint32_t)d->n); break;
    case 45: values[i] = d->n; break;)
SCALAR_SETTER(Int32, fmi3Int32, SET_INPUT(16, u_i32))
SCALAR_GETTER(UInt32, fmi3UInt32, INPUT(17, u_u32) case 37: values[i] = d->u_u32 + (uint32_t)d->n; break;)
SCALAR_SETTER(UInt32, fmi3UInt32, SET_INPUT(17, u_u32))
SCALAR_GETTER(Int64, fmi3Int64,
    INPUT(18, u_i64)
    INPUT(24, u_mode)
    case 38: values[i] = (int64_t)((uint64_t)d->u_i64 + (uint64_t)d->n); break;
    case 44: values[i] = d->u_mode % 3 + 1; break;)
SCALAR_SETTER(Int64, fmi3Int64,
    SET_INPUT(18, u_i64)
    case 24:
        if (values[i] < 1 || values[i] > 3) return fail(c, "fmi3SetInt64: u_mode must be 1, 2 or 3.");
        d->u_mode = values[i]; break;)
SCALAR_GETTER(UInt64, fmi3UInt64, INPUT(19, u_u64) case 39: values[i] = d->u_u64 + (uint64_t)d->n; break;)
SCALAR_SETTER(UInt64, fmi3UInt64, SET_INPUT(19, u_u64))

/* Int16 has the array parameter `offsets` [3]. */
fmi3Status fmi3GetInt16(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int16 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i, k = 0;
    CHECK_GET(c, "fmi3GetInt16");
    for (i = 0; i < nvr; i++) {
        size_t need = vr[i] == 4 ? 3 : 1;
        if (k + need > nValues) return fail(c, "fmi3GetInt16: nValues too small.");
        switch (vr[i]) {
            case 4: memcpy(&values[k], c->d.offsets, sizeof c->d.offsets); break;
            case 14: values[k] = c->d.u_i16; break;
            case 34: values[k] = (int16_t)(c->d.u_i16 + c->d.n); break;
            default: return failf(c, "fmi3GetInt16", vr[i]);
        }
        k += need;
    }
    return k == nValues ? fmi3OK : fail(c, "fmi3GetInt16: nValues too large.");
}

fmi3Status fmi3SetInt16(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int16 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i, k = 0;
    if (c == NULL) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        size_t need = vr[i] == 4 ? 3 : 1;
        if (k + need > nValues) return fail(c, "fmi3SetInt16: nValues too small.");
        switch (vr[i]) {
            case 4:
                if (c->d.mode != INSTANTIATED && c->d.mode != INIT)
                    return fail(c, "fmi3SetInt16: offsets is fixed after initialization.");
                memcpy(c->d.offsets, &values[k], sizeof c->d.offsets);
                break;
            case 14: c->d.u_i16 = values[k]; break;
            default: return failf(c, "fmi3SetInt16", vr[i]);
        }
        k += need;
    }
    return k == nValues ? fmi3OK : fail(c, "fmi3SetInt16: nValues too large.");
}

/* Float64 has the arrays u_vec [3] (input) and y_mat [2, 3] (output). */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i, k = 0, j;
    if (c == NULL) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        size_t need = vr[i] == 23 ? 3 : vr[i] == 43 ? 6 : 1;
        if (k + need > nValues) return fail(c, "fmi3GetFloat64: nValues too small.");
        switch (vr[i]) {
            case 0: values[k] = c->d.time; break;
            case 1: values[k] = c->d.k; break;
            case 2: values[k] = c->d.discard_at; break;
            case 5: values[k] = c->d.max_step; break;
            case 10: values[k] = c->d.u_f64; break;
            case 23: memcpy(&values[k], c->d.u_vec, sizeof c->d.u_vec); break;
            case 30: values[k] = c->d.x; break;
            case 43:
                for (j = 0; j < 6; j++)
                    values[k + j] = (double)(j / 3 + 1) * c->d.u_vec[j % 3] + c->d.offsets[j % 3] + c->d.time;
                break;
            default: return failf(c, "fmi3GetFloat64", vr[i]);
        }
        k += need;
    }
    return k == nValues ? fmi3OK : fail(c, "fmi3GetFloat64: nValues too large.");
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i, k = 0;
    if (c == NULL) return fmi3Error;
    for (i = 0; i < nvr; i++) {
        size_t need = vr[i] == 23 ? 3 : 1;
        if (k + need > nValues) return fail(c, "fmi3SetFloat64: nValues too small.");
        switch (vr[i]) {
            case 1:
            case 2:
            case 5:
                if (c->d.mode != INSTANTIATED && c->d.mode != INIT)
                    return failf(c, "fmi3SetFloat64 after initialization", vr[i]);
                if (vr[i] == 1) c->d.k = values[k];
                else if (vr[i] == 2) c->d.discard_at = values[k];
                else c->d.max_step = values[k];
                break;
            case 10: c->d.u_f64 = values[k]; break;
            case 23: memcpy(c->d.u_vec, &values[k], sizeof c->d.u_vec); break;
            default: return failf(c, "fmi3SetFloat64", vr[i]);
        }
        k += need;
    }
    return k == nValues ? fmi3OK : fail(c, "fmi3SetFloat64: nValues too large.");
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_GET(c, "fmi3GetBoolean");
    if (nValues != nvr) return fail(c, "fmi3GetBoolean: nValues != nValueReferences.");
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 20: values[i] = c->d.u_bool; break;
            case 40: values[i] = c->d.u_bool != (c->d.n % 2 == 1); break;
            default: return failf(c, "fmi3GetBoolean", vr[i]);
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    if (c == NULL) return fmi3Error;
    if (nValues != nvr) return fail(c, "fmi3SetBoolean: nValues != nValueReferences.");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 20) return failf(c, "fmi3SetBoolean", vr[i]);
        c->d.u_bool = values[i];
    }
    return fmi3OK;
}

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    CHECK_GET(c, "fmi3GetString");
    if (nValues != nvr) return fail(c, "fmi3GetString: nValues != nValueReferences.");
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 3: values[i] = c->d.label; break;
            case 21: values[i] = c->d.u_str; break;
            case 41:
                snprintf(c->y_str, sizeof c->y_str, "%s:%s:%d", c->d.label, c->d.u_str, (int)c->d.n);
                values[i] = c->y_str;
                break;
            default: return failf(c, "fmi3GetString", vr[i]);
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    if (c == NULL) return fmi3Error;
    if (nValues != nvr) return fail(c, "fmi3SetString: nValues != nValueReferences.");
    for (i = 0; i < nvr; i++) {
        char *target = vr[i] == 3 ? c->d.label : vr[i] == 21 ? c->d.u_str : NULL;
        if (target == NULL) return failf(c, "fmi3SetString", vr[i]);
        if (values[i] == NULL || strlen(values[i]) >= TEXT) return fail(c, "fmi3SetString: NULL or longer than 63 bytes.");
        strcpy(target, values[i]);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i, j;
    CHECK_GET(c, "fmi3GetBinary");
    if (nValues != nvr) return fail(c, "fmi3GetBinary: nValues != nValueReferences.");
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 22: values[i] = c->d.u_bin; valueSizes[i] = c->d.u_bin_len; break;
            case 42:
                for (j = 0; j < c->d.u_bin_len; j++) c->y_bin[j] = c->d.u_bin[c->d.u_bin_len - 1 - j];
                c->y_bin[c->d.u_bin_len] = (uint8_t)(c->d.n & 0xff);
                values[i] = c->y_bin;
                valueSizes[i] = c->d.u_bin_len + 1;
                break;
            default: return failf(c, "fmi3GetBinary", vr[i]);
        }
    }
    return fmi3OK;
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    Instance *c = (Instance *)instance;
    size_t i;
    if (c == NULL) return fmi3Error;
    if (nValues != nvr) return fail(c, "fmi3SetBinary: nValues != nValueReferences.");
    for (i = 0; i < nvr; i++) {
        if (vr[i] != 22) return failf(c, "fmi3SetBinary", vr[i]);
        if (valueSizes[i] > sizeof c->d.u_bin) return fail(c, "fmi3SetBinary: u_bin holds at most 32 bytes (maxSize).");
        if (valueSizes[i] > 0) memcpy(c->d.u_bin, values[i], valueSizes[i]);
        c->d.u_bin_len = valueSizes[i];
    }
    return fmi3OK;
}

/* ---- stepping ---- */

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *c = (Instance *)instance;
    double h = communicationStepSize, end;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (c == NULL) return fmi3Error;
    if (c->d.mode != STEP) return fail(c, "fmi3DoStep: not in Step Mode.");
    if (fabs(currentCommunicationPoint - c->d.time) > 1e-9 * (1.0 + fabs(c->d.time)))
        return fail(c, "fmi3DoStep: currentCommunicationPoint is not the FMU's time.");
    if (!(h > 0)) return fail(c, "fmi3DoStep: communicationStepSize must be > 0.");
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    end = currentCommunicationPoint + h;
    if (h > c->d.max_step * (1 + 1e-12)) {
        *lastSuccessfulTime = c->d.time;
        if (c->log) c->log(c->env, fmi3Discard, "logStatusDiscard", "step longer than max_step: discarded.");
        return fmi3Discard;
    }
    if (c->d.discard_at >= 0 && end > c->d.discard_at + 1e-12) {
        double reached = c->d.discard_at > c->d.time ? c->d.discard_at : c->d.time;
        c->d.x += (reached - c->d.time) * (c->d.k * c->d.u_f64 + 1.0);
        c->d.time = reached;
        *lastSuccessfulTime = reached;
        *terminateSimulation = fmi3True;
        if (c->log) c->log(c->env, fmi3Discard, "logStatusDiscard", "discard_at reached: the step is discarded.");
        return fmi3Discard;
    }
    c->d.x += h * (c->d.k * c->d.u_f64 + 1.0);
    c->d.time = end;
    c->d.n += 1;
    *lastSuccessfulTime = end;
    return fmi3OK;
}

/* ---- FMU state: a copy of the plain data; serialized as magic + the struct ---- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    Instance *c = (Instance *)instance;
    if (c == NULL || FMUState == NULL) return fmi3Error;
    if (*FMUState == NULL) {
        *FMUState = malloc(sizeof(Data));
        if (*FMUState == NULL) return fail(c, "fmi3GetFMUState: out of memory.");
    }
    memcpy(*FMUState, &c->d, sizeof(Data));
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    Instance *c = (Instance *)instance;
    if (c == NULL) return fmi3Error;
    if (FMUState == NULL) return fail(c, "fmi3SetFMUState: NULL state.");
    memcpy(&c->d, FMUState, sizeof(Data));
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    (void)instance;
    if (FMUState != NULL) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    (void)instance; (void)FMUState;
    *size = sizeof(unsigned) + sizeof(Data);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
    Instance *c = (Instance *)instance;
    unsigned magic = STATE_MAGIC;
    if (size != sizeof magic + sizeof(Data) || FMUState == NULL) return fail(c, "fmi3SerializeFMUState: wrong size.");
    memcpy(serializedState, &magic, sizeof magic);
    memcpy(serializedState + sizeof magic, FMUState, sizeof(Data));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
    Instance *c = (Instance *)instance;
    unsigned magic;
    if (size != sizeof magic + sizeof(Data)) return fail(c, "fmi3DeserializeFMUState: wrong size.");
    memcpy(&magic, serializedState, sizeof magic);
    if (magic != STATE_MAGIC) return fail(c, "fmi3DeserializeFMUState: not a state of this FMU.");
    if (*FMUState == NULL) *FMUState = malloc(sizeof(Data));
    if (*FMUState == NULL) return fail(c, "fmi3DeserializeFMUState: out of memory.");
    memcpy(*FMUState, serializedState + sizeof magic, sizeof(Data));
    return fmi3OK;
}

/* ---- not supported: fmi3Error with a message ---- */

#define UNSUPPORTED(name) return fail((Instance *)instance, #name " is not supported.")

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values; UNSUPPORTED(fmi3GetClock);
}
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)nvr; (void)values; UNSUPPORTED(fmi3SetClock);
}
fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference, size_t *nDependencies) {
    (void)valueReference; (void)nDependencies; UNSUPPORTED(fmi3GetNumberOfVariableDependencies);
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies; UNSUPPORTED(fmi3GetVariableDependencies);
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                        size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity; UNSUPPORTED(fmi3GetDirectionalDerivative);
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity;
    (void)nSensitivity; UNSUPPORTED(fmi3GetAdjointDerivative);
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { UNSUPPORTED(fmi3EnterConfigurationMode); }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { UNSUPPORTED(fmi3ExitConfigurationMode); }
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers; UNSUPPORTED(fmi3GetIntervalDecimal);
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers; UNSUPPORTED(fmi3GetIntervalFraction);
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts; UNSUPPORTED(fmi3GetShiftDecimal);
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; UNSUPPORTED(fmi3GetShiftFraction);
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals; UNSUPPORTED(fmi3SetIntervalDecimal);
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; UNSUPPORTED(fmi3SetIntervalFraction);
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts; UNSUPPORTED(fmi3SetShiftDecimal);
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; UNSUPPORTED(fmi3SetShiftFraction);
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) { UNSUPPORTED(fmi3EvaluateDiscreteStates); }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    UNSUPPORTED(fmi3UpdateDiscreteStates);
}
fmi3Status fmi3EnterStepMode(fmi3Instance instance) { UNSUPPORTED(fmi3EnterStepMode); }
fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues; UNSUPPORTED(fmi3GetOutputDerivatives);
}

/* Model Exchange functions (declared by fmi3Functions.h; a Co-Simulation-only FMU may stub them). */
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { UNSUPPORTED(fmi3EnterContinuousTimeMode); }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    UNSUPPORTED(fmi3CompletedIntegratorStep);
}
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)time; UNSUPPORTED(fmi3SetTime); }
fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    (void)x; (void)n; UNSUPPORTED(fmi3SetContinuousStates);
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 d[], size_t n) {
    (void)d; (void)n; UNSUPPORTED(fmi3GetContinuousStateDerivatives);
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 e[], size_t n) {
    (void)e; (void)n; UNSUPPORTED(fmi3GetEventIndicators);
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; UNSUPPORTED(fmi3GetContinuousStates);
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    (void)x; (void)n; UNSUPPORTED(fmi3GetNominalsOfContinuousStates);
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    (void)n; UNSUPPORTED(fmi3GetNumberOfEventIndicators);
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    (void)n; UNSUPPORTED(fmi3GetNumberOfContinuousStates);
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime; UNSUPPORTED(fmi3ActivateModelPartition);
}
