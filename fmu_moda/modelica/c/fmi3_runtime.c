/*
 * FMI 3.0 runtime of fmu-moda's Modelica exporter: Model Exchange and
 * Co-Simulation in one binary, over the same generated "model.h" as the
 * FMI 2.0 runtime. Value reference 0 is time; model variable r[i] has value
 * reference i + 1. Every model variable is a Float64.
 */

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "model_runtime.h"

typedef struct {
    Snapshot now;
    int model_exchange;
    char *name;
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback logger;
    int logging;
    double relative_tolerance;
} Instance;

static fmi3Status fail(Instance *instance, const char *function, const char *format, const char *detail) {
    char message[400];
    snprintf(message, sizeof message, format, detail);
    if (instance && instance->logger) {
        char line[512];
        snprintf(line, sizeof line, "%s: %s", function, message);
        instance->logger(instance->environment, fmi3Error, "logStatusError", line);
    }
    return fmi3Error;
}

static Instance *instantiate(fmi3String instanceName, fmi3String instantiationToken, fmi3Boolean loggingOn,
                             fmi3InstanceEnvironment environment, fmi3LogMessageCallback logger, int model_exchange) {
    Instance *instance;
    if (!instanceName) return NULL;
    if (!instantiationToken || strcmp(instantiationToken, MODEL_GUID) != 0) {
        if (logger) {
            char line[256];
            snprintf(line, sizeof line, "instantiation token %s does not match the model's %s",
                     instantiationToken ? instantiationToken : "(null)", MODEL_GUID);
            logger(environment, fmi3Error, "logStatusError", line);
        }
        return NULL;
    }
    instance = (Instance *)calloc(1, sizeof(Instance));
    if (!instance) return NULL;
    instance->name = (char *)malloc(strlen(instanceName) + 1);
    if (!instance->name) { free(instance); return NULL; }
    strcpy(instance->name, instanceName);
    instance->model_exchange = model_exchange;
    instance->environment = environment;
    instance->logger = logger;
    instance->logging = loggingOn;
    instance->relative_tolerance = 1e-8;
    snapshot_start(&instance->now);
    return instance;
}

/* ---------------------------------------------------------------- common */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean loggingOn, size_t nCategories, const fmi3String categories[]) {
    (void)nCategories; (void)categories;
    ((Instance *)c)->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage) {
    (void)resourcePath; (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 1);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment, logMessage, 0);
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment, fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)instanceEnvironment; (void)logMessage; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    return NULL;
}

void fmi3FreeInstance(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (!instance) return;
    free(instance->name);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    Instance *instance = (Instance *)c;
    (void)stopTimeDefined; (void)stopTime;
    if (instance->now.mode != MODE_INSTANTIATED)
        return fail(instance, "fmi3EnterInitializationMode", "%s", "only allowed after instantiation");
    if (toleranceDefined && tolerance > 0) instance->relative_tolerance = tolerance < 1e-3 ? tolerance : 1e-3;
    instance->now.time = startTime;
    instance->now.mode = MODE_INITIALIZATION;
    instance->now.dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    if (instance->now.mode != MODE_INITIALIZATION)
        return fail(instance, "fmi3ExitInitializationMode", "%s", "only allowed in initialization mode");
    calculate_parameters(instance->now.r);
    instance->now.dirty = 1;
    snapshot_refresh(&instance->now);
    instance->now.mode = instance->model_exchange ? MODE_EVENT : MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance c) {
    ((Instance *)c)->now.mode = MODE_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance c) {
    ((Instance *)c)->now.mode = MODE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance c) {
    Instance *instance = (Instance *)c;
    snapshot_start(&instance->now);
    return fmi3OK;
}

/* ---------------------------------------------------------- get and set */

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    size_t i;
    if (nValues != nvr) return fail(instance, "fmi3GetFloat64", "%s", "nValues must equal nValueReferences for scalars");
    snapshot_refresh(&instance->now);
    for (i = 0; i < nvr; i++) {
        if (vr[i] == 0) { values[i] = instance->now.time; continue; }
        if (vr[i] > N_REALS) return fail(instance, "fmi3GetFloat64", "unknown value reference %s", "");
        values[i] = instance->now.r[vr[i] - 1];
    }
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 values[], size_t nValues) {
    Instance *instance = (Instance *)c;
    size_t i;
    if (nValues != nvr) return fail(instance, "fmi3SetFloat64", "%s", "nValues must equal nValueReferences for scalars");
    for (i = 0; i < nvr; i++) {
        const char *problem;
        if (vr[i] == 0 || vr[i] > N_REALS) return fail(instance, "fmi3SetFloat64", "value reference %s is not settable", "");
        problem = not_settable(vr[i] - 1, instance->now.mode);
        if (problem) return fail(instance, "fmi3SetFloat64", problem, NAME[vr[i] - 1]);
        instance->now.r[vr[i] - 1] = values[i];
    }
    calculate_parameters(instance->now.r);
    instance->now.dirty = 1;
    return fmi3OK;
}

