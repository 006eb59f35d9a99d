/* A small FMI 2.0 Co-Simulation FMU for the bench's importer tests, compiled by the tests
 * against the official FMI 2.0 headers (FMPy's copy, or the one beside this file).
 *
 * Variables (value reference: name, type, causality):
 *   0 x       Real    output  (state: x' = k*u, no feedthrough)
 *   1 u       Real    input
 *   2 k       Real    parameter (start 1)
 *   3 y       Real    output  (y = k*u + bias: direct feedthrough from u)
 *   4 discard_at  Real parameter: from this time on, fmi2DoStep returns fmi2Discard (terminated)
 *   5 max_step    Real parameter: steps larger than this are discarded (not terminated)
 *   6 nan_at      Real parameter: from this time on, y is NaN
 *   7 bias    Real    parameter
 *  10 counter Integer output  (steps done)
 *  11 n_in    Integer input   (added to counter at each step)
 *  20 flag    Boolean output  (counter is even)
 *  21 b_in    Boolean input
 *  22 b_out   Boolean output  (= b_in, feedthrough)
 *  30 label   String  parameter (start "hello")
 *  31 s_out   String  output  (label + ":" + counter)
 * Build options: -DTEST_GUID="\"{...}\"", -DOMIT_CANCEL_STEP (drops one required symbol),
 * -DNEEDS_NO_SET_PRIOR (as some tools' FMUs: a step with noSetFMUStatePriorToCurrentPoint =
 * false is kept pending for a possible state reset and the outputs do not move; true commits). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include "fmi2Functions.h"

#ifndef TEST_GUID
#define TEST_GUID "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
#endif

typedef struct {
    double x, u, k, y_unused, discard_at, max_step, nan_at, bias;
    int counter, n_in;
    int flag, b_in;
    char label[64];
    char s_out[96];
    double time;
    int terminated;
    double last_successful;
} Data;

typedef struct {
    Data d;
    fmi2CallbackFunctions cb;
    char name[64];
    int logging;
} Model;

static void say(Model *m, fmi2Status s, const char *cat, const char *msg, const char *detail) {
    if (m->cb.logger) m->cb.logger(m->cb.componentEnvironment, m->name, s, cat, msg, detail);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)n; (void)cats;
    ((Model *)c)->logging = on;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Model *m;
    (void)res; (void)visible;
    if (cb == NULL || cb->logger == NULL) return NULL;
    if (type != fmi2CoSimulation || guid == NULL || strcmp(guid, TEST_GUID) != 0) {
        cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                   "GUID mismatch: expected %s, got %s", TEST_GUID, guid ? guid : "(null)");
        return NULL;
    }
    m = (Model *)calloc(1, sizeof(Model));
    if (!m) return NULL;
    m->cb = *cb;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "");
    m->logging = logging;
    m->d.k = 1.0;
    m->d.discard_at = 1e300;
    m->d.max_step = 1e300;
    m->d.nan_at = 1e300;
    snprintf(m->d.label, sizeof m->d.label, "hello");
    say(m, fmi2OK, "logEvents", "instantiated %s", m->name);
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real start,
                               fmi2Boolean sd, fmi2Real stop) {
    (void)td; (void)tol; (void)sd; (void)stop;
    ((Model *)c)->d.time = start;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2OK; }

static double y_of(Data *d) {
    if (d->time >= d->nan_at) return NAN;
    return d->k * d->u + d->bias;
}

static double *real_ref(Data *d, fmi2ValueReference vr) {
    switch (vr) {
    case 0: return &d->x;
    case 1: return &d->u;
    case 2: return &d->k;
    case 4: return &d->discard_at;
    case 5: return &d->max_step;
    case 6: return &d->nan_at;
    case 7: return &d->bias;
    default: return NULL;
    }
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        double *p;
        if (vr[i] == 3) { v[i] = y_of(&m->d); continue; }
        p = real_ref(&m->d, vr[i]);
        if (!p) { say(m, fmi2Error, "logStatusError", "GetReal: bad value reference %s", "?"); return fmi2Error; }
        v[i] = *p;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        double *p = real_ref(&m->d, vr[i]);
        if (!p || vr[i] == 0) { say(m, fmi2Error, "logStatusError", "SetReal: value reference not settable%s", ""); return fmi2Error; }
        *p = v[i];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 10) v[i] = m->d.counter;
        else if (vr[i] == 11) v[i] = m->d.n_in;
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 11) m->d.n_in = v[i];
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 20) v[i] = (m->d.counter % 2) == 0;
        else if (vr[i] == 21 || vr[i] == 22) v[i] = m->d.b_in;
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 21) m->d.b_in = v[i] != 0;
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 30) v[i] = m->d.label;
        else if (vr[i] == 31) {
            snprintf(m->d.s_out, sizeof m->d.s_out, "%s:%d", m->d.label, m->d.counter);
            v[i] = m->d.s_out;
        } else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    Model *m = (Model *)c;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] == 30 && v[i]) snprintf(m->d.label, sizeof m->d.label, "%s", v[i]);
        else return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Model *m = (Model *)c;
    if (*s == NULL) *s = malloc(sizeof(Data));
    if (*s == NULL) return fmi2Error;
    memcpy(*s, &m->d, sizeof(Data));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    if (!s) return fmi2Error;
    memcpy(&((Model *)c)->d, s, sizeof(Data));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    if (s) { free(*s); *s = NULL; }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)c; (void)s;
    *size = sizeof(Data);
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    (void)c;
    if (size != sizeof(Data)) return fmi2Error;
    memcpy(b, s, size);
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    Model *m = (Model *)c;
    if (size != sizeof(Data)) { say(m, fmi2Error, "logStatusError", "bad serialized state size%s", ""); return fmi2Error; }
    if (*s == NULL) *s = malloc(sizeof(Data));
    if (*s == NULL) return fmi2Error;
    memcpy(*s, b, size);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fmi2Error;
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    Model *m = (Model *)c;
    (void)noSet;
    if (t + h > m->d.discard_at + 1e-12) {
        m->d.terminated = 1;
        m->d.last_successful = t;
        say(m, fmi2Discard, "logStatusDiscard", "discard_at reached: stopping at t = %s", "discard_at");
        return fmi2Discard;
    }
    if (h > m->d.max_step + 1e-15) {
        m->d.terminated = 0;
        m->d.last_successful = t;
        say(m, fmi2Discard, "logStatusDiscard", "step too large (%s)", "max_step");
        return fmi2Discard;
    }
#ifdef NEEDS_NO_SET_PRIOR
    if (!noSet) {
        m->d.time = t + h;
        m->d.last_successful = t + h;
        return fmi2OK;
    }
#endif
    m->d.x += h * m->d.k * m->d.u;
    m->d.counter += 1 + m->d.n_in;
    m->d.time = t + h;
    m->d.last_successful = t + h;
    if (m->logging) say(m, fmi2OK, "logAll", "fmi2DoStep done (%s)", m->name);
    return fmi2OK;
}

#ifndef OMIT_CANCEL_STEP
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
#endif

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)c; (void)s; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *v = ((Model *)c)->d.last_successful;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)c; (void)s; (void)v;
    return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    if (s != fmi2Terminated) return fmi2Discard;
    *v = ((Model *)c)->d.terminated;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)c; (void)s; (void)v;
    return fmi2Discard;
}
