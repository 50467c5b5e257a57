/*
 * FMI 2.0 runtime of fmu-moda's Modelica exporter: Model Exchange and
 * Co-Simulation in one binary.
 *
 * The model itself lives in the generated "model.h": the start values and
 * kinds of all real variables, and three functions,
 *   calculate_parameters(r)   parameters bound to other parameters,
 *   evaluate(r, t)            derivatives, outputs and locals from states,
 *                             inputs, parameters and time,
 *   jacobian(r, t, J)         exact d(derivatives, outputs)/d(states, inputs).
 * Every real variable is r[value reference].
 *
 * Co-simulation integrates with the method in model_runtime.h, inputs held
 * over the communication step.
 */

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model_runtime.h"

typedef struct {
    Snapshot now;
    fmi2Type type;
    char *name;
    fmi2CallbackFunctions callbacks;
    int logging;
    double relative_tolerance;
} Instance;

static void log_message(Instance *instance, fmi2Status status, const char *category, const char *format, ...) {
    char buffer[512];
    va_list args;
    if (!instance || !instance->callbacks.logger) return;
    if (status == fmi2OK && !instance->logging) return;
    va_start(args, format);
    vsnprintf(buffer, sizeof buffer, format, args);
    va_end(args);
    instance->callbacks.logger(instance->callbacks.componentEnvironment, instance->name, status, category, "%s", buffer);
}

static fmi2Status fail(Instance *instance, const char *function, const char *format, const char *detail) {
    char message[400];
    snprintf(message, sizeof message, format, detail);
    log_message(instance, fmi2Error, "logStatusError", "%s: %s", function, message);
    return fmi2Error;
}

/* ---------------------------------------------------------------- common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories, const fmi2String categories[]) {
    (void)nCategories; (void)categories;
    ((Instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *instance;
    (void)fmuResourceLocation; (void)visible;
    if (!functions || !instanceName) return NULL;
    if (!fmuGUID || strcmp(fmuGUID, MODEL_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, "logStatusError",
                              "fmi2Instantiate: GUID %s does not match the model's %s", fmuGUID ? fmuGUID : "(null)", MODEL_GUID);
        return NULL;
    }
    instance = (Instance *)calloc(1, sizeof(Instance));
    if (!instance) return NULL;
    instance->name = (char *)malloc(strlen(instanceName) + 1);
    if (!instance->name) { free(instance); return NULL; }
    strcpy(instance->name, instanceName);
    instance->type = fmuType;
    instance->callbacks = *functions;
    instance->logging = loggingOn;
    instance->relative_tolerance = 1e-8;
    snapshot_start(&instance->now);
    return instance;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (!instance) return;
    free(instance->name);
    free(instance);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *instance = (Instance *)c;
    (void)stopTimeDefined; (void)stopTime;
    if (instance->now.mode != MODE_INSTANTIATED)
        return fail(instance, "fmi2SetupExperiment", "%s", "only allowed after fmi2Instantiate");
    if (toleranceDefined && tolerance > 0) instance->relative_tolerance = tolerance < 1e-3 ? tolerance : 1e-3;
    instance->now.time = startTime;
    instance->now.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (instance->now.mode != MODE_INSTANTIATED)
        return fail(instance, "fmi2EnterInitializationMode", "%s", "only allowed after fmi2Instantiate");
    instance->now.mode = MODE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *instance = (Instance *)c;
    if (instance->now.mode != MODE_INITIALIZATION)
        return fail(instance, "fmi2ExitInitializationMode", "%s", "only allowed in initialization mode");
    calculate_parameters(instance->now.r);
    instance->now.dirty = 1;
    snapshot_refresh(&instance->now);
    instance->now.mode = instance->type == fmi2ModelExchange ? MODE_EVENT : MODE_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    ((Instance *)c)->now.mode = MODE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *instance = (Instance *)c;
    snapshot_start(&instance->now);
    return fmi2OK;
}

/* ---------------------------------------------------------- get and set */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    Instance *instance = (Instance *)c;
    size_t i;
    snapshot_refresh(&instance->now);
    for (i = 0; i < nvr; i++) {
        if (vr[i] >= N_REALS) return fail(instance, "fmi2GetReal", "unknown value reference %s", "");
        value[i] = instance->now.r[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    Instance *instance = (Instance *)c;
    size_t i;
    for (i = 0; i < nvr; i++) {
        const char *problem;
        if (vr[i] >= N_REALS) return fail(instance, "fmi2SetReal", "unknown value reference %s", "");
        problem = not_settable(vr[i], instance->now.mode);
        if (problem) return fail(instance, "fmi2SetReal", problem, NAME[vr[i]]);
        instance->now.r[vr[i]] = value[i];
    }
    calculate_parameters(instance->now.r);
    instance->now.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)c, "fmi2GetInteger", "%s", "the model has no Integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)c, "fmi2GetBoolean", "%s", "the model has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)c, "fmi2GetString", "%s", "the model has no String variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)c, "fmi2SetInteger", "%s", "the model has no Integer variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)c, "fmi2SetBoolean", "%s", "the model has no Boolean variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail((Instance *)c, "fmi2SetString", "%s", "the model has no String variables") : fmi2OK;
}

