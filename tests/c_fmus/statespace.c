/* A hand-written FMI 3.0 Model Exchange FMU with array variables, for the
 * tests of linearisation:
 *
 *     der(x) = A x + B u,    y = C x + D u,    gain[k] = k x[1]  (k = 1, 2, 3)
 *
 * with n states, m inputs and r outputs set by the structural parameters
 * n, m and r (at most MAX each), and the matrices A (n x n), B (n x m),
 * C (r x n) and D (r x m) as array parameters, row-major as FMI 3.0 lays
 * them out. The FMI functions it does not need are stubs generated from
 * fmpy's copy of fmi3FunctionTypes.h by the test fixture.
 */

#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#define MAX 8

enum { VR_TIME, VR_M, VR_N, VR_R, VR_A, VR_B, VR_C, VR_D, VR_X, VR_DX, VR_U, VR_Y, VR_GAIN };

typedef struct {
    int configuring;  /* in Configuration Mode: the only time m, n and r may change */
    fmi3UInt64 m, n, r;
    double A[MAX * MAX], B[MAX * MAX], C[MAX * MAX], D[MAX * MAX];
    double x[MAX], u[MAX];
} Model;

static size_t size_of(const Model *s, fmi3ValueReference vr) {
    switch (vr) {
    case VR_TIME: return 1;
    case VR_A: return s->n * s->n;
    case VR_B: return s->n * s->m;
    case VR_C: return s->r * s->n;
    case VR_D: return s->r * s->m;
    case VR_X: case VR_DX: return s->n;
    case VR_U: return s->m;
    case VR_Y: return s->r;
    case VR_GAIN: return 3;
    default: return 0;
    }
}

static double *storage(Model *s, fmi3ValueReference vr) {
    switch (vr) {
    case VR_A: return s->A;
    case VR_B: return s->B;
    case VR_C: return s->C;
    case VR_D: return s->D;
    case VR_X: return s->x;
    case VR_U: return s->u;
    default: return NULL;
    }
}

static void evaluate(const Model *s, fmi3ValueReference vr, double *out) {
    size_t n = s->n, m = s->m;
    if (vr == VR_DX || vr == VR_Y) {
        const double *P = vr == VR_DX ? s->A : s->C, *Q = vr == VR_DX ? s->B : s->D;
        size_t rows = vr == VR_DX ? n : s->r;
        for (size_t i = 0; i < rows; i++) {
            double sum = 0.0;
            for (size_t j = 0; j < n; j++) sum += P[i * n + j] * s->x[j];
            for (size_t j = 0; j < m; j++) sum += Q[i * m + j] * s->u[j];
            out[i] = sum;
        }
    } else if (vr == VR_GAIN) {
        for (size_t k = 0; k < 3; k++) out[k] = (double)(k + 1) * (n ? s->x[0] : 0.0);
    }
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String resources,
                                          fmi3Boolean visible, fmi3Boolean logging,
                                          fmi3InstanceEnvironment environment, fmi3LogMessageCallback log) {
    (void)name; (void)token; (void)resources; (void)visible; (void)logging; (void)environment; (void)log;
    Model *s = calloc(1, sizeof(Model));
    if (!s) return NULL;
    const double A[] = {-1, 2, 0, -3}, B[] = {1, 0.5}, C[] = {1, 0, 0.25, 1}, D[] = {0, 4};
    s->m = 1; s->n = 2; s->r = 2;
    memcpy(s->A, A, sizeof A); memcpy(s->B, B, sizeof B); memcpy(s->C, C, sizeof C); memcpy(s->D, D, sizeof D);
    return s;
}

void fmi3FreeInstance(fmi3Instance instance) { free(instance); }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean on, size_t n, const fmi3String categories[]) {
    (void)instance; (void)on; (void)n; (void)categories; return fmi3OK;
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance) { ((Model *)instance)->configuring = 1; return fmi3OK; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance) { ((Model *)instance)->configuring = 0; return fmi3OK; }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean tolerance_defined, fmi3Float64 tolerance,
                                       fmi3Float64 start, fmi3Boolean stop_defined, fmi3Float64 stop) {
    (void)instance; (void)tolerance_defined; (void)tolerance; (void)start; (void)stop_defined; (void)stop;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) { (void)instance; return fmi3OK; }
fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) { (void)instance; (void)time; return fmi3OK; }

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *update_needed, fmi3Boolean *terminate,
                                    fmi3Boolean *nominals_changed, fmi3Boolean *values_changed,
                                    fmi3Boolean *next_time_defined, fmi3Float64 *next_time) {
    (void)instance;
    *update_needed = *terminate = *nominals_changed = *values_changed = *next_time_defined = fmi3False;
    *next_time = 0.0;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean no_set_state_prior, fmi3Boolean *enter,
                                       fmi3Boolean *terminate) {
    (void)instance; (void)no_set_state_prior; *enter = *terminate = fmi3False; return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Float64 values[],
                          size_t n_values) {
    Model *s = instance;
    size_t at = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t size = size_of(s, vr[i]);
        if (size == 0 || at + size > n_values || vr[i] < VR_A) return fmi3Error;
        double *stored = storage(s, vr[i]);
        if (stored) memcpy(values + at, stored, size * sizeof(double));
        else evaluate(s, vr[i], values + at);
        at += size;
    }
    return at == n_values ? fmi3OK : fmi3Error;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t n_values) {
    Model *s = instance;
    size_t at = 0;
    for (size_t i = 0; i < nvr; i++) {
        size_t size = size_of(s, vr[i]);
        double *stored = storage(s, vr[i]);
        if (!stored || at + size > n_values) return fmi3Error;
        memcpy(stored, values + at, size * sizeof(double));
        at += size;
    }
    return at == n_values ? fmi3OK : fmi3Error;
}

fmi3Status fmi3GetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3UInt64 values[],
                         size_t n_values) {
    Model *s = instance;
    if (nvr != n_values) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == VR_M) values[i] = s->m;
        else if (vr[i] == VR_N) values[i] = s->n;
        else if (vr[i] == VR_R) values[i] = s->r;
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetUInt64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3UInt64 values[], size_t n_values) {
    Model *s = instance;
    if (nvr != n_values || !s->configuring) return fmi3Error;
    for (size_t i = 0; i < nvr; i++) {
        if (values[i] > MAX) return fmi3Error;
        if (vr[i] == VR_M) s->m = values[i];
        else if (vr[i] == VR_N) s->n = values[i];
        else if (vr[i] == VR_R) s->r = values[i];
        else return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    *n = ((Model *)instance)->n; return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) { (void)instance; *n = 0; return fmi3OK; }
fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) {
    (void)instance; (void)z; return n ? fmi3Error : fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t n) {
    Model *s = instance;
    if (n != s->n) return fmi3Error;
    memcpy(x, s->x, n * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t n) {
    Model *s = instance;
    if (n != s->n) return fmi3Error;
    memcpy(s->x, x, n * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t n) {
    Model *s = instance;
    if (n != s->n) return fmi3Error;
    evaluate(s, VR_DX, dx);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t n) {
    (void)instance;
    for (size_t i = 0; i < n; i++) nominals[i] = 1.0;
    return fmi3OK;
}
