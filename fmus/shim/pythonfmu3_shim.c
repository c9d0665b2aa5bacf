/* quadtrack's FMI 3.0 front for the pythonfmu3 0.3.4 export library.
 *
 * The FMI 3.0 twin of pythonfmu_shim.c: every FMI 3.0 Python FMU of quadtrack
 * (<Block>3.fmu) ships this library as binaries/x86_64-linux/<modelIdentifier>.so and
 * pythonfmu3's own library next to it, renamed <modelIdentifier>_pythonfmu.so. The front
 * forwards the calls a quadtrack FMU answers (Co-Simulation; Float64 and Int32 variables;
 * FMU state) and repairs what we measured in pythonfmu3 0.3.4 (docs/fmus.md):
 *
 * 1. Exit-time heap corruption, as in pythonfmu 0.7.0: the interpreter state is a static
 *    std::shared_ptr released by its C++ static destructor (run by exit()) and again by the
 *    library's ELF destructor, which reads the freed control block (valgrind: an invalid read
 *    in finalizePythonInterpreter of a 128-byte block freed by exit()). The front calls
 *    finalizePythonInterpreter() once from an exit handler registered after that library's
 *    static destructors, so it runs before them and both later releases find an empty pointer.
 * 2. Statuses: every setter answers fmi3OK whatever the slave does. The front returns the
 *    worst status the slave logged during a call when it is worse than the one returned.
 * 3. After fmi3Fatal pythonfmu3 has released its Python objects and would release them again
 *    on fmi3FreeInstance or fmi3Reset (a double free): the front refuses every later call
 *    with fmi3Fatal and leaks pythonfmu3's instance instead of freeing it.
 * 4. The start time: fmi3EnterInitializationMode drops it (the slave is never told). The
 *    front sets it first with one fmi3SetFloat64 of QT_START_TIME_VR (fmus/fmi3.py), which
 *    the slave takes as the start time in Instantiated; an importer's own call with that
 *    value reference is refused here.
 * 5. Unsupported functions: pythonfmu3 throws a C++ exception out of an extern "C" function
 *    for every function it does not implement (fmi3GetFloat32, fmi3InstantiateScheduled-
 *    Execution, the clock functions, ...), which aborts the host (std::terminate). The front
 *    answers each of them with fmi3Error and a log line, and never forwards them; likewise the
 *    getters and setters of types a quadtrack FMU has no variables of, where pythonfmu3 raises
 *    (fmi3Fatal). fmi3DoStep's eventHandlingNeeded and earlyReturn, which pythonfmu3 leaves
 *    unset, are set to fmi3False.
 *
 * FMI 3.0 passes the logger by value with its environment (no struct on the importer's
 * stack), so pythonfmu 0.7.0's callback-lifetime defect has no FMI 3.0 counterpart. The front
 * is linked with -z nodelete and never unloads pythonfmu3's library.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

#ifndef QT_START_TIME_VR
#error "QT_START_TIME_VR: the start-time value reference of fmus/fmi3.py (fmus/build.py passes it)"
#endif

/* -- the real library ------------------------------------------------------------------------ */

static void *real_lib = NULL;
static char real_path[4096];
static char load_error[4600];

#define REAL_FUNCTIONS(X) \
    X(fmi3InstantiateCoSimulation) X(fmi3FreeInstance) X(fmi3EnterInitializationMode) \
    X(fmi3ExitInitializationMode) X(fmi3Terminate) X(fmi3Reset) X(fmi3GetFloat64) \
    X(fmi3SetFloat64) X(fmi3GetInt32) X(fmi3SetInt32) X(fmi3GetFMUState) X(fmi3SetFMUState) \
    X(fmi3FreeFMUState) X(fmi3SerializedFMUStateSize) X(fmi3SerializeFMUState) \
    X(fmi3DeserializeFMUState) X(fmi3DoStep)

#define DECLARE(f) static f##TYPE *real_##f = NULL;
REAL_FUNCTIONS(DECLARE)
#undef DECLARE

typedef void finalize_fn(void);
static finalize_fn *real_finalize = NULL;

static void release_interpreter_state(void)
{
    /* defect 1: release pythonfmu3's state once, before its own two exit-time releases */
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
    int missing = 0;
    /* memcpy: ISO C has no cast from an object pointer to a function pointer */
#define RESOLVE(f) { void *p = dlsym(lib, #f); memcpy(&real_##f, &p, sizeof p); \
                     missing |= p == NULL; }
    REAL_FUNCTIONS(RESOLVE)