/* The model has Float64 variables only: every other type is an error unless empty. */
#define NO_VARIABLES_OF(TYPE, CTYPE)                                                                        \
    fmi3Status fmi3Get##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, CTYPE values[], size_t nValues) { \
        (void)vr; (void)values; (void)nValues;                                                              \
        return nvr ? fail((Instance *)c, "fmi3Get" #TYPE, "%s", "the model has no " #TYPE " variables") : fmi3OK; \
    }                                                                                                       \
    fmi3Status fmi3Set##TYPE(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const CTYPE values[], size_t nValues) { \
        (void)vr; (void)values; (void)nValues;                                                              \
        return nvr ? fail((Instance *)c, "fmi3Set" #TYPE, "%s", "the model has no " #TYPE " variables") : fmi3OK; \
    }

NO_VARIABLES_OF(Float32, fmi3Float32)
NO_VARIABLES_OF(Int8, fmi3Int8)
NO_VARIABLES_OF(UInt8, fmi3UInt8)
NO_VARIABLES_OF(Int16, fmi3Int16)
NO_VARIABLES_OF(UInt16, fmi3UInt16)
NO_VARIABLES_OF(Int32, fmi3Int32)
NO_VARIABLES_OF(UInt32, fmi3UInt32)
NO_VARIABLES_OF(Int64, fmi3Int64)
NO_VARIABLES_OF(UInt64, fmi3UInt64)
NO_VARIABLES_OF(Boolean, fmi3Boolean)
NO_VARIABLES_OF(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return nvr ? fail((Instance *)c, "fmi3GetBinary", "%s", "the model has no Binary variables") : fmi3OK;
}
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
    (void)vr; (void)valueSizes; (void)values; (void)nValues;
    return nvr ? fail((Instance *)c, "fmi3SetBinary", "%s", "the model has no Binary variables") : fmi3OK;
}
fmi3Status fmi3GetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[]) {
    (void)vr; (void)values;
    return nvr ? fail((Instance *)c, "fmi3GetClock", "%s", "the model has no clocks") : fmi3OK;
}
fmi3Status fmi3SetClock(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Clock values[]) {
    (void)vr; (void)values;
    return nvr ? fail((Instance *)c, "fmi3SetClock", "%s", "the model has no clocks") : fmi3OK;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance c, fmi3ValueReference vr, size_t *n) {
    (void)vr; (void)n;
    return fail((Instance *)c, "fmi3GetNumberOfVariableDependencies", "%s", "read the ModelStructure instead");
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance c, fmi3ValueReference dependent, size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[], size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    (void)dependent; (void)elementIndicesOfDependent; (void)independents; (void)elementIndicesOfIndependents;
    (void)dependencyKinds; (void)nDependencies;
    return fail((Instance *)c, "fmi3GetVariableDependencies", "%s", "read the ModelStructure instead");
}

/* ------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance c, fmi3FMUState *state) {
    Instance *instance = (Instance *)c;
    Snapshot *snapshot = *state ? (Snapshot *)*state : (Snapshot *)malloc(sizeof(Snapshot));
    if (!snapshot) return fail(instance, "fmi3GetFMUState", "%s", "out of memory");
    *snapshot = instance->now;
    *state = snapshot;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance c, fmi3FMUState state) {
    if (!state) return fail((Instance *)c, "fmi3SetFMUState", "%s", "no state given");
    ((Instance *)c)->now = *(Snapshot *)state;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance c, fmi3FMUState *state) {
    (void)c;
    if (state && *state) { free(*state); *state = NULL; }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance c, fmi3FMUState state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance c, fmi3FMUState state, fmi3Byte bytes[], size_t size) {
    if (size != sizeof(Snapshot)) return fail((Instance *)c, "fmi3SerializeFMUState", "%s", "wrong buffer size");
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance c, const fmi3Byte bytes[], size_t size, fmi3FMUState *state) {
    if (size != sizeof(Snapshot)) return fail((Instance *)c, "fmi3DeserializeFMUState", "%s", "wrong buffer size");
    if (!*state) *state = malloc(sizeof(Snapshot));
    if (!*state) return fail((Instance *)c, "fmi3DeserializeFMUState", "%s", "out of memory");
    memcpy(*state, bytes, sizeof(Snapshot));
    return fmi3OK;
}

/* ---------------------------------------------------- exact derivatives */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                        const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity) {
    Instance *instance = (Instance *)c;
    double J[ARRAY_SIZE(N_ROWS * N_COLUMNS)];
    size_t i, j;
    if (nSeed != nKnowns || nSensitivity != nUnknowns)
        return fail(instance, "fmi3GetDirectionalDerivative", "%s", "seed and sensitivity sizes must match the value references");
    jacobian(instance->now.r, instance->now.time, J);
    for (i = 0; i < nUnknowns; i++) {
        int row = unknowns[i] >= 1 ? row_of(unknowns[i] - 1) : -1;
        if (row < 0) return fail(instance, "fmi3GetDirectionalDerivative", "%s", "an unknown is not a derivative or an output");
        sensitivity[i] = 0;
        for (j = 0; j < nKnowns; j++) {
            int column = knowns[j] >= 1 ? column_of(knowns[j] - 1) : -1;
            if (column < 0) return fail(instance, "fmi3GetDirectionalDerivative", "%s", "a known is not a state or an input");
            sensitivity[i] += J[row * N_COLUMNS + column] * seed[j];
        }
    }
    return fmi3OK;
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance c, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity) {
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed; (void)sensitivity; (void)nSensitivity;
    return fail((Instance *)c, "fmi3GetAdjointDerivative", "%s", "providesAdjointDerivatives is false");
}

