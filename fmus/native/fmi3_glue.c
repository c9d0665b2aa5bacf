/* The FMI 3.0 functions of every quadtrack native twin, written once: the FMI 3.0 face of the
 * same core (qt_glue.h) and the same model file as the block's FMI 2.0 twin (fmi2_glue.c).
 *
 * The mapping from FMI 2.0 (docs/native.md):
 *   - fmi3EnterInitializationMode takes the start time fmi2SetupExperiment took; after
 *     fmi3ExitInitializationMode a Co-Simulation instance is in Step Mode (there is no event
 *     mode: hasEventMode="false", and an importer that asks for one is refused at
 *     instantiation), a Model Exchange instance (the plant) in Event Mode;
 *   - Real is Float64 (fmi3Get/SetFloat64), Integer is Int32 (the Integer parameters); every
 *     variable is a scalar, so nValues must equal nValueReferences; the value references are
 *     the FMI 2.0 twin's, the independent variable `time` right after the block's own
 *     (QT_TIME_VR, as in the Python FMU), then the plant's derivatives;
 *   - the instantiation token is the GUID; messages say "fmi3..." and name the stepping state
 *     as FMI 3.0 does (fmus/states.py); every other call, status and log line is the FMI 2.0 twin's;
 *   - what FMI 3.0 adds and a block does not have (clocks, arrays, Binary, configuration mode,
 *     scheduled execution, intermediate update, early return) is refused with Error and a log
 *     line, never a crash;
 *   - a clocked twin (QT_CLOCKED, fmus/clocks.py: a controller with the input clock `tick`)
 *     has event mode instead: it must be instantiated with eventModeUsed (FMI 3.0 requires it
 *     of an FMU with clocks), leaves initialization in Event Mode, alternates Event Mode
 *     (fmi3EnterEventMode) and Step Mode (fmi3EnterStepMode), and steps its model once per
 *     activation (fmi3SetClock, then fmi3UpdateDiscreteStates) over the interval T_tick,
 *     which fmi3GetIntervalDecimal reports; fmi3DoStep only moves its time;
 *   - a careless host's call is refused as the FMI 2.0 twin refuses it (qt_guard.h, through the
 *     core): every instance and FMU state handle is looked up in the registry, never followed.
 * Every FMI 3.0 function is exported (importers such as fmpy bind them all).
 */
#include "fmi3Functions.h"

#define QT_FMI_VERSION 3

#define QT_LOG_PRINTF 0
#define QT_FRONT_FIELDS                                                                      \
    fmi3InstanceEnvironment env;                                                             \
    fmi3LogMessageCallback log;
#include "qt_glue.h"

static void front_log(Instance *c, int status, const char *category, const char *text)
{
    if (c->log) c->log(c->env, (fmi3Status)status, category, text);
}

#define S(x) ((fmi3Status)(x))

/* nValues must be nValueReferences: the FMU has scalars only. */
static int scalars(Instance *c, const char *call, size_t nvr, size_t nvalues)
{
    if (nvr == nvalues) return QS_OK;
    return refuse(c, "%s: %zu values for %zu value references (every variable is a scalar)",
                  call, nvalues, nvr);
}

/* A call about something the block does not have: nothing to do for an empty list, else a
 * refusal. */
#define NONE_OF(call, what, n)                                                               \
    do {                                                                                     \
        Instance *c = qt_instance(instance);                                                 \
        if (!c) return fmi3Error;                                                            \
        return (n) ? S(refuse(c, call ": the FMU has no " what)) : fmi3OK;                   \
    } while (0)

#define NOT_PROVIDED(call, what)                                                             \
    do {                                                                                     \
        Instance *c = qt_instance(instance);                                                 \
        if (!c) return fmi3Error;                                                            \
        return S(refuse(c, call ": " what));                                                 \
    } while (0)

/* A clock call the clocked twin does not offer: its clock's interval and shift are decimal
 * and follow its parameters (fmi3GetIntervalDecimal, fmi3GetShiftDecimal). */