/* ------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *instance = (Instance *)c;
    Snapshot *snapshot = *state ? (Snapshot *)*state : (Snapshot *)malloc(sizeof(Snapshot));
    if (!snapshot) return fail(instance, "fmi2GetFMUstate", "%s", "out of memory");
    *snapshot = instance->now;
    *state = snapshot;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *instance = (Instance *)c;
    if (!state) return fail(instance, "fmi2SetFMUstate", "%s", "no state given");
    instance->now = *(Snapshot *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state && *state) { free(*state); *state = NULL; }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size) {
    if (size != sizeof(Snapshot)) return fail((Instance *)c, "fmi2SerializeFMUstate", "%s", "wrong buffer size");
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state) {
    Instance *instance = (Instance *)c;
    if (size != sizeof(Snapshot)) return fail(instance, "fmi2DeSerializeFMUstate", "%s", "wrong buffer size");
    if (!*state) *state = malloc(sizeof(Snapshot));
    if (!*state) return fail(instance, "fmi2DeSerializeFMUstate", "%s", "out of memory");
    memcpy(*state, bytes, sizeof(Snapshot));
    return fmi2OK;
}

/* ---------------------------------------------------- exact derivatives */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    Instance *instance = (Instance *)c;
    double J[ARRAY_SIZE(N_ROWS * N_COLUMNS)];
    size_t i, j;
    jacobian(instance->now.r, instance->now.time, J);
    for (i = 0; i < nUnknown; i++) {
        int row = row_of(vUnknown_ref[i]);
        if (row < 0) return fail(instance, "fmi2GetDirectionalDerivative", "%s is not a derivative or an output", vUnknown_ref[i] < N_REALS ? NAME[vUnknown_ref[i]] : "?");
        dvUnknown[i] = 0;
        for (j = 0; j < nKnown; j++) {
            int column = column_of(vKnown_ref[j]);
            if (column < 0) return fail(instance, "fmi2GetDirectionalDerivative", "%s is not a state or an input", vKnown_ref[j] < N_REALS ? NAME[vKnown_ref[j]] : "?");
            dvUnknown[i] += J[row * N_COLUMNS + column] * dvKnown[j];
        }
    }
    return fmi2OK;
}

/* ------------------------------------------------------- model exchange */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    ((Instance *)c)->now.mode = MODE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    ((Instance *)c)->now.mode = MODE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation) {
    (void)c; (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    Instance *instance = (Instance *)c;
    instance->now.time = time;
    instance->now.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (nx != N_STATES) return fail(instance, "fmi2SetContinuousStates", "%s", "wrong number of states");
    set_states(&instance->now, x);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (nx != N_STATES) return fail(instance, "fmi2GetDerivatives", "%s", "wrong number of states");
    if (!get_derivatives(&instance->now, derivatives))
        return fail(instance, "fmi2GetDerivatives", "%s", "a derivative is not finite");
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return ni ? fail((Instance *)c, "fmi2GetEventIndicators", "%s", "the model has no event indicators") : fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (nx != N_STATES) return fail(instance, "fmi2GetContinuousStates", "%s", "wrong number of states");
    get_states(&instance->now, x);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) x_nominal[i] = STATE_NOMINAL[i];
    return fmi2OK;
}

/* --------------------------------------------------------- co-simulation */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *instance = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (instance->now.mode != MODE_STEP) return fail(instance, "fmi2DoStep", "%s", "only allowed after initialization");
    if (communicationStepSize <= 0) return fail(instance, "fmi2DoStep", "%s", "the step size must be positive");
    if (!integrate(instance->now.r, currentCommunicationPoint, communicationStepSize,
                   instance->relative_tolerance, &instance->now.last_step_size)) {
        instance->now.mode = MODE_ERROR;
        return fail(instance, "fmi2DoStep", "%s", "the integration failed (non-finite values or step size too small)");
    }
    instance->now.time = currentCommunicationPoint + communicationStepSize;
    instance->now.dirty = 1;
    snapshot_refresh(&instance->now);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    return fail((Instance *)c, "fmi2CancelStep", "%s", "fmi2DoStep never runs asynchronously");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)c, "fmi2SetRealInputDerivatives", "%s", "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)c, "fmi2GetRealOutputDerivatives", "%s", "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c; (void)s;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *instance = (Instance *)c;
    if (s == fmi2LastSuccessfulTime) { *value = instance->now.time; return fmi2OK; }
    return fail(instance, "fmi2GetRealStatus", "%s", "only fmi2LastSuccessfulTime is available");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return fail((Instance *)c, "fmi2GetIntegerStatus", "%s", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    if (s == fmi2Terminated) { *value = fmi2False; return fmi2OK; }
    return fail((Instance *)c, "fmi2GetBooleanStatus", "%s", "only fmi2Terminated is available");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return fail((Instance *)c, "fmi2GetStringStatus", "%s", "no string status");
}
