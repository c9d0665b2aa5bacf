/* The FMI 2.0 functions of every quadtrack native twin, written once (the shape of the FMI
 * Reference FMUs: one fmi2Functions file over a shared core, one small model file per block).
 *
 * Each function checks its arguments and hands the call to the version-neutral core,
 * qt_glue.h, a port of fmus/runtime.py (the slave behind the Python FMUs): call sequence,
 * get/set, tunable parameters, logging and errors, FMU state, Model Exchange, and the checks
 * of a careless host's calls (qt_guard.h: every handle is looked up in its registry, never
 * followed). So a twin answers every call with the status and the log line of its Python FMU
 * (docs/native.md), and its FMI 3.0 twin (fmi3_glue.c) behaves alike under the FMI 3.0 names.
 * What the block is comes from model_vars.h (generated from its Block by
 * fmus/native/build.py); what it computes from the model file (qt_model.h).
 */
#include "fmi2Functions.h"

#define QT_FMI_VERSION 2

#define QT_FRONT_FIELDS fmi2CallbackFunctions cb;
#include "qt_glue.h"

static void front_log(Instance *c, int status, const char *category, const char *text)
{
    if (c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, (fmi2Status)status, category, text);
}

#define S(x) ((fmi2Status)(x))

/* -- FMI 2.0: common functions ------------------------------------------------------------------ */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[])
{
    Instance *c = qt_instance(comp);
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    c->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *c = NULL;
    const char *problem;
    char line[TEXT], safe[2 * TEXT];
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !instanceName) return NULL;
    problem = qt_instantiate_problem(fmuType == fmi2CoSimulation    ? QT_CO_SIMULATION
                                     : fmuType == fmi2ModelExchange ? QT_MODEL_EXCHANGE
                                                                    : -1,
                                     QT_ME_TOO, fmuGUID);
    if (!problem) c = new_instance(instanceName, loggingOn != fmi2False, &problem);
    if (!c) {
        if (problem && functions->logger) {
            snprintf(line, sizeof line, "%s '%s': %s", QT_MODEL_IDENTIFIER, instanceName,
                     problem);
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", escaped(line, safe, sizeof safe));
        }
        return NULL;
    }
    c->cb = *functions;
    instantiated_state(c, fmuType == fmi2ModelExchange);
    return c->handle;
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp) { free_instance(comp); }

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (!allowed(c, "fmi2SetupExperiment", ALLOWED(SetupExperiment))) return fmi2Error;
    return S(setup_experiment(c, "fmi2SetupExperiment", toleranceDefined, tolerance, startTime,
                              stopTimeDefined, stopTime));
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (!allowed(c, "fmi2EnterInitializationMode", ALLOWED(EnterInitializationMode))) return fmi2Error;
    c->s.phase = QT_NEXT_EnterInitializationMode;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(exit_initialization(c));
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(terminate(c));
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    instantiated_state(c, c->s.me);
    return fmi2OK;
}