#ifdef QT_CLOCKED
#define CLOCK_FIXED(call, n)                                                                 \
    do {                                                                                     \
        Instance *c = qt_instance(instance);                                                 \
        if (!c) return fmi3Error;                                                            \
        return (n) ? S(refuse(c, call ": " QT_CLOCK_FIXED)) : fmi3OK; /* fmus/clocks.py */   \
    } while (0)
#else
#define CLOCK_FIXED(call, n) NONE_OF(call, "clocks", n)
#endif

/* -- inquire version, logging, instantiation --------------------------------------------------- */

FMI3_Export const char *fmi3GetVersion(void) { return fmi3Version; }

FMI3_Export fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                                           size_t nCategories, const fmi3String categories[])
{
    Instance *c = qt_instance(instance);
    (void)nCategories;
    (void)categories;
    if (!c) return fmi3Error;
    c->logging_on = loggingOn != fmi3False;
    return fmi3OK;
}

/* The instance, or NULL (logged) for a wrong token or an interface the block lacks. */
/* The instance's handle, or NULL (logged) for a wrong token, an interface the block lacks
 * (`type`: QT_MODEL_EXCHANGE or QT_CO_SIMULATION) or what the FMI 3.0 call asks and the block
 * cannot give (`refused`). */
static fmi3Instance instantiate(fmi3String instanceName, fmi3String instantiationToken,
                                fmi3Boolean loggingOn, fmi3InstanceEnvironment env,
                                fmi3LogMessageCallback logMessage, int type,
                                const char *refused)
{
    Instance *c = NULL;
    char line[TEXT];
    const char *problem;
    if (!instanceName) return NULL;
    problem = qt_token_problem(instantiationToken);
    if (!problem) problem = refused ? refused : qt_interface_problem(type, QT_ME_TOO);
    if (!problem) c = new_instance(instanceName, loggingOn != fmi3False, &problem);
    if (!c) {
        if (problem && logMessage) {
            snprintf(line, sizeof line, "%s '%s': %s", QT_MODEL_IDENTIFIER, instanceName,
                     problem);
            logMessage(env, fmi3Error, "logStatusError", line);
        }
        return NULL;
    }
    c->env = env;
    c->log = logMessage;
    instantiated_state(c, type == QT_MODEL_EXCHANGE);
    return c->handle;
}

FMI3_Export fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                                      fmi3String instantiationToken,
                                                      fmi3String resourcePath,
                                                      fmi3Boolean visible, fmi3Boolean loggingOn,
                                                      fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage)
{
    (void)resourcePath;
    (void)visible;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, QT_MODEL_EXCHANGE, NULL);
}

FMI3_Export fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate)
{
    const char *problem = NULL;
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* allowed, never used: a step always runs to its end */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
#ifdef QT_CLOCKED
    if (!eventModeUsed)
        problem = QT_NO_EVENT_MODE; /* fmus/clocks.py */
#else
    if (eventModeUsed) problem = "event mode is not supported (hasEventMode=false)";
#endif
    else if (nRequiredIntermediateVariables)
        problem = "intermediate variables are not provided (providesIntermediateUpdate=false)";
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, QT_CO_SIMULATION, problem);
}

FMI3_Export fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)resourcePath;
    (void)visible;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    return instantiate(instanceName, instantiationToken, loggingOn, instanceEnvironment,
                       logMessage, QT_CO_SIMULATION, "scheduled execution is not supported");
}

FMI3_Export void fmi3FreeInstance(fmi3Instance instance) { free_instance(instance); }

