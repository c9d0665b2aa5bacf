/* quadtrack's FMI 2.0 front for the pythonfmu 0.7.0 export library.
 *
 * Every Python FMU of quadtrack ships this small library as its platform binary
 * (binaries/linux64/<modelIdentifier>.so) and pythonfmu's own library next to it, renamed
 * <modelIdentifier>_pythonfmu.so. An importer talks to this front; the front forwards every
 * FMI call and repairs four defects of pythonfmu 0.7.0 that we measured (docs/fmus.md):
 *
 * 1. Exit-time heap corruption. pythonfmu's library keeps its interpreter state in a static
 *    std::shared_ptr that is released twice at process exit: once by its C++ static destructor
 *    (run by exit()) and once more by its ELF destructor (run later by the dynamic loader),
 *    which assigns to the destroyed shared_ptr and so decrements a counter in freed heap
 *    memory. We call pythonfmu's own finalizePythonInterpreter() once, from an exit handler
 *    registered after that library's static destructors, so it runs before them: both later
 *    releases then find an empty pointer and do nothing.
 * 2. Callback lifetime. pythonfmu keeps the pointer to the importer's fmi2CallbackFunctions,
 *    and some importers (fmpy's container FMU) pass a struct on their stack. We keep a copy for
 *    the life of the instance and give pythonfmu a struct of our own.
 * 3. Statuses. pythonfmu answers fmi2OK to every setter whatever the slave does, and fmi2Fatal
 *    (after releasing its Python objects) to any exception. Our slaves never raise; they log
 *    every refusal at fmi2Error. The front returns the worst status the slave logged during a
 *    call when it is worse than the status pythonfmu returned.
 * 4. After fmi2Fatal, pythonfmu has released its Python objects and would release them again
 *    on fmi2FreeInstance or fmi2Reset (a double free). The front refuses every later call with
 *    fmi2Fatal and leaks pythonfmu's instance instead of freeing it.
 *
 * The front is linked with -z nodelete and never unloads pythonfmu's library: pythonfmu does
 * not survive being unloaded and loaded again in one process.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* -- the real library ------------------------------------------------------------------------ */

static void *real_lib = NULL;
static char real_path[4096];
static char load_error[4600];

#define REAL_FUNCTIONS(X) \
    X(fmi2GetTypesPlatform) X(fmi2GetVersion) X(fmi2SetDebugLogging) X(fmi2Instantiate) \
    X(fmi2FreeInstance) X(fmi2SetupExperiment) X(fmi2EnterInitializationMode) \
    X(fmi2ExitInitializationMode) X(fmi2Terminate) X(fmi2Reset) X(fmi2GetReal) \
    X(fmi2GetInteger) X(fmi2GetBoolean) X(fmi2GetString) X(fmi2SetReal) X(fmi2SetInteger) \
    X(fmi2SetBoolean) X(fmi2SetString) X(fmi2GetFMUstate) X(fmi2SetFMUstate) \
    X(fmi2FreeFMUstate) X(fmi2SerializedFMUstateSize) X(fmi2SerializeFMUstate) \
    X(fmi2DeSerializeFMUstate) X(fmi2GetDirectionalDerivative) X(fmi2SetRealInputDerivatives) \
    X(fmi2GetRealOutputDerivatives) X(fmi2DoStep) X(fmi2CancelStep) X(fmi2GetStatus) \
    X(fmi2GetRealStatus) X(fmi2GetIntegerStatus) X(fmi2GetBooleanStatus) \
    X(fmi2GetStringStatus)

#define DECLARE(f) static f##TYPE *real_##f = NULL;
REAL_FUNCTIONS(DECLARE)
#undef DECLARE

typedef void finalize_fn(void);
static finalize_fn *real_finalize = NULL;

static void release_interpreter_state(void)
{
    /* defect 1: release pythonfmu's state once, before its own two exit-time releases */
    if (real_finalize != NULL) {
        finalize_fn *f = real_finalize;
        real_finalize = NULL;
        f();
    }
}