/* ------------------------------------------- configuration and clocks */

fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) {
    return fail((Instance *)c, "fmi3EnterConfigurationMode", "%s", "the model has no structural parameters");
}
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) {
    return fail((Instance *)c, "fmi3ExitConfigurationMode", "%s", "the model has no structural parameters");
}
fmi3Status fmi3GetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    return fail((Instance *)c, "fmi3GetIntervalDecimal", "%s", "the model has no clocks");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[], fmi3IntervalQualifier qualifiers[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    return fail((Instance *)c, "fmi3GetIntervalFraction", "%s", "the model has no clocks");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return fail((Instance *)c, "fmi3GetShiftDecimal", "%s", "the model has no clocks");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return fail((Instance *)c, "fmi3GetShiftFraction", "%s", "the model has no clocks");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 intervals[]) {
    (void)vr; (void)nvr; (void)intervals;
    return fail((Instance *)c, "fmi3SetIntervalDecimal", "%s", "the model has no clocks");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return fail((Instance *)c, "fmi3SetIntervalFraction", "%s", "the model has no clocks");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3Float64 shifts[]) {
    (void)vr; (void)nvr; (void)shifts;
    return fail((Instance *)c, "fmi3SetShiftDecimal", "%s", "the model has no clocks");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    return fail((Instance *)c, "fmi3SetShiftFraction", "%s", "the model has no clocks");
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { (void)c; return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *discreteStatesNeedUpdate, fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged, fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    (void)c;
    *discreteStatesNeedUpdate = fmi3False;
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False;
    *nextEventTime = 0;
    return fmi3OK;
}

/* ------------------------------------------------------- model exchange */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) {
    ((Instance *)c)->now.mode = MODE_CONTINUOUS;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    (void)c; (void)noSetFMUStatePriorToCurrentPoint;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 time) {
    Instance *instance = (Instance *)c;
    instance->now.time = time;
    instance->now.dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (nx != N_STATES) return fail(instance, "fmi3SetContinuousStates", "%s", "wrong number of states");
    set_states(&instance->now, x);
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 derivatives[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (nx != N_STATES) return fail(instance, "fmi3GetContinuousStateDerivatives", "%s", "wrong number of states");
    if (!get_derivatives(&instance->now, derivatives))
        return fail(instance, "fmi3GetContinuousStateDerivatives", "%s", "a derivative is not finite");
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 eventIndicators[], size_t ni) {
    (void)eventIndicators;
    return ni ? fail((Instance *)c, "fmi3GetEventIndicators", "%s", "the model has no event indicators") : fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Instance *instance = (Instance *)c;
    if (nx != N_STATES) return fail(instance, "fmi3GetContinuousStates", "%s", "wrong number of states");
    get_states(&instance->now, x);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 nominals[], size_t nx) {
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) nominals[i] = STATE_NOMINAL[i];
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = 0; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = N_STATES; return fmi3OK; }

/* --------------------------------------------------------- co-simulation */

fmi3Status fmi3EnterStepMode(fmi3Instance c) {
    ((Instance *)c)->now.mode = MODE_STEP;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                                    const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues) {
    (void)vr; (void)nvr; (void)orders; (void)values; (void)nValues;
    return fail((Instance *)c, "fmi3GetOutputDerivatives", "%s", "maxOutputDerivativeOrder is 0");
}

fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 currentCommunicationPoint, fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentCommunicationPoint, fmi3Boolean *eventHandlingNeeded,
                      fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    Instance *instance = (Instance *)c;
    (void)noSetFMUStatePriorToCurrentCommunicationPoint;
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = currentCommunicationPoint;
    if (instance->now.mode != MODE_STEP) return fail(instance, "fmi3DoStep", "%s", "only allowed in step mode");
    if (communicationStepSize <= 0) return fail(instance, "fmi3DoStep", "%s", "the step size must be positive");
    if (!integrate(instance->now.r, currentCommunicationPoint, communicationStepSize,
                   instance->relative_tolerance, &instance->now.last_step_size)) {
        instance->now.mode = MODE_ERROR;
        return fail(instance, "fmi3DoStep", "%s", "the integration failed (non-finite values or step size too small)");
    }
    instance->now.time = currentCommunicationPoint + communicationStepSize;
    *lastSuccessfulTime = instance->now.time;
    instance->now.dirty = 1;
    snapshot_refresh(&instance->now);
    return fmi3OK;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance c, fmi3ValueReference clockReference, fmi3Float64 activationTime) {
    (void)clockReference; (void)activationTime;
    return fail((Instance *)c, "fmi3ActivateModelPartition", "%s", "scheduled execution is not supported");
}