/* -- the call sequence -------------------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3EnterInitializationMode(fmi3Instance instance,
                                                   fmi3Boolean toleranceDefined,
                                                   fmi3Float64 tolerance, fmi3Float64 startTime,
                                                   fmi3Boolean stopTimeDefined,
                                                   fmi3Float64 stopTime)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (!allowed(c, "fmi3EnterInitializationMode", ALLOWED(EnterInitializationMode))) return fmi3Error;
    if (setup_experiment(c, "fmi3EnterInitializationMode", toleranceDefined, tolerance,
                         startTime, stopTimeDefined, stopTime) != QS_OK)
        return fmi3Error;
    c->s.phase = QT_NEXT_EnterInitializationMode;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(exit_initialization(c));
}

FMI3_Export fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
#ifdef QT_HAS_ME
    if (c->s.me) return S(enter_event_mode(c));
#endif
#ifdef QT_CLOCKED
    return S(enter_event_mode_cs(c));
#else
    return S(refuse(c, "fmi3EnterEventMode: a Co-Simulation instance has no event mode "
                       "(hasEventMode=false)"));
#endif
}

FMI3_Export fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(terminate(c));
}

FMI3_Export fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    instantiated_state(c, c->s.me);
    return fmi3OK;
}

/* -- get and set -------------------------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3GetFloat64(fmi3Instance instance,
                                      const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, fmi3Float64 values[],
                                      size_t nValues)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (scalars(c, "fmi3GetFloat64", nValueReferences, nValues) != QS_OK) return fmi3Error;
    return S(get_values(c, "fmi3GetFloat64", valueReferences, nValueReferences, values, NULL));
}

FMI3_Export fmi3Status fmi3GetInt32(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (scalars(c, "fmi3GetInt32", nValueReferences, nValues) != QS_OK) return fmi3Error;
    return S(get_values(c, "fmi3GetInt32", valueReferences, nValueReferences, NULL, values));
}

FMI3_Export fmi3Status fmi3SetFloat64(fmi3Instance instance,
                                      const fmi3ValueReference valueReferences[],
                                      size_t nValueReferences, const fmi3Float64 values[],
                                      size_t nValues)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (scalars(c, "fmi3SetFloat64", nValueReferences, nValues) != QS_OK) return fmi3Error;
    return S(set_reals(c, "fmi3SetFloat64", valueReferences, nValueReferences, values));
}

FMI3_Export fmi3Status fmi3SetInt32(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 values[],
                                    size_t nValues)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (scalars(c, "fmi3SetInt32", nValueReferences, nValues) != QS_OK) return fmi3Error;
    return S(set_integers(c, "fmi3SetInt32", valueReferences, nValueReferences, values));
}

/* Boolean and String: the FMU has none, and a value reference is refused as in FMI 2.0. */
#define TYPELESS(T, ctype, cnst, letter)                                                     \
    FMI3_Export fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[],   \
                                      size_t nvr, ctype values[], size_t nValues)             \
    {                                                                                        \
        Instance *c = qt_instance(instance);                                                 \
        if (!c) return fmi3Error;                                                            \
        if (scalars(c, "fmi3Get" #T, nvr, nValues) != QS_OK) return fmi3Error;               \
        return S(no_values(c, "fmi3Get" #T, letter, vr, nvr, values));                       \
    }                                                                                        \
    FMI3_Export fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[],   \
                                      size_t nvr, cnst ctype values[], size_t nValues)        \
    {                                                                                        \
        Instance *c = qt_instance(instance);                                                 \
        if (!c) return fmi3Error;                                                            \
        if (scalars(c, "fmi3Set" #T, nvr, nValues) != QS_OK) return fmi3Error;               \
        return S(no_values(c, "fmi3Set" #T, letter, vr, nvr, values));                       \
    }

TYPELESS(Boolean, fmi3Boolean, const, 'B')
TYPELESS(String, fmi3String, const, 'S')

/* The other types FMI 3.0 adds: the FMU has no variables of them. */
#define NO_VARIABLES(T, ctype, cnst)                                                         \
    FMI3_Export fmi3Status fmi3Get##T(fmi3Instance instance, const fmi3ValueReference vr[],   \
                                      size_t nvr, ctype values[], size_t nValues)             \
    {                                                                                        \
        (void)vr;                                                                            \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        NONE_OF("fmi3Get" #T, #T " variables", nvr);                                         \
    }                                                                                        \
    FMI3_Export fmi3Status fmi3Set##T(fmi3Instance instance, const fmi3ValueReference vr[],   \
                                      size_t nvr, cnst ctype values[], size_t nValues)        \
    {                                                                                        \
        (void)vr;                                                                            \
        (void)values;                                                                        \
        (void)nValues;                                                                       \
        NONE_OF("fmi3Set" #T, #T " variables", nvr);                                         \
    }

NO_VARIABLES(Float32, fmi3Float32, const)
NO_VARIABLES(Int8, fmi3Int8, const)
NO_VARIABLES(UInt8, fmi3UInt8, const)
NO_VARIABLES(Int16, fmi3Int16, const)
NO_VARIABLES(UInt16, fmi3UInt16, const)
NO_VARIABLES(UInt32, fmi3UInt32, const)
NO_VARIABLES(Int64, fmi3Int64, const)
NO_VARIABLES(UInt64, fmi3UInt64, const)

FMI3_Export fmi3Status fmi3GetBinary(fmi3Instance instance,
                                     const fmi3ValueReference valueReferences[],
                                     size_t nValueReferences, size_t valueSizes[],
                                     fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    NONE_OF("fmi3GetBinary", "Binary variables", nValueReferences);
}

FMI3_Export fmi3Status fmi3SetBinary(fmi3Instance instance,
                                     const fmi3ValueReference valueReferences[],
                                     size_t nValueReferences, const size_t valueSizes[],
                                     const fmi3Binary values[], size_t nValues)
{
    (void)valueReferences;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    NONE_OF("fmi3SetBinary", "Binary variables", nValueReferences);
}

#ifdef QT_CLOCKED
/* QS_OK if every value reference of a clock call is the clock's and the arrays are given. */
static int clock_refs(Instance *c, const char *call, const fmi3ValueReference vr[], size_t n,
                      const void *values)
{
    size_t k;
    if (n && (!vr || !values)) return refuse(c, "%s: NULL array", call);
    for (k = 0; k < n; k++)
        if (vr[k] != QT_CLOCK_VR)
            return refuse(c, "%s: value reference %u is not a clock (the clock %s is %u)",
                          call, (unsigned)vr[k], QT_NAME[QT_CLOCK_VR], (unsigned)QT_CLOCK_VR);
    return QS_OK;
}
#endif

FMI3_Export fmi3Status fmi3GetClock(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
#ifdef QT_CLOCKED
    {
        Instance *c = qt_instance(instance);
        if (!c) return fmi3Error;
        if (clock_refs(c, "fmi3GetClock", valueReferences, nValueReferences, values) != QS_OK)
            return fmi3Error;
        return nValueReferences ? S(refuse(c, "fmi3GetClock: %s is an input clock (set it "
                                              "with fmi3SetClock)", QT_NAME[QT_CLOCK_VR]))
                                : fmi3OK;
    }
#else
    NONE_OF("fmi3GetClock", "clocks", nValueReferences);
#endif
}

/* A clocked twin: fmi3True activates the clock in this Event Mode (the model steps at the next
 * fmi3UpdateDiscreteStates), fmi3False leaves it inactive. */
FMI3_Export fmi3Status fmi3SetClock(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences;
    (void)values;
#ifdef QT_CLOCKED
    {
        Instance *c = qt_instance(instance);
        size_t k;
        if (!c) return fmi3Error;
        if (clock_refs(c, "fmi3SetClock", valueReferences, nValueReferences, values) != QS_OK)
            return fmi3Error;
        if (!allowed(c, "fmi3SetClock", ALLOWED(SetClock))) return fmi3Error;
        for (k = 0; k < nValueReferences; k++)
            if (values[k]) c->s.clock_active = 1;
        if (c->s.clock_active) c->s.cache_valid = 0; /* the tick's outputs: computed anew */
        return fmi3OK;
    }
#else
    NONE_OF("fmi3SetClock", "clocks", nValueReferences);
#endif
}

/* -- variable dependencies, derivatives, configuration ----------------------------------------- */

FMI3_Export fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                                           fmi3ValueReference valueReference,
                                                           size_t *nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    NOT_PROVIDED("fmi3GetNumberOfVariableDependencies",
                 "the dependencies are in modelDescription.xml (ModelStructure)");
}

FMI3_Export fmi3Status fmi3GetVariableDependencies(fmi3Instance instance,
                                                   fmi3ValueReference dependent,
                                                   size_t elementIndicesOfDependent[],
                                                   fmi3ValueReference independents[],
                                                   size_t elementIndicesOfIndependents[],
                                                   fmi3DependencyKind dependencyKinds[],
                                                   size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    NOT_PROVIDED("fmi3GetVariableDependencies",
                 "the dependencies are in modelDescription.xml (ModelStructure)");
}

FMI3_Export fmi3Status fmi3GetDirectionalDerivative(
    fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED("fmi3GetDirectionalDerivative", "directional derivatives are not provided");
}

FMI3_Export fmi3Status fmi3GetAdjointDerivative(
    fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    NOT_PROVIDED("fmi3GetAdjointDerivative", "adjoint derivatives are not provided");
}

FMI3_Export fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    NOT_PROVIDED("fmi3EnterConfigurationMode", "the FMU has no structural parameters");
}

FMI3_Export fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    NOT_PROVIDED("fmi3ExitConfigurationMode", "the FMU has no structural parameters");
}

/* -- clocks ------------------------------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance,
                                              const fmi3ValueReference valueReferences[],
                                              size_t nValueReferences, fmi3Float64 intervals[],
                                              fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)intervals;
    (void)qualifiers;
#ifdef QT_CLOCKED
    {
        /* the interval is the fixed parameter T_tick: new in Initialization Mode (where the
         * importer reads it), unchanged after it (FMI 3.0, a fixed clock's qualifiers) */
        Instance *c = qt_instance(instance);
        size_t k;
        if (!c) return fmi3Error;
        if (clock_refs(c, "fmi3GetIntervalDecimal", valueReferences, nValueReferences,
                       intervals) != QS_OK)
            return fmi3Error;
        if (nValueReferences && !qualifiers)
            return S(refuse(c, "fmi3GetIntervalDecimal: NULL array"));
        if (!allowed(c, "fmi3GetIntervalDecimal", ALLOWED(GetInterval))) return fmi3Error;
        for (k = 0; k < nValueReferences; k++) {
            intervals[k] = c->s.r[QT_INTERVAL_VR];
            qualifiers[k] = c->s.phase == INIT ? fmi3IntervalChanged : fmi3IntervalUnchanged;
        }
        return fmi3OK;
    }
#else
    NONE_OF("fmi3GetIntervalDecimal", "clocks", nValueReferences);
#endif
}

FMI3_Export fmi3Status fmi3GetIntervalFraction(fmi3Instance instance,
                                               const fmi3ValueReference valueReferences[],
                                               size_t nValueReferences, fmi3UInt64 counters[],
                                               fmi3UInt64 resolutions[],
                                               fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    CLOCK_FIXED("fmi3GetIntervalFraction", nValueReferences);
}

FMI3_Export fmi3Status fmi3GetShiftDecimal(fmi3Instance instance,
                                           const fmi3ValueReference valueReferences[],
                                           size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)shifts;
#ifdef QT_CLOCKED
    {
        Instance *c = qt_instance(instance);
        size_t k;
        if (!c) return fmi3Error;
        if (clock_refs(c, "fmi3GetShiftDecimal", valueReferences, nValueReferences, shifts)
            != QS_OK)
            return fmi3Error;
        if (!allowed(c, "fmi3GetShiftDecimal", ALLOWED(GetInterval))) return fmi3Error;
        for (k = 0; k < nValueReferences; k++) shifts[k] = QT_SHIFT;
        return fmi3OK;
    }
#else
    NONE_OF("fmi3GetShiftDecimal", "clocks", nValueReferences);
#endif
}

FMI3_Export fmi3Status fmi3GetShiftFraction(fmi3Instance instance,
                                            const fmi3ValueReference valueReferences[],
                                            size_t nValueReferences, fmi3UInt64 counters[],
                                            fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    CLOCK_FIXED("fmi3GetShiftFraction", nValueReferences);
}

FMI3_Export fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance,
                                              const fmi3ValueReference valueReferences[],
                                              size_t nValueReferences,
                                              const fmi3Float64 intervals[])
{
    (void)valueReferences;
    (void)intervals;
    CLOCK_FIXED("fmi3SetIntervalDecimal", nValueReferences);
}