/* -- get and set -------------------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(get_values(c, "fmi2GetReal", vr, nvr, value, NULL));
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(get_values(c, "fmi2GetInteger", vr, nvr, NULL, value));
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(no_values(c, "fmi2GetBoolean", 'B', vr, nvr, value));
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[],
                                     size_t nvr, fmi2String value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(no_values(c, "fmi2GetString", 'S', vr, nvr, value));
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(set_reals(c, "fmi2SetReal", vr, nvr, value));
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(set_integers(c, "fmi2SetInteger", vr, nvr, value));
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Boolean value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(no_values(c, "fmi2SetBoolean", 'B', vr, nvr, value));
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[],
                                     size_t nvr, const fmi2String value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(no_values(c, "fmi2SetString", 'S', vr, nvr, value));
}

/* -- FMU state ---------------------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(get_state(c, "fmi2GetFMUstate", FMUstate));
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(set_state(c, "fmi2SetFMUstate", FMUstate));
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(free_state(c, "fmi2FreeFMUstate", FMUstate));
}

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                                  size_t *size)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(serialized_size(c, "fmi2SerializedFMUstateSize", FMUstate, size));
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(serialize_state(c, "fmi2SerializeFMUstate", FMUstate,
                             (unsigned char *)serializedState, size));
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp,
                                               const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(deserialize_state(c, "fmi2DeSerializeFMUstate",
                               (const unsigned char *)serializedState, size, FMUstate));
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                                    const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown,
                                                    const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[])
{
    Instance *c = qt_instance(comp);
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    if (!c) return fmi2Error;
    return S(refuse(c, "fmi2GetDirectionalDerivative: directional derivatives are not provided"));
}

/* -- FMI 2.0: Co-Simulation --------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp,
                                                   const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[])
{
    Instance *c = qt_instance(comp);
    (void)vr;
    (void)order;
    (void)value;
    if (!c) return fmi2Error;
    if (!allowed(c, "fmi2SetRealInputDerivatives", ALLOWED(SetValues))) return fmi2Error;
    return nvr ? S(refuse(c, "input derivatives are not supported (canInterpolateInputs=false)"))
               : fmi2OK;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    Instance *c = qt_instance(comp);
    (void)vr;
    (void)order;
    (void)value;
    if (!c) return fmi2Error;
    if (!allowed(c, "fmi2GetRealOutputDerivatives", ALLOWED(GetValues))) return fmi2Error;
    return nvr ? S(refuse(c, "output derivatives are not provided")) : fmi2OK;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = qt_instance(comp);
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    return S(do_step(c, currentCommunicationPoint, communicationStepSize));
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(refuse(c, "fmi2CancelStep: doStep is never asynchronous here"));
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s,
                                     fmi2Status *value)
{
    (void)s;
    (void)value;
    if (!qt_instance(comp)) return fmi2Error;
    return fmi2Discard; /* only defined after fmi2Pending, which this FMU never returns */
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s,
                                         fmi2Real *value)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (need(c, "fmi2GetRealStatus", value, "the value pointer") != QS_OK) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->s.time;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Integer *value)
{
    (void)s;
    (void)value;
    if (!qt_instance(comp)) return fmi2Error;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Boolean *value)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (need(c, "fmi2GetBooleanStatus", value, "the value pointer") != QS_OK) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* a block never asks to end the simulation */
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s,
                                           fmi2String *value)
{
    (void)s;
    (void)value;
    if (!qt_instance(comp)) return fmi2Error;
    return fmi2Discard;
}

/* -- FMI 2.0: Model Exchange (the plant only) ---------------------------------------------------- */
#ifdef QT_HAS_ME

FMI2_Export fmi2Status fmi2EnterEventMode(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(enter_event_mode(c));
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (need(c, "fmi2NewDiscreteStates", info, "the event info pointer") != QS_OK)
        return fmi2Error;
    if (!allowed(c, "fmi2NewDiscreteStates", ALLOWED(UpdateDiscreteStates))) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False; /* no events: a smooth model */
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterContinuousTimeMode(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(enter_continuous_time_mode(c));
}

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                                   fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode,
                                                   fmi2Boolean *terminateSimulation)
{
    Instance *c = qt_instance(comp);
    int status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (need(c, "fmi2CompletedIntegratorStep", enterEventMode, "enterEventMode") != QS_OK
        || need(c, "fmi2CompletedIntegratorStep", terminateSimulation, "terminateSimulation")
               != QS_OK)
        return fmi2Error;
    status = completed_integrator_step(c);
    if (status != QS_OK) return S(status);
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(set_time(c, time));
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(set_continuous_states(c, x, nx));
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(get_derivatives(c, "fmi2GetDerivatives", derivatives, nx));
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[],
                                              size_t ni)
{
    Instance *c = qt_instance(comp);
    (void)eventIndicators;
    if (!c) return fmi2Error;
    return ni ? S(refuse(c, "fmi2GetEventIndicators: the model has no event indicators"))
              : fmi2OK;
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(get_continuous_states(c, x, nx));
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                                         size_t nx)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return S(get_nominals(c, x_nominal, nx));
}

#endif
