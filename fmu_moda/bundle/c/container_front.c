/*
 * The front library of fmu-moda's container FMU (FMI 2.0 Co-Simulation).
 *
 * The container's runtime, the binary that fmu-manipulation-toolbox 2.0
 * ships, logs the same notices at every instantiation whatever the
 * container holds: its version and its schedule as warnings and, as an
 * error, the set-up of a Model Exchange solver that the container does not
 * use (see NOTICES). An importer shows them as the container's warnings
 * and errors. This library is what the importer loads: it loads the
 * runtime beside it (RUNTIME), passes every FMI call on unchanged, and
 * gives the runtime a logger of its own that passes every message on but
 * those notices while the runtime instantiates. They are passed on as
 * fmi2OK when the importer asked for debug logging, and left out when it
 * did not.
 *
 * The runtime's component is handed to the importer as it is: a call that
 * reaches this library from the runtime itself is passed on just the same.
 * A library of its own is needed because an FMI 2.0 importer loads the
 * one library the FMU names; no library of the FMI tools does this.
 */

#define _GNU_SOURCE /* dladdr */
#include <dlfcn.h>
#include <pthread.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#ifdef __APPLE__
#define RUNTIME "container-runtime.dylib"
#else
#define RUNTIME "container-runtime.so"
#endif

/* What the runtime of fmu-manipulation-toolbox 2.0 logs at every
   instantiation, as (FMI status, message); fmu_moda.bundle.container's
   RUNTIME_NOTICES says the same. */
static const struct {
    fmi2Status status;
    const char *message;
} NOTICES[] = {
    {fmi2Warning, "FMUContainer 'V2.0'"},
    {fmi2Error, "Solver configure...."},
    {fmi2Warning, "Container use SEQUENTIAL mode."},
    {fmi2Warning, "Container use PARALLEL mode with MONO thread."},
    {fmi2Warning, "Container use PARALLEL mode with MULTI thread"},
};

/* One instance: the callbacks the runtime got, and the importer's. */
typedef struct Front {
    fmi2CallbackFunctions given;
    fmi2CallbackFunctions importer;
    fmi2Boolean logging_on;
    int instantiating;
    fmi2Component component;
    struct Front *next;
} Front;

static void *runtime;
static char runtime_error[8192];
static Front *fronts;
static pthread_mutex_t fronts_lock = PTHREAD_MUTEX_INITIALIZER;

/* Load the runtime from the folder of this library, when it is loaded. */
__attribute__((constructor)) static void load_runtime(void) {
    Dl_info self;
    char path[4096];
    const char *slash;
    size_t folder;
    if (!dladdr(&runtime, &self) || !self.dli_fname) { /* any address in this library names it */
        snprintf(runtime_error, sizeof runtime_error, "cannot find the folder of the container's library");
        return;
    }
    slash = strrchr(self.dli_fname, '/');
    folder = slash ? (size_t)(slash - self.dli_fname) + 1 : 0;
    if (folder + sizeof RUNTIME > sizeof path) {
        snprintf(runtime_error, sizeof runtime_error, "the path of the container's library is too long");
        return;
    }
    memcpy(path, self.dli_fname, folder);
    memcpy(path + folder, RUNTIME, sizeof RUNTIME);
    runtime = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!runtime) snprintf(runtime_error, sizeof runtime_error, "cannot load %s: %s", path, dlerror());
}

__attribute__((destructor)) static void unload_runtime(void) {
    if (runtime) dlclose(runtime);
    runtime = NULL;
}

typedef void (*Function)(void);

/* The runtime's function of that name, or NULL. */
static Function function(const char *name) {
    void *symbol = runtime ? dlsym(runtime, name) : NULL;
    Function found = NULL;
    if (symbol) memcpy(&found, &symbol, sizeof found); /* POSIX: dlsym's pointer holds a function's address */
    return found;
}

static int is_notice(fmi2Status status, const char *message) {
    size_t k;
    for (k = 0; k < sizeof NOTICES / sizeof NOTICES[0]; k++)
        if (NOTICES[k].status == status && strcmp(NOTICES[k].message, message) == 0) return 1;
    return 0;
}

static void front_logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String format, ...) {
    Front *front = (Front *)environment;
    char small[1024], *text = small;
    va_list args;
    int length;
    if (!front->importer.logger) return;
    va_start(args, format);
    length = vsnprintf(small, sizeof small, format ? format : "", args);
    va_end(args);
    if (length < 0) {
        text = (char *)(format ? format : "");
    } else if ((size_t)length >= sizeof small) {
        text = malloc((size_t)length + 1);
        if (!text) {
            text = small;  /* passed on cut, rather than not at all */
        } else {
            va_start(args, format);
            vsnprintf(text, (size_t)length + 1, format, args);
            va_end(args);
        }
    }
    if (front->instantiating && is_notice(status, text)) {
        if (front->logging_on)
            front->importer.logger(front->importer.componentEnvironment, instance, fmi2OK, category, "%s", text);
    } else {
        front->importer.logger(front->importer.componentEnvironment, instance, status, category, "%s", text);
    }
    if (text != small && text != format) free(text);
}