/* The real library's path: this library's own path with "_pythonfmu" before ".so". */
static int locate_real(void)
{
    Dl_info info;
    if (dladdr(real_path, &info) == 0 || info.dli_fname == NULL) {
        snprintf(load_error, sizeof load_error, "cannot find the path of the FMU's library");
        return 0;
    }
    size_t n = strlen(info.dli_fname);
    if (n < 3 || strcmp(info.dli_fname + n - 3, ".so") != 0
        || n - 3 + sizeof "_pythonfmu.so" > sizeof real_path) {
        snprintf(load_error, sizeof load_error, "unexpected library path %s", info.dli_fname);
        return 0;
    }
    memcpy(real_path, info.dli_fname, n - 3);
    strcpy(real_path + n - 3, "_pythonfmu.so");
    return 1;
}

static int load_real(void)
{
    if (real_lib != NULL) return 1;
    if (!locate_real()) return 0;
    void *lib = dlopen(real_path, RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        snprintf(load_error, sizeof load_error, "cannot load %s: %s", real_path, dlerror());
        return 0;
    }
    /* memcpy: ISO C has no cast from an object pointer to a function pointer */
#define RESOLVE(f) { void *p = dlsym(lib, #f); memcpy(&real_##f, &p, sizeof p); }
    REAL_FUNCTIONS(RESOLVE)
#undef RESOLVE
    if (real_fmi2Instantiate == NULL || real_fmi2FreeInstance == NULL) {
        snprintf(load_error, sizeof load_error, "%s is not an FMI 2.0 library", real_path);
        return 0;  /* never dlclose: see the header */
    }
    void *fin = dlsym(lib, "finalizePythonInterpreter");
    memcpy(&real_finalize, &fin, sizeof fin);
    /* registered after the real library's static destructors, so it runs before them */
    if (real_finalize != NULL && atexit(release_interpreter_state) != 0) {
        snprintf(load_error, sizeof load_error, "cannot register the exit handler");
        return 0;
    }
    real_lib = lib;
    return 1;
}

/* -- instances -------------------------------------------------------------------------------- */

typedef struct {
    fmi2Component inner;
    fmi2CallbackFunctions host;  /* the importer's callbacks, copied (defect 2) */
    fmi2CallbackFunctions mine;  /* what pythonfmu gets: our logger, environment = this */
    fmi2Boolean logging_on;      /* the importer's wish; pythonfmu itself always logs to us */
    fmi2Status worst;            /* the worst status logged during the current call */
    int dead;                    /* pythonfmu answered fmi2Fatal (defect 4) */
    char name[256];
} Front;

static void host_log(const Front *s, fmi2Status status, const char *category, const char *text)
{
    if (s->host.logger == NULL) return;
    /* "%s": pythonfmu passes the message as the format string, and it may contain '%' */
    s->host.logger(s->host.componentEnvironment, s->name, status, category, "%s", text);
}

static void front_logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                         fmi2String category, fmi2String message, ...)
{
    Front *s = (Front *)env;
    (void)instance;
    if (s == NULL) return;
    if (status > s->worst) s->worst = status;
    /* warnings and the reasons of a failed call always reach the importer (as the native
     * twins' do); the rest on request */
    if (s->logging_on || status >= fmi2Warning)
        host_log(s, status, category, message != NULL ? message : "");
}

static fmi2Status merged(Front *s, fmi2Status returned)
{
    if (returned == fmi2Fatal) {
        s->dead = 1;
        return fmi2Fatal;
    }
    fmi2Status logged = s->worst == fmi2Fatal ? fmi2Error : s->worst;
    return logged > returned ? logged : returned;
}

static int usable(Front *s, const char *call)
{
    if (s == NULL) return 0;
    if (s->dead) {
        char text[320];
        snprintf(text, sizeof text, "%s: the instance answered fmi2Fatal before and cannot be "
                 "used any more (free it and instantiate a new one)", call);
        host_log(s, fmi2Fatal, "logStatusFatal", text);
        return 0;
    }
    s->worst = fmi2OK;
    return 1;
}

