/* A hand-written FMI 2.0 Model Exchange FMU for the tests of linearisation:
 *
 *     der(x1) = -x1 + x2          y1 = x1 + 2 u
 *     der(x2) = -2 x2 + u         y2 = 3 x2 - x1
 *
 * so A = [-1 1; 0 -2], B = [0; 1], C = [1 0; -1 3], D = [2; 0].
 *
 * Compiled with -DBEHAVIOUR=n, it reads out its outputs as vendor FMUs do:
 *   0  honest: every get computes what it returns;
 *   1  stale after get-derivatives: fmi2GetDerivatives computes the
 *      derivatives only, yet marks every value as up to date, so a later
 *      fmi2GetReal of an output returns the value of an earlier point;
 *   2  refreshed only by get-derivatives: fmi2GetReal returns the outputs
 *      that the last fmi2GetDerivatives computed;
 *   3  inconsistent: every fmi2GetReal of an output returns a value that
 *      drifts with the number of calls, whatever the order of reads.
 */

#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifndef BEHAVIOUR
#define BEHAVIOUR 0
#endif

enum { X1, X2, DX1, DX2, U, Y1, Y2, N_VALUES };

typedef struct {
    double value[N_VALUES];
    int up_to_date;
    long reads;
} Model;

static void derivatives(Model *m) {
    m->value[DX1] = -m->value[X1] + m->value[X2];
    m->value[DX2] = -2.0 * m->value[X2] + m->value[U];
}

static void outputs(Model *m) {
    m->value[Y1] = m->value[X1] + 2.0 * m->value[U];
    m->value[Y2] = 3.0 * m->value[X2] - m->value[X1];
}

static void everything(Model *m) {
    derivatives(m);
    outputs(m);
    m->up_to_date = 1;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible, fmi2Boolean logging) {
    (void)name; (void)type; (void)guid; (void)resources; (void)functions; (void)visible; (void)logging;
    Model *m = calloc(1, sizeof(Model));
    if (m) { m->value[X1] = 0.5; m->value[X2] = -0.25; m->value[U] = 0.1; everything(m); }
    return m;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]) {
    (void)c; (void)on; (void)n; (void)categories; return fmi2OK;
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance,
                               fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop) {
    (void)c; (void)tolerance_defined; (void)tolerance; (void)start; (void)stop_defined; (void)stop; return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { everything((Model *)c); return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { (void)c; return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Model *m = (Model *)c;
    int any_output = 0;
    for (size_t i = 0; i < n; i++) any_output |= vr[i] >= Y1;
#if BEHAVIOUR == 0
    everything(m);
#elif BEHAVIOUR == 1
    if (!m->up_to_date) everything(m);
#elif BEHAVIOUR == 3
    everything(m);
    if (any_output) m->reads++;
#endif
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= N_VALUES) return fmi2Error;
        value[i] = m->value[vr[i]];
#if BEHAVIOUR == 3
        if (vr[i] >= Y1) value[i] += 1e-3 * (double)m->reads;
#endif
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Model *m = (Model *)c;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != U) return fmi2Error;
        m->value[U] = value[i];
    }
    m->up_to_date = 0;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Model *m = (Model *)c;
    if (nx != 2) return fmi2Error;
    m->value[X1] = x[0];
    m->value[X2] = x[1];
    m->up_to_date = 0;
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Model *m = (Model *)c;
    if (nx != 2) return fmi2Error;
#if BEHAVIOUR == 1
    if (!m->up_to_date) { derivatives(m); m->up_to_date = 1; }
#else
    everything(m);
#endif
    dx[0] = m->value[DX1];
    dx[1] = m->value[DX2];
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Model *m = (Model *)c;
    if (nx != 2) return fmi2Error;
    x[0] = m->value[X1];
    x[1] = m->value[X2];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominals[], size_t nx) {
    (void)c;
    for (size_t i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)c; (void)vr; (void)v; return n ? fmi2Error : fmi2OK;
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)c; (void)s; return fmi2Error; }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)c; (void)s; (void)n; return fmi2Error;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)c; (void)s; (void)b; (void)n; return fmi2Error;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)c; (void)b; (void)n; (void)s; return fmi2Error;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dz[],
                                        fmi2Real du[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dz; (void)du; return fmi2Error;
}
fmi2Status fmi2EnterEventMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    memset(info, 0, sizeof(*info));
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean set_state, fmi2Boolean *enter_event,
                                       fmi2Boolean *terminate) {
    (void)c; (void)set_state; *enter_event = fmi2False; *terminate = fmi2False; return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { (void)c; (void)t; return fmi2OK; }
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    (void)c; (void)z; return n ? fmi2Error : fmi2OK;
}