FMI3_Export fmi3Status fmi3SetIntervalFraction(fmi3Instance instance,
                                               const fmi3ValueReference valueReferences[],
                                               size_t nValueReferences,
                                               const fmi3UInt64 counters[],
                                               const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    CLOCK_FIXED("fmi3SetIntervalFraction", nValueReferences);
}

FMI3_Export fmi3Status fmi3SetShiftDecimal(fmi3Instance instance,
                                           const fmi3ValueReference valueReferences[],
                                           size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences;
    (void)shifts;
    CLOCK_FIXED("fmi3SetShiftDecimal", nValueReferences);
}

FMI3_Export fmi3Status fmi3SetShiftFraction(fmi3Instance instance,
                                            const fmi3ValueReference valueReferences[],
                                            size_t nValueReferences,
                                            const fmi3UInt64 counters[],
                                            const fmi3UInt64 resolutions[])
{
    (void)valueReferences;
    (void)counters;
    (void)resolutions;
    CLOCK_FIXED("fmi3SetShiftFraction", nValueReferences);
}

FMI3_Export fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    NOT_PROVIDED("fmi3EvaluateDiscreteStates", "the FMU has no clocks");
}

FMI3_Export fmi3Status fmi3ActivateModelPartition(fmi3Instance instance,
                                                  fmi3ValueReference clockReference,
                                                  fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    NOT_PROVIDED("fmi3ActivateModelPartition", "scheduled execution is not supported");
}