#define FORWARD(call, name, ...)                                     \
    Front *s = (Front *)(c);                                         \
    if (!usable(s, #name)) return fmi2Fatal;                         \
    if (real_##name == NULL) {                                       \
        host_log(s, fmi2Error, "logStatusError", #name " is not provided by pythonfmu"); \
        return fmi2Error;                                            \
    }                                                                \
    return merged(s, real_##name(s->inner, __VA_ARGS__))

#define FORWARD0(name)                                               \
    Front *s = (Front *)(c);                                         \
    if (!usable(s, #name)) return fmi2Fatal;                         \
    return merged(s, real_##name(s->inner))

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Front *s = calloc(1, sizeof *s);
    if (s == NULL) return NULL;
    if (functions != NULL) s->host = *functions;
    snprintf(s->name, sizeof s->name, "%s", instanceName != NULL ? instanceName : "");
    if (!load_real()) {
        host_log(s, fmi2Fatal, "logStatusFatal", load_error);
        free(s);
        return NULL;
    }
    s->mine = s->host;
    s->mine.logger = front_logger;
    s->mine.componentEnvironment = s;
    s->logging_on = loggingOn;
    /* pythonfmu logs only with loggingOn: always on, so that the front sees every refusal */
    s->inner = real_fmi2Instantiate(instanceName, fmuType, fmuGUID, fmuResourceLocation,
                                    &s->mine, visible, fmi2True);
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    return s;
}

void fmi2FreeInstance(fmi2Component c)
{
    Front *s = (Front *)c;
    if (s == NULL) return;
    if (s->dead) return;  /* leaked on purpose (defect 4); pythonfmu points into s->mine */
    real_fmi2FreeInstance(s->inner);
    free(s);
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Front *s = (Front *)c;
    (void)nCategories;
    (void)categories;
    if (!usable(s, "fmi2SetDebugLogging")) return fmi2Fatal;
    s->logging_on = loggingOn;  /* not forwarded: pythonfmu must keep logging to the front */
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    FORWARD(c, fmi2SetupExperiment, toleranceDefined, tolerance, startTime, stopTimeDefined,
            stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { FORWARD0(fmi2EnterInitializationMode); }

fmi2Status fmi2ExitInitializationMode(fmi2Component c) { FORWARD0(fmi2ExitInitializationMode); }

fmi2Status fmi2Terminate(fmi2Component c) { FORWARD0(fmi2Terminate); }

fmi2Status fmi2Reset(fmi2Component c) { FORWARD0(fmi2Reset); }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    FORWARD(c, fmi2GetReal, vr, nvr, value);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    FORWARD(c, fmi2GetInteger, vr, nvr, value);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    FORWARD(c, fmi2GetBoolean, vr, nvr, value);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    FORWARD(c, fmi2GetString, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    FORWARD(c, fmi2SetReal, vr, nvr, value);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    FORWARD(c, fmi2SetInteger, vr, nvr, value);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    FORWARD(c, fmi2SetBoolean, vr, nvr, value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    FORWARD(c, fmi2SetString, vr, nvr, value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    FORWARD(c, fmi2GetFMUstate, FMUstate);
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    FORWARD(c, fmi2SetFMUstate, FMUstate);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    FORWARD(c, fmi2FreeFMUstate, FMUstate);
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    FORWARD(c, fmi2SerializedFMUstateSize, FMUstate, size);
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    FORWARD(c, fmi2SerializeFMUstate, FMUstate, serializedState, size);
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    FORWARD(c, fmi2DeSerializeFMUstate, serializedState, size, FMUstate);
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    FORWARD(c, fmi2GetDirectionalDerivative, vUnknown_ref, nUnknown, vKnown_ref, nKnown,
            dvKnown, dvUnknown);
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    FORWARD(c, fmi2SetRealInputDerivatives, vr, nvr, order, value);
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    FORWARD(c, fmi2GetRealOutputDerivatives, vr, nvr, order, value);
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    FORWARD(c, fmi2DoStep, currentCommunicationPoint, communicationStepSize,
            noSetFMUStatePriorToCurrentPoint);
}

fmi2Status fmi2CancelStep(fmi2Component c) { FORWARD0(fmi2CancelStep); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Status *value)
{
    FORWARD(c, fmi2GetStatus, s_, value);
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Real *value)
{
    FORWARD(c, fmi2GetRealStatus, s_, value);
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Integer *value)
{
    FORWARD(c, fmi2GetIntegerStatus, s_, value);
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s_, fmi2Boolean *value)
{
    FORWARD(c, fmi2GetBooleanStatus, s_, value);
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s_, fmi2String *value)
{
    FORWARD(c, fmi2GetStringStatus, s_, value);
}