#undef RESOLVE
    if (missing) {
        snprintf(load_error, sizeof load_error, "%s is not an FMI 3.0 library of pythonfmu3",
                 real_path);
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
    fmi3Instance inner;
    fmi3InstanceEnvironment host_env;  /* the importer's logger and its environment */
    fmi3LogMessageCallback host_log;
    fmi3Boolean logging_on;            /* the importer's wish; pythonfmu3 always logs to us */
    fmi3Status worst;                  /* the worst status logged during the current call */
    int dead;                          /* pythonfmu3 answered fmi3Fatal (defect 3) */
    char name[256];
} Front;

static void host_log(const Front *s, fmi3Status status, const char *category, const char *text)
{
    if (s->host_log != NULL) s->host_log(s->host_env, status, category, text);
}

/* A line of the front's own: "<instance>: <text>", at status, always passed on. */
static fmi3Status front_says(Front *s, fmi3Status status, const char *text)
{
    char line[sizeof load_error + sizeof ((Front *)0)->name + 8];
    snprintf(line, sizeof line, "%s: %s", s->name, text);
    host_log(s, status, status >= fmi3Error ? "logStatusError" : "logStatusWarning", line);
    return status;
}

static void front_logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                         fmi3String message)
{
    Front *s = (Front *)env;
    if (s == NULL) return;
    if (status > s->worst) s->worst = status;
    /* the reasons of a failed call always reach the importer; the rest on request */
    if (s->logging_on || status >= fmi3Discard)
        host_log(s, status, category != NULL ? category : "", message != NULL ? message : "");
}

static fmi3Status merged(Front *s, fmi3Status returned)
{
    if (returned == fmi3Fatal) {
        s->dead = 1;
        return fmi3Fatal;
    }
    fmi3Status logged = s->worst == fmi3Fatal ? fmi3Error : s->worst;
    return logged > returned ? logged : returned;
}

static int usable(Front *s, const char *call)
{
    if (s == NULL) return 0;
    if (s->dead) {
        char text[320];
        snprintf(text, sizeof text, "%s: the instance answered fmi3Fatal before and cannot be "
                 "used any more (free it and instantiate a new one)", call);
        front_says(s, fmi3Fatal, text);
        return 0;
    }
    s->worst = fmi3OK;
    return 1;
}