/* fmi2NewDiscreteStates: no events, a smooth model. */
FMI3_Export fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance,
                                                fmi3Boolean *discreteStatesNeedUpdate,
                                                fmi3Boolean *terminateSimulation,
                                                fmi3Boolean *nominalsOfContinuousStatesChanged,
                                                fmi3Boolean *valuesOfContinuousStatesChanged,
                                                fmi3Boolean *nextEventTimeDefined,
                                                fmi3Float64 *nextEventTime)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (!allowed(c, "fmi3UpdateDiscreteStates", ALLOWED(UpdateDiscreteStates))) return fmi3Error;
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged
        || !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return S(refuse(c, "fmi3UpdateDiscreteStates: NULL argument"));
    *discreteStatesNeedUpdate = fmi3False; /* a fixed point after one call */
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False; /* the clock is the importer's to activate */
    *nextEventTime = 0.0;
#ifdef QT_CLOCKED
    if (c->s.clock_active) return S(tick(c));
#endif
    return fmi3OK;
}

/* -- FMU state ---------------------------------------------------------------------------------- */

FMI3_Export fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(get_state(c, "fmi3GetFMUState", FMUState));
}

FMI3_Export fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(set_state(c, "fmi3SetFMUState", FMUState));
}

FMI3_Export fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(free_state(c, "fmi3FreeFMUState", FMUState));
}