static void front_step_finished(fmi2ComponentEnvironment environment, fmi2Status status) {
    Front *front = (Front *)environment;
    if (front->importer.stepFinished) front->importer.stepFinished(front->importer.componentEnvironment, status);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String token, fmi2String resources,
                              const fmi2CallbackFunctions *callbacks, fmi2Boolean visible, fmi2Boolean logging_on) {
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)function("fmi2Instantiate");
    Front *front;
    if (!callbacks) return NULL;
    if (!instantiate) {
        if (callbacks->logger)
            callbacks->logger(callbacks->componentEnvironment, name, fmi2Error, "logStatusError", "%s",
                              runtime ? "the container's runtime has no fmi2Instantiate" : runtime_error);
        return NULL;
    }
    front = calloc(1, sizeof *front);
    if (!front) return NULL;
    front->importer = *callbacks;
    front->given = *callbacks;
    front->given.logger = front_logger;
    front->given.stepFinished = callbacks->stepFinished ? front_step_finished : NULL;
    front->given.componentEnvironment = front;
    front->logging_on = logging_on;
    front->instantiating = 1;
    front->component = instantiate(name, type, token, resources, &front->given, visible, logging_on);
    front->instantiating = 0;
    if (!front->component) {
        free(front);
        return NULL;
    }
    pthread_mutex_lock(&fronts_lock);
    front->next = fronts;
    fronts = front;
    pthread_mutex_unlock(&fronts_lock);
    return front->component;
}

void fmi2FreeInstance(fmi2Component c) {
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)function("fmi2FreeInstance");
    Front **link, *front = NULL;
    if (free_instance) free_instance(c);
    pthread_mutex_lock(&fronts_lock);
    for (link = &fronts; *link; link = &(*link)->next) {
        if ((*link)->component == c) {
            front = *link;
            *link = front->next;
            break;
        }
    }
    pthread_mutex_unlock(&fronts_lock);
    free(front);
}

/* Every other function passes its call on, or answers fmi2Error where the
   runtime does not have it. */
#define PASS_ON(name, parameters, arguments)                        \
    fmi2Status name parameters {                                    \
        name##TYPE *passed = (name##TYPE *)function(#name);         \
        return passed ? passed arguments : fmi2Error;               \
    }

PASS_ON(fmi2SetDebugLogging, (fmi2Component c, fmi2Boolean on, size_t n, const fmi2String categories[]),
        (c, on, n, categories))
PASS_ON(fmi2SetupExperiment,
        (fmi2Component c, fmi2Boolean tolerance_defined, fmi2Real tolerance, fmi2Real start, fmi2Boolean stop_defined,
         fmi2Real stop),
        (c, tolerance_defined, tolerance, start, stop_defined, stop))
PASS_ON(fmi2EnterInitializationMode, (fmi2Component c), (c))
PASS_ON(fmi2ExitInitializationMode, (fmi2Component c), (c))
PASS_ON(fmi2Terminate, (fmi2Component c), (c))
PASS_ON(fmi2Reset, (fmi2Component c), (c))
PASS_ON(fmi2GetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]), (c, vr, n, value))
PASS_ON(fmi2GetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer value[]),
        (c, vr, n, value))
PASS_ON(fmi2GetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean value[]),
        (c, vr, n, value))
PASS_ON(fmi2GetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String value[]),
        (c, vr, n, value))
PASS_ON(fmi2SetReal, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]),
        (c, vr, n, value))
PASS_ON(fmi2SetInteger, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer value[]),
        (c, vr, n, value))
PASS_ON(fmi2SetBoolean, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean value[]),
        (c, vr, n, value))
PASS_ON(fmi2SetString, (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String value[]),
        (c, vr, n, value))
PASS_ON(fmi2GetFMUstate, (fmi2Component c, fmi2FMUstate *state), (c, state))
PASS_ON(fmi2SetFMUstate, (fmi2Component c, fmi2FMUstate state), (c, state))
PASS_ON(fmi2FreeFMUstate, (fmi2Component c, fmi2FMUstate *state), (c, state))
PASS_ON(fmi2SerializedFMUstateSize, (fmi2Component c, fmi2FMUstate state, size_t *size), (c, state, size))
PASS_ON(fmi2SerializeFMUstate, (fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[], size_t size),
        (c, state, bytes, size))
PASS_ON(fmi2DeSerializeFMUstate, (fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *state),
        (c, bytes, size, state))
PASS_ON(fmi2GetDirectionalDerivative,
        (fmi2Component c, const fmi2ValueReference unknowns[], size_t n_unknowns, const fmi2ValueReference knowns[],
         size_t n_knowns, const fmi2Real seed[], fmi2Real sensitivity[]),
        (c, unknowns, n_unknowns, knowns, n_knowns, seed, sensitivity))
PASS_ON(fmi2SetRealInputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], const fmi2Real value[]),
        (c, vr, n, order, value))
PASS_ON(fmi2GetRealOutputDerivatives,
        (fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer order[], fmi2Real value[]),
        (c, vr, n, order, value))
PASS_ON(fmi2DoStep, (fmi2Component c, fmi2Real time, fmi2Real step, fmi2Boolean no_set_prior),
        (c, time, step, no_set_prior))
PASS_ON(fmi2CancelStep, (fmi2Component c), (c))
PASS_ON(fmi2GetStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Status *value), (c, kind, value))
PASS_ON(fmi2GetRealStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Real *value), (c, kind, value))
PASS_ON(fmi2GetIntegerStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Integer *value), (c, kind, value))
PASS_ON(fmi2GetBooleanStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2Boolean *value), (c, kind, value))
PASS_ON(fmi2GetStringStatus, (fmi2Component c, const fmi2StatusKind kind, fmi2String *value), (c, kind, value))