#define FORWARD(name, ...)                                           \
    Front *s = (Front *)(instance);                                  \
    if (!usable(s, #name)) return s == NULL ? fmi3Error : fmi3Fatal; \
    return merged(s, real_##name(s->inner, __VA_ARGS__))

#define FORWARD0(name)                                               \
    Front *s = (Front *)(instance);                                  \
    if (!usable(s, #name)) return s == NULL ? fmi3Error : fmi3Fatal; \
    return merged(s, real_##name(s->inner))

/* A function a quadtrack FMU does not provide (defect 5): fmi3Error and why. */
static fmi3Status unsupported(fmi3Instance instance, const char *call, const char *why)
{
    Front *s = (Front *)instance;
    if (!usable(s, call)) return s == NULL ? fmi3Error : fmi3Fatal;
    char text[400];
    snprintf(text, sizeof text, "%s is not supported: %s", call, why);
    return front_says(s, fmi3Error, text);
}

#define NO_SUCH_TYPE(call, nvr, type)                                                  \
    if ((nvr) == 0 && (Front *)instance != NULL && !((Front *)instance)->dead)         \
        return fmi3OK;                                                                 \
    return unsupported(instance, call, "the FMU has no " type " variables")

#define NOT_CS(call) return unsupported(instance, call, "the FMU is Co-Simulation only, " \
                                        "without event mode, clocks or derivatives")

/* -- instantiation ------------------------------------------------------------------------------ */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    Front *s = calloc(1, sizeof *s);
    if (s == NULL) return NULL;
    s->host_env = instanceEnvironment;
    s->host_log = logMessage;
    snprintf(s->name, sizeof s->name, "%s", instanceName != NULL ? instanceName : "");
    if (!load_real()) {
        front_says(s, fmi3Fatal, load_error);
        free(s);
        return NULL;
    }
    if (eventModeUsed) {
        front_says(s, fmi3Error, "fmi3InstantiateCoSimulation: eventModeUsed is not supported "
                   "(the FMU has no event mode)");
        free(s);
        return NULL;
    }
    s->logging_on = loggingOn;
    /* pythonfmu3 logs everything but its debug messages anyway; no intermediate updates */
    s->inner = real_fmi3InstantiateCoSimulation(instanceName, instantiationToken, resourcePath,
                                                visible, fmi3True, fmi3False,
                                                earlyReturnAllowed, NULL, 0, s, front_logger,
                                                NULL);
    if (s->inner == NULL) {
        free(s);
        return NULL;
    }
    return s;
}

fmi3Instance fmi3InstantiateModelExchange(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL) {
        char text[400];
        snprintf(text, sizeof text, "%s: fmi3InstantiateModelExchange is not supported: the FMU "
                 "is Co-Simulation only", instanceName != NULL ? instanceName : "");
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    /* pythonfmu3 throws here, which would abort the host */
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    if (logMessage != NULL) {
        char text[400];
        snprintf(text, sizeof text, "%s: fmi3InstantiateScheduledExecution is not supported: the "
                 "FMU is Co-Simulation only", instanceName != NULL ? instanceName : "");
        logMessage(instanceEnvironment, fmi3Error, "logStatusError", text);
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Front *s = (Front *)instance;
    if (s == NULL) return;
    if (s->dead) return;  /* leaked on purpose (defect 3); pythonfmu3 points at s */
    real_fmi3FreeInstance(s->inner);
    free(s);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Front *s = (Front *)instance;
    (void)nCategories;
    (void)categories;
    if (!usable(s, "fmi3SetDebugLogging")) return s == NULL ? fmi3Error : fmi3Fatal;
    s->logging_on = loggingOn;  /* not forwarded: pythonfmu3 must keep logging to the front */
    return fmi3OK;
}

/* -- the call sequence ---------------------------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Front *s = (Front *)instance;
    if (!usable(s, "fmi3EnterInitializationMode")) return s == NULL ? fmi3Error : fmi3Fatal;
    /* defect 4: the start time first (taken in Instantiated only, ignored elsewhere) */
    const fmi3ValueReference vr = QT_START_TIME_VR;
    fmi3Status status = merged(s, real_fmi3SetFloat64(s->inner, &vr, 1, &startTime, 1));
    if (status >= fmi3Error) return status;
    s->worst = fmi3OK;
    fmi3Status entered = merged(s, real_fmi3EnterInitializationMode(
        s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
    return entered > status ? entered : status;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    FORWARD0(fmi3ExitInitializationMode);
}

fmi3Status fmi3Terminate(fmi3Instance instance) { FORWARD0(fmi3Terminate); }

fmi3Status fmi3Reset(fmi3Instance instance) { FORWARD0(fmi3Reset); }

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Front *s = (Front *)instance;
    if (!usable(s, "fmi3DoStep")) return s == NULL ? fmi3Error : fmi3Fatal;
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL
        || lastSuccessfulTime == NULL)
        return front_says(s, fmi3Error, "fmi3DoStep: NULL output argument");
    *eventHandlingNeeded = fmi3False;  /* pythonfmu3 leaves these two unset */
    *earlyReturn = fmi3False;
    *terminateSimulation = fmi3False;
    return merged(s, real_fmi3DoStep(s->inner, currentCommunicationPoint, communicationStepSize,
                                     noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded,
                                     terminateSimulation, earlyReturn, lastSuccessfulTime));
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) { NOT_CS("fmi3EnterStepMode"); }

fmi3Status fmi3EnterEventMode(fmi3Instance instance) { NOT_CS("fmi3EnterEventMode"); }

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3EnterConfigurationMode", "the FMU has no structural "
                       "parameters");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "fmi3ExitConfigurationMode", "the FMU has no structural "
                       "parameters");
}

/* -- getters and setters ------------------------------------------------------------------------ */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    FORWARD(fmi3GetFloat64, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    Front *s = (Front *)instance;
    if (!usable(s, "fmi3SetFloat64")) return s == NULL ? fmi3Error : fmi3Fatal;
    for (size_t k = 0; k < nValueReferences; k++) {
        if (valueReferences != NULL && valueReferences[k] == QT_START_TIME_VR) {
            char text[160];  /* the front's own channel (defect 4), not the importer's */
            snprintf(text, sizeof text, "fmi3SetFloat64: value reference %u does not exist; it "
                     "cannot be set", (unsigned)QT_START_TIME_VR);
            return front_says(s, fmi3Error, text);
        }
    }
    return merged(s, real_fmi3SetFloat64(s->inner, valueReferences, nValueReferences, values,
                                         nValues));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    FORWARD(fmi3GetInt32, valueReferences, nValueReferences, values, nValues);
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    FORWARD(fmi3SetInt32, valueReferences, nValueReferences, values, nValues);
}

/* the types a quadtrack FMU has no variables of: pythonfmu3 would abort or answer Fatal */
#define ABSENT_TYPE(suffix, ctype, label)                                                   \
    fmi3Status fmi3Get##suffix(fmi3Instance instance, const fmi3ValueReference vr[],        \
                               size_t nvr, ctype values[], size_t nValues)                  \
    {                                                                                       \
        (void)vr; (void)values; (void)nValues;                                              \
        NO_SUCH_TYPE("fmi3Get" #suffix, nvr, label);                                        \
    }                                                                                       \
    fmi3Status fmi3Set##suffix(fmi3Instance instance, const fmi3ValueReference vr[],        \
                               size_t nvr, const ctype values[], size_t nValues)            \
    {                                                                                       \
        (void)vr; (void)values; (void)nValues;                                              \
        NO_SUCH_TYPE("fmi3Set" #suffix, nvr, label);                                        \
    }

ABSENT_TYPE(Float32, fmi3Float32, "Float32")
ABSENT_TYPE(Int8, fmi3Int8, "Int8")
ABSENT_TYPE(UInt8, fmi3UInt8, "UInt8")
ABSENT_TYPE(Int16, fmi3Int16, "Int16")
ABSENT_TYPE(UInt16, fmi3UInt16, "UInt16")
ABSENT_TYPE(UInt32, fmi3UInt32, "UInt32")
ABSENT_TYPE(Int64, fmi3Int64, "Int64")
ABSENT_TYPE(UInt64, fmi3UInt64, "UInt64")
ABSENT_TYPE(Boolean, fmi3Boolean, "Boolean")
ABSENT_TYPE(String, fmi3String, "String")
#undef ABSENT_TYPE

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[],
                         size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    NO_SUCH_TYPE("fmi3GetBinary", nValueReferences, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[],
                         const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    NO_SUCH_TYPE("fmi3SetBinary", nValueReferences, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences; (void)values;
    NO_SUCH_TYPE("fmi3GetClock", nValueReferences, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences; (void)values;
    NO_SUCH_TYPE("fmi3SetClock", nValueReferences, "Clock");
}

/* -- FMU state ------------------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    FORWARD(fmi3GetFMUState, FMUState);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    FORWARD(fmi3SetFMUState, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    FORWARD(fmi3FreeFMUState, FMUState);
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    FORWARD(fmi3SerializedFMUStateSize, FMUState, size);
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    FORWARD(fmi3SerializeFMUState, FMUState, serializedState, size);
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    FORWARD(fmi3DeserializeFMUState, serializedState, size, FMUState);
}

/* -- what a Co-Simulation FMU without events, clocks or derivatives does not provide ---------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference; (void)nDependencies;
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies", "the dependencies are "
                       "in modelDescription.xml (ModelStructure)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return unsupported(instance, "fmi3GetVariableDependencies", "the dependencies are in "
                       "modelDescription.xml (ModelStructure)");
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    NOT_CS("fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    NOT_CS("fmi3GetAdjointDerivative");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    NOT_CS("fmi3GetOutputDerivatives");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)intervals; (void)qualifiers;
    NOT_CS("fmi3GetIntervalDecimal");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions; (void)qualifiers;
    NOT_CS("fmi3GetIntervalFraction");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    NOT_CS("fmi3GetShiftDecimal");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_CS("fmi3GetShiftFraction");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)vr; (void)nvr; (void)intervals;
    NOT_CS("fmi3SetIntervalDecimal");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_CS("fmi3SetIntervalFraction");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)nvr; (void)shifts;
    NOT_CS("fmi3SetShiftDecimal");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)nvr; (void)counters; (void)resolutions;
    NOT_CS("fmi3SetShiftFraction");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    NOT_CS("fmi3EvaluateDiscreteStates");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    NOT_CS("fmi3UpdateDiscreteStates");
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    NOT_CS("fmi3EnterContinuousTimeMode");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    NOT_CS("fmi3CompletedIntegratorStep");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    NOT_CS("fmi3SetTime");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    NOT_CS("fmi3SetContinuousStates");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives; (void)nContinuousStates;
    NOT_CS("fmi3GetContinuousStateDerivatives");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    (void)eventIndicators; (void)nEventIndicators;
    NOT_CS("fmi3GetEventIndicators");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates; (void)nContinuousStates;
    NOT_CS("fmi3GetContinuousStates");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals; (void)nContinuousStates;
    NOT_CS("fmi3GetNominalsOfContinuousStates");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    NOT_CS("fmi3GetNumberOfEventIndicators");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    NOT_CS("fmi3GetNumberOfContinuousStates");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference; (void)activationTime;
    NOT_CS("fmi3ActivateModelPartition");
}