FMI3_Export fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState,
                                                  size_t *size)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(serialized_size(c, "fmi3SerializedFMUStateSize", FMUState, size));
}

FMI3_Export fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                             fmi3Byte serializedState[], size_t size)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(serialize_state(c, "fmi3SerializeFMUState", FMUState, serializedState, size));
}

FMI3_Export fmi3Status fmi3DeserializeFMUState(fmi3Instance instance,
                                               const fmi3Byte serializedState[], size_t size,
                                               fmi3FMUState *FMUState)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(deserialize_state(c, "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

/* -- Co-Simulation ------------------------------------------------------------------------------ */

FMI3_Export fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
#ifdef QT_CLOCKED
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    return S(enter_step_mode(c));
#endif
    NOT_PROVIDED("fmi3EnterStepMode", "the FMU has no event mode in Co-Simulation "
                                      "(hasEventMode=false): fmi3ExitInitializationMode leads "
                                      "to Step Mode");
}

FMI3_Export fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                                const fmi3ValueReference valueReferences[],
                                                size_t nValueReferences, const fmi3Int32 orders[],
                                                fmi3Float64 values[], size_t nValues)
{
    Instance *c = qt_instance(instance);
    (void)valueReferences;
    (void)orders;
    (void)values;
    (void)nValues;
    if (!c) return fmi3Error;
    if (!allowed(c, "fmi3GetOutputDerivatives", ALLOWED(GetValues))) return fmi3Error;
    return nValueReferences ? S(refuse(c, "output derivatives are not provided")) : fmi3OK;
}

FMI3_Export fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                                  fmi3Float64 communicationStepSize,
                                  fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                  fmi3Boolean *eventHandlingNeeded,
                                  fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                                  fmi3Float64 *lastSuccessfulTime)
{
    Instance *c = qt_instance(instance);
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return S(refuse(c, "fmi3DoStep: NULL argument"));
    status = do_step(c, currentCommunicationPoint, communicationStepSize);
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False; /* a block never asks to end the simulation */
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->s.time; /* t + h after a step, t after a refused one */
    return S(status);
}

/* -- Model Exchange (the plant only) ------------------------------------------------------------ */
#ifdef QT_HAS_ME
#define ME_CALL(expr) return S(expr)
#else
#define ME_CALL(expr) return S(refuse(c, "the FMU has no Model Exchange interface"))
#endif

FMI3_Export fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    ME_CALL(enter_continuous_time_mode(c));
}

FMI3_Export fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                                   fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi3Boolean *enterEventMode,
                                                   fmi3Boolean *terminateSimulation)
{
    Instance *c = qt_instance(instance);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi3Error;
    if (need(c, "fmi3CompletedIntegratorStep", enterEventMode, "enterEventMode") != QS_OK
        || need(c, "fmi3CompletedIntegratorStep", terminateSimulation, "terminateSimulation")
               != QS_OK)
        return fmi3Error;
    *enterEventMode = fmi3False;
    *terminateSimulation = fmi3False;
    ME_CALL(completed_integrator_step(c));
}

FMI3_Export fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    Instance *c = qt_instance(instance);
    (void)time;
    if (!c) return fmi3Error;
    ME_CALL(set_time(c, time));
}

FMI3_Export fmi3Status fmi3SetContinuousStates(fmi3Instance instance,
                                               const fmi3Float64 continuousStates[],
                                               size_t nContinuousStates)
{
    Instance *c = qt_instance(instance);
    (void)continuousStates;
    (void)nContinuousStates;
    if (!c) return fmi3Error;
    ME_CALL(set_continuous_states(c, continuousStates, nContinuousStates));
}

FMI3_Export fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance,
                                                         fmi3Float64 derivatives[],
                                                         size_t nContinuousStates)
{
    Instance *c = qt_instance(instance);
    (void)derivatives;
    (void)nContinuousStates;
    if (!c) return fmi3Error;
    ME_CALL(get_derivatives(c, "fmi3GetContinuousStateDerivatives", derivatives,
                            nContinuousStates));
}

FMI3_Export fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                              size_t nEventIndicators)
{
    (void)eventIndicators;
    NONE_OF("fmi3GetEventIndicators", "event indicators", nEventIndicators);
}

FMI3_Export fmi3Status fmi3GetContinuousStates(fmi3Instance instance,
                                               fmi3Float64 continuousStates[],
                                               size_t nContinuousStates)
{
    Instance *c = qt_instance(instance);
    (void)continuousStates;
    (void)nContinuousStates;
    if (!c) return fmi3Error;
    ME_CALL(get_continuous_states(c, continuousStates, nContinuousStates));
}

FMI3_Export fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance,
                                                         fmi3Float64 nominals[],
                                                         size_t nContinuousStates)
{
    Instance *c = qt_instance(instance);
    (void)nominals;
    (void)nContinuousStates;
    if (!c) return fmi3Error;
    ME_CALL(get_nominals(c, nominals, nContinuousStates));
}

FMI3_Export fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance,
                                                      size_t *nEventIndicators)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (need(c, "fmi3GetNumberOfEventIndicators", nEventIndicators, "nEventIndicators") != QS_OK)
        return fmi3Error;
    *nEventIndicators = 0;
    return fmi3OK;
}

FMI3_Export fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance,
                                                       size_t *nContinuousStates)
{
    Instance *c = qt_instance(instance);
    if (!c) return fmi3Error;
    if (need(c, "fmi3GetNumberOfContinuousStates", nContinuousStates, "nContinuousStates")
        != QS_OK)
        return fmi3Error;
#ifdef QT_HAS_ME
    *nContinuousStates = QT_NCONT;
#else
    *nContinuousStates = 0;
#endif
    return fmi3OK;
}
