/* The FMI 2.0 functions of every quadtrack native twin, shared once (the shape of the FMI
 * Reference FMUs: one fmi2Functions file, one small model file per block).
 *
 * It mirrors fmus/runtime.py, the slave behind the Python FMUs, call for call, so a twin
 * answers every call with the status and the log line of its Python FMU (docs/native.md):
 *   - the FMI 2.0 call sequence (Instantiated, InitializationMode, StepComplete, Terminated,
 *     Error; for Model Exchange EventMode and ContinuousTimeMode), one bit test per call;
 *   - parameters checked when set (range, Integer choices), relations between them and the
 *     calculated parameters when the model is built (at the latest at the end of
 *     initialization); tunable parameters may change between steps, the state is kept;
 *   - a controller's outputs are computed lazily from the current inputs when read, before
 *     the first step provisionally (the model's state is not changed by reading them);
 *   - a NaN/inf input or a model failure: fmi2Error with the Python wording, the instance in
 *     Error; a step leaving the model's domain: fmi2Discard, the state kept;
 *   - FMU state get/set/serialize of the whole instance, a serialized state checked (header,
 *     size, every value) and refused with fmi2Error without changing anything;
 *   - a careless host's call (a handle this library did not hand out or that was freed, an
 *     unknown value reference or one of another type, a NULL array, a step that does not
 *     start where the last one ended...) refused with the front's words (qt_guard.h), never
 *     followed: the instances and states are handles of qt_guard.h's registry.
 * What the block is comes from model_vars.h (generated from its Block by
 * fmus/native/build.py); what it computes from the model file (qt_model.h).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "model_vars.h"
#include "qt_model.h"
#include "qt_guard.h"

#if QT_NX > QT_MAXNX
#error "the model's state is larger than QT_MAXNX"
#endif

/* Call-sequence states; the first five are runtime.py's, in its order (the hints use it). */
enum { INSTANTIATED, INIT, STEP, TERMINATED, ERROR, EVENT, CONT, NPHASES };
static const char *const PHASE_NAME[NPHASES] = {"Instantiated", "InitializationMode",
                                                "StepComplete", "Terminated", "Error",
                                                "EventMode", "ContinuousTimeMode"};
#define IN(p) (1u << (p))
#define RUNNING (IN(STEP) | IN(EVENT) | IN(CONT)) /* after initialization, before the end */
#define A_GET (IN(INIT) | RUNNING | IN(TERMINATED) | IN(ERROR))
#define A_SET (IN(INSTANTIATED) | IN(INIT) | RUNNING)
#define A_TERMINATE (RUNNING | IN(ERROR))
#define A_STATE (IN(INSTANTIATED) | IN(INIT) | RUNNING | IN(TERMINATED) | IN(ERROR))
#define A_ME (IN(EVENT) | IN(CONT))
#define TEXT 600

/* Everything an FMU state holds: plain data, so a copy is a snapshot. */
typedef struct {
    unsigned magic;
    double r[QT_NVR];   /* values by value reference (Integers as doubles, like runtime.py) */
    double x[QT_MAXNX]; /* the model's internal state */
    double time, start_time;
    int phase;          /* INSTANTIATED ... CONT */
    int stepped;        /* a step was taken since initialization */
    int cache_valid;    /* a controller's outputs belong to the current inputs and state */
    int outputs_stale;  /* parameters changed: recompute the outputs when read */
    int built;          /* the model was built from the current parameter values */
    int me;             /* instantiated as Model Exchange */
    char failed[TEXT];  /* the first error's log line, once in Error */
} State;

typedef struct {
    State s;
    fmi2Component handle; /* what the host holds: this instance's slot in qt_guard.h */
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
    char why[400];
} Instance;

#define MAGIC 0x51545457u /* "QTTW" */
#define VERSION 3u        /* 3: the shared glue of every twin */
static const char TAG[8] = {'Q', 'T', 'T', 'W', 'I', 'N', 'S', '3'};

/* -- formatting and logging -------------------------------------------------------------------- */

#define repr qt_repr

/* The message is a printf format for the importer: '%' escaped, so that a logger that
 * formats it and one that prints it as it is (no varargs) both show the text. */
static const char *escaped(const char *text, char *safe, size_t n)
{
    size_t i, j = 0;
    for (i = 0; text[i] && j + 2 < n; i++) {
        if (text[i] == '%') safe[j++] = '%';
        safe[j++] = text[i];
    }
    safe[j] = '\0';
    return safe;
}

static void emit(Instance *c, fmi2Status status, const char *text)
{
    static const char *const CATEGORY[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                           "logStatusError", "logStatusFatal", "logAll"};
    char safe[2 * TEXT];
    if (!c->cb.logger) return;
    if (status == fmi2OK && !c->logging_on) return;
    c->cb.logger(c->cb.componentEnvironment, c->name, status, CATEGORY[status],
                 escaped(text, safe, sizeof safe));
}

/* runtime.py _error: log at fmi2Error, go to Error, keep the first error's line. */
static fmi2Status error_line(Instance *c, const char *text)
{
    emit(c, fmi2Error, text);
    c->s.phase = ERROR;
    if (!c->s.failed[0]) snprintf(c->s.failed, sizeof c->s.failed, "%s", text);
    return fmi2Error;
}

/* runtime.py _fail: "<Block> '<instance>' at t=<t> s: <msg>" (a model failure). */
static fmi2Status fail(Instance *c, const char *fmt, ...)
{
    char msg[TEXT - 100], text[TEXT];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(text, sizeof text, "%s '%s' at t=%.9g s: %s", QT_BLOCK_NAME, c->name, c->s.time,
             msg);
    return error_line(c, text);
}

/* runtime.py _refuse: "<Block> '<instance>': <msg>" (a refused call or write). */
static fmi2Status refuse(Instance *c, const char *fmt, ...)
{
    char msg[TEXT - 100], text[TEXT];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(text, sizeof text, "%s '%s': %s", QT_BLOCK_NAME, c->name, msg);
    return error_line(c, text);
}

/* Rejected data that leaves the instance as it was and usable (a bad serialized state). */
static fmi2Status reject(Instance *c, const char *fmt, ...)
{
    char msg[TEXT - 100], text[TEXT];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    snprintf(text, sizeof text, "%s '%s': %s", QT_BLOCK_NAME, c->name, msg);
    emit(c, fmi2Error, text);
    return fmi2Error;
}

/* runtime.py refusal_hint: what to call first so that a call allowed in `allowed` may be made */
static const char *hint(int phase, unsigned allowed)
{
    if (phase == TERMINATED || phase == ERROR) return "call fmi2Reset first";
    if ((allowed & IN(INIT)) && phase == INSTANTIATED)
        return "call fmi2EnterInitializationMode first";
    if ((allowed & (IN(STEP) | A_ME)) && (phase == INSTANTIATED || phase == INIT))
        return "call fmi2ExitInitializationMode first";
    if (allowed == IN(INSTANTIATED))
        return "only allowed before fmi2EnterInitializationMode; fmi2Reset starts over";
    return "initialization is over; fmi2Reset starts over";
}

/* A careless host's call (qt_guard.h's text): refused like any call, the instance in Error. */
static fmi2Status misuse(Instance *c, const char *why)
{
    return refuse(c, "%s", why);
}

static int allowed(Instance *c, const char *call, unsigned mask)
{
    if (mask & IN(c->s.phase)) return 1;
    refuse(c, "%s is not allowed in state %s (%s)", call, PHASE_NAME[c->s.phase],
           hint(c->s.phase, mask));
    return 0;
}

/* Refuse `call` unless the current state is in `mask`: one bit test on the hot path. */
#define REQUIRE(call, mask)                                                                  \
    do {                                                                                     \
        if (!((mask) & IN(c->s.phase)) && !allowed(c, call, mask)) return fmi2Error;         \
    } while (0)

/* -- the model ---------------------------------------------------------------------------------- */

static QtCtx ctx(Instance *c, State *s)
{
    QtCtx m;
    m.r = s->r;
    m.x = s->x;
    m.why = c->why;
    m.nwhy = sizeof c->why;
    c->why[0] = '\0';
    return m;
}

/* Parameter.check(): NULL if v is a valid value of parameter vr, else the bound in words
 * ("finite", "an integer", "one of 0, 1", "> 0"...). */
static const char *param_problem(int vr, double v)
{
    int k, hit;
    if (!isfinite(v)) return "finite";
    if (QT_KIND[vr] == QT_PARAM_INTEGER) {
        if (v != floor(v)) return "an integer";
        if (QT_NCHOICES[vr] > 0) {
            for (k = 0, hit = 0; k < QT_NCHOICES[vr]; k++) hit |= v == QT_CHOICES[vr][k];
            if (!hit) return QT_BOUNDS[vr];
        }
    }
    if (QT_HAS_MIN[vr] && (v < QT_MIN[vr] || (QT_MIN_OPEN[vr] && v == QT_MIN[vr])))
        return QT_BOUNDS[vr];
    if (QT_HAS_MAX[vr] && (v > QT_MAX[vr] || (QT_MAX_OPEN[vr] && v == QT_MAX[vr])))
        return QT_BOUNDS[vr];
    return NULL;
}

/* Block.resolve()'s relations: NULL if they hold for r, else the ParameterError text. */
static const char *relation_problem(const double *r, char *buf, size_t n)
{
    int k;
    for (k = 0; k < QT_NRELATIONS; k++) {
        const double a = r[QT_REL_LEFT[k]], b = r[QT_REL_RIGHT[k]];
        if (QT_REL_STRICT[k] ? a < b : a <= b) continue;
        char ta[40], tb[40];
        repr(a, ta, sizeof ta);
        repr(b, tb, sizeof tb);
        snprintf(buf, n, "parameter %s=%s must be %s %s=%s (%s)", QT_NAME[QT_REL_LEFT[k]], ta,
                 QT_REL_STRICT[k] ? "<" : "<=", QT_NAME[QT_REL_RIGHT[k]], tb, QT_BLOCK_NAME);
        return buf;
    }
    return NULL;
}

/* runtime.py _build: check the relations and compute the calculated parameters of the values
 * in s; 0 (logged) if they give no model. `suffix` is appended to a relation's message. */
static int build_model(Instance *c, State *s, const char *suffix)
{
    char buf[300];
    QtCtx m;
    if (relation_problem(s->r, buf, sizeof buf)) {
        fail(c, "%s%s", buf, suffix);
        return 0;
    }
    m = ctx(c, s);
    if (QT_FN(prepare)(&m) != QT_OK) {
        fail(c, "the parameters give no usable model (%s)", c->why);
        return 0;
    }
    return 1;
}

/* runtime.py _ensure_model: a new model (fresh internal state) from the current values. */
static int ensure_model(Instance *c)
{
    QtCtx m;
    if (c->s.built) return 1;
    if (!build_model(c, &c->s, "")) return 0;
    m = ctx(c, &c->s);
    QT_FN(reset)(&m);
    c->s.built = 1;
    return 1;
}

/* check_inputs(): 1 if every input is finite, else 0 with the InputError text in why. */
static int inputs_finite(Instance *c)
{
    int k;
    for (k = QT_INPUT_FIRST; k < QT_INPUT_FIRST + QT_NINPUTS; k++) {
        if (!isfinite(c->s.r[k])) {
            char v[40];
            repr(c->s.r[k], v, sizeof v);
            snprintf(c->why, sizeof c->why, "input %s=%s is not finite", QT_NAME[k], v);
            return 0;
        }
    }
    return 1;
}

/* runtime.py _compute: the outputs now into y; QT_FAIL for a non-finite input (why set). */
static int compute(Instance *c, double *y)
{
    QtCtx m = ctx(c, &c->s);
    if (QT_BLOCK_KIND == QT_CONTROLLER && !inputs_finite(c)) return QT_FAIL;
    return QT_FN(outputs)(&m, c->s.time, y);
}

/* runtime.py _store: copy finite outputs; log and keep the last ones otherwise. */
static int store(Instance *c, const double *y)
{
    char names[300] = "";
    int k;
    for (k = 0; k < QT_NOUTPUTS; k++) {
        if (isfinite(y[k])) continue;
        if (names[0]) strncat(names, ", ", sizeof names - strlen(names) - 1);
        strncat(names, QT_NAME[QT_OUTPUT_FIRST + k], sizeof names - strlen(names) - 1);
    }
    if (names[0]) {
        fail(c, "outputs %s are not finite; kept the last values", names);
        return 0;
    }
    memcpy(c->s.r + QT_OUTPUT_FIRST, y, QT_NOUTPUTS * sizeof *y);
    return 1;
}

/* runtime.py _refresh_outputs. provisional: a controller's state is left as it is (its inputs
 * may not be final before the first step), and failures are silent until the first step. */
static void refresh_outputs(Instance *c, int provisional, int quiet)
{
    double y[QT_NOUTPUTS + 1];
    int rc;
    if (!ensure_model(c)) return;
    c->s.outputs_stale = 0;
    if (provisional && QT_BLOCK_KIND == QT_CONTROLLER) {
        double saved[QT_MAXNX];
        memcpy(saved, c->s.x, sizeof saved);
        rc = compute(c, y);
        memcpy(c->s.x, saved, sizeof saved);
    } else {
        rc = compute(c, y);
        if (rc == QT_OK) c->s.cache_valid = 1;
    }
    if (rc != QT_OK) {
        if (quiet || provisional) return;
        fail(c, "%s", c->why);
        return;
    }
    store(c, y);
}

/* The state right after instantiation: defaults, time 0, outputs of the default model. */
static void instantiated_state(Instance *c, int me)
{
    int vr;
    memset(&c->s, 0, sizeof c->s);
    c->s.magic = MAGIC;
    for (vr = 0; vr < QT_NVR; vr++) c->s.r[vr] = QT_START[vr];
    c->s.phase = INSTANTIATED;
    c->s.me = me;
    refresh_outputs(c, 1, 1);
}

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
    Instance *c;
    const char *problem;
    char line[TEXT], safe[2 * TEXT];
#ifdef QT_HAS_ME
    const int me_too = 1;
#else
    const int me_too = 0;
#endif
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !instanceName) return NULL;
    problem = qt_instantiate_problem(fmuType, me_too, fmuGUID);
    c = problem ? NULL : calloc(1, sizeof *c);
    if (c) {
        c->name = malloc(strlen(instanceName) + 1);
        c->handle = c->name ? qt_new_instance(c) : NULL;
        if (!c->handle) {
            problem = c->name ? QT_TOO_MANY_INSTANCES : NULL;
            free(c->name);
            free(c);
            c = NULL;
        }
    }
    if (!c) {
        if (problem && functions->logger) {
            snprintf(line, sizeof line, "%s '%s': %s", QT_MODEL_IDENTIFIER, instanceName,
                     problem);
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", escaped(line, safe, sizeof safe));
        }
        return NULL;
    }
    strcpy(c->name, instanceName);
    c->cb = *functions;
    c->logging_on = loggingOn != fmi2False;
    instantiated_state(c, fmuType == fmi2ModelExchange);
    return c->handle;
}

/* A second call, or one with a pointer this library never handed out, does nothing. */
FMI2_Export void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    void *state;
    if (!c) return;
    while ((state = qt_pop_state(comp)) != NULL) free(state); /* FMI 2.0: all its memory */
    qt_end_instance(comp);
    c->s.magic = 0;
    free(c->name);
    free(c);
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = qt_instance(comp);
    char t0[40], t1[40];
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetupExperiment", IN(INSTANTIATED));
    repr(startTime, t0, sizeof t0);
    repr(stopTime, t1, sizeof t1);
    /* runtime.py setup_experiment, check for check */
    if (!isfinite(startTime))
        return refuse(c, "fmi2SetupExperiment: start time %s is not finite", t0);
    if (stopTimeDefined && !isfinite(stopTime))
        return refuse(c, "fmi2SetupExperiment: stop time %s is not finite", t1);
    if (stopTimeDefined && stopTime < startTime)
        return refuse(c, "fmi2SetupExperiment: stop time %s is before the start time %s", t1,
                      t0);
    if (toleranceDefined && !(tolerance >= 0.0 && isfinite(tolerance))) {
        repr(tolerance, t1, sizeof t1);
        return refuse(c, "fmi2SetupExperiment: tolerance %s is not a finite number >= 0", t1);
    }
    c->s.start_time = c->s.time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    REQUIRE("fmi2EnterInitializationMode", IN(INSTANTIATED));
    c->s.phase = INIT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    REQUIRE("fmi2ExitInitializationMode", IN(INIT));
    if (!ensure_model(c)) return fmi2Error;
    refresh_outputs(c, 1, 0);
    if (c->s.phase != INIT) return fmi2Error;
    c->s.phase = c->s.me ? EVENT : STEP;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    REQUIRE("fmi2Terminate", A_TERMINATE);
    c->s.phase = TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    instantiated_state(c, c->s.me);
    return fmi2OK;
}

/* -- get and set -------------------------------------------------------------------------------- */

/* qt_guard.h's check of a get or set call's value references and arrays: fmi2OK, or the
 * refusal (the front checks the same before pythonfmu sees the call). */
static fmi2Status check_values(Instance *c, const char *call, char type,
                               const fmi2ValueReference vr[], size_t nvr, const void *values)
{
    char buf[300];
    const char *why = qt_values_problem(call, type, vr, nvr, values, buf, sizeof buf);
    return why ? misuse(c, why) : fmi2OK;
}

/* runtime.py get_real/get_integer: refused in Instantiated (values returned anyway);
 * outputs refreshed when stale or, for a controller, when the inputs changed. The value
 * references were checked (check_values). */
static fmi2Status get_values(Instance *c, const char *call, const fmi2ValueReference vr[],
                             size_t nvr, double *out_r, fmi2Integer *out_i)
{
    fmi2Status status = fmi2OK;
    size_t k;
    if (c->s.phase == INSTANTIATED) {
        if (!allowed(c, call, A_GET)) status = fmi2Error;
    } else if ((IN(c->s.phase) & (IN(INIT) | RUNNING))
               && (c->s.outputs_stale
                   || (!c->s.cache_valid && QT_BLOCK_KIND == QT_CONTROLLER))) {
        const int before = c->s.phase;
        refresh_outputs(c, !c->s.stepped, 0);
        if (c->s.phase != before) status = fmi2Error;
    }
#ifdef QT_HAS_ME
    for (k = 0; k < nvr; k++) {
        if (vr[k] >= QT_DERIVATIVE_FIRST) { /* der(x): computed when read */
            QtCtx m = ctx(c, &c->s);
            if (!inputs_finite(c)) return fail(c, "%s", c->why);
            QT_FN(derivatives)(&m, c->s.x, c->s.r + QT_DERIVATIVE_FIRST);
            break;
        }
    }
#endif
    for (k = 0; k < nvr; k++) {
        if (out_r) out_r[k] = c->s.r[vr[k]];
        else out_i[k] = (fmi2Integer)c->s.r[vr[k]];
    }
    return status;
}

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (check_values(c, "fmi2GetReal", 'R', vr, nvr, value) != fmi2OK) return fmi2Error;
    return get_values(c, "fmi2GetReal", vr, nvr, value, NULL);
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (check_values(c, "fmi2GetInteger", 'I', vr, nvr, value) != fmi2OK) return fmi2Error;
    return get_values(c, "fmi2GetInteger", vr, nvr, NULL, value);
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return check_values(c, "fmi2GetBoolean", 'B', vr, nvr, value); /* none: any vr is refused */
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[],
                                     size_t nvr, fmi2String value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return check_values(c, "fmi2GetString", 'S', vr, nvr, value); /* none: any vr is refused */
}

/* runtime.py _retune: tunable parameters changed between steps; the model keeps its state. */
static int retune(Instance *c, const double *values, const fmi2ValueReference vr[], size_t nvr)
{
    State next = c->s;
    size_t k;
    for (k = 0; k < nvr; k++)
        if (QT_KIND[vr[k]] == QT_PARAM_REAL || QT_KIND[vr[k]] == QT_PARAM_INTEGER)
            next.r[vr[k]] = values[k];
    if (!build_model(c, &next, "; the value was not applied")) return 0;
    memcpy(c->s.r, next.r, sizeof next.r); /* with the new calculated parameters */
    c->s.outputs_stale = 1;
    return 1;
}

/* runtime.py _set: check every write of one call; apply all of them or none. The value
 * references were checked (check_values). */
static fmi2Status set_values(Instance *c, const char *call, const fmi2ValueReference vr[],
                             size_t nvr, const double *values, int integer)
{
    static const char *const ROLE[] = {"a parameter", "a parameter", "a calculated parameter",
                                       "an input", "an output"};
    size_t k;
    int params = 0;
    REQUIRE(call, A_SET);
    for (k = 0; k < nvr && QT_KIND[vr[k]] == QT_INPUT; k++) {}
    if (k == nvr) { /* the master's case: inputs only */
        for (k = 0; k < nvr; k++) c->s.r[vr[k]] = values[k];
        c->s.cache_valid = 0;
        return fmi2OK;
    }
    for (k = 0; k < nvr; k++) {
        const fmi2ValueReference r = vr[k];
        const double v = values[k];
        const char *bound;
        if (QT_KIND[r] == QT_INPUT) continue;
        if (QT_KIND[r] != QT_PARAM_REAL && QT_KIND[r] != QT_PARAM_INTEGER)
            return refuse(c, "%s: %s is %s; it cannot be set", call, QT_NAME[r],
                          ROLE[QT_KIND[r]]);
        if ((IN(c->s.phase) & RUNNING) && !QT_TUNABLE[r])
            return refuse(c, "parameter %s is fixed; it can only be set before "
                             "fmi2ExitInitializationMode", QT_NAME[r]);
        bound = param_problem(r, v);
        if (bound) {
            char text[40];
            if (integer) snprintf(text, sizeof text, "%d", (int)v);
            else repr(v, text, sizeof text);
            return fail(c, "parameter %s=%s must be %s; the value was not applied", QT_NAME[r],
                        text, bound);
        }
        params = 1;
    }
    if (params) {
        if (IN(c->s.phase) & RUNNING) {
            if (!retune(c, values, vr, nvr)) return fmi2Error;
        } else {
            for (k = 0; k < nvr; k++)
                if (QT_KIND[vr[k]] != QT_INPUT) c->s.r[vr[k]] = values[k];
            c->s.built = 0; /* built from the new values when next needed */
            c->s.outputs_stale = 1;
        }
    }
    for (k = 0; k < nvr; k++)
        if (QT_KIND[vr[k]] == QT_INPUT) c->s.r[vr[k]] = values[k];
    c->s.cache_valid = 0;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (check_values(c, "fmi2SetReal", 'R', vr, nvr, value) != fmi2OK) return fmi2Error;
    return set_values(c, "fmi2SetReal", vr, nvr, value, 0);
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[])
{
    Instance *c = qt_instance(comp);
    double v[QT_NVR];
    size_t k;
    if (!c) return fmi2Error;
    if (check_values(c, "fmi2SetInteger", 'I', vr, nvr, value) != fmi2OK) return fmi2Error;
    for (k = 0; k < nvr; k++) v[k] = value[k]; /* nvr <= QT_NVR: checked */
    return set_values(c, "fmi2SetInteger", vr, nvr, v, 1);
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Boolean value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return check_values(c, "fmi2SetBoolean", 'B', vr, nvr, value); /* none: any vr is refused */
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[],
                                     size_t nvr, const fmi2String value[])
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return check_values(c, "fmi2SetString", 'S', vr, nvr, value); /* none: any vr is refused */
}

/* -- FMU state ---------------------------------------------------------------------------------- */

/* The registry slot of FMU state handle `st` if it is one of c's live states, else NULL
 * (refused: a NULL, freed, invented or other instance's state). */
static QtSlot *own_state(Instance *c, const char *call, fmi2FMUstate st)
{
    char buf[TEXT - 100];
    int why;
    fmi2Component owner = NULL;
    const Instance *o;
    QtSlot *slot = qt_state(c->handle, st, &why, &owner);
    if (slot) return slot;
    o = qt_instance(owner);
    misuse(c, qt_state_problem(call, why, o ? o->name : "?", buf, sizeof buf));
    return NULL;
}

/* A pointer argument that must not be NULL: fmi2OK, or the refusal. */
static fmi2Status need(Instance *c, const char *call, const void *p, const char *what)
{
    char buf[200];
    const char *why = qt_pointer_problem(call, p, what, buf, sizeof buf);
    return why ? misuse(c, why) : fmi2OK;
}

/* A new state handle of c holding `s` (a copy), or NULL (refused: memory, registry full). */
static fmi2FMUstate new_state(Instance *c, const char *call, const State *s)
{
    State *copy = malloc(sizeof *copy);
    fmi2FMUstate h;
    if (!copy) {
        refuse(c, "%s: out of memory for an FMU state", call);
        return NULL;
    }
    *copy = *s;
    h = qt_new_state(c->handle, copy);
    if (!h) {
        free(copy);
        refuse(c, "%s: " QT_TOO_MANY_STATES, call);
    }
    return h;
}

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = qt_instance(comp);
    QtSlot *reuse = NULL;
    fmi2Status status = fmi2OK;
    if (!c) return fmi2Error;
    if (need(c, "fmi2GetFMUstate", FMUstate, "the FMUstate pointer") != fmi2OK) return fmi2Error;
    /* an earlier state of this instance may be handed back for reuse */
    if (*FMUstate && !(reuse = own_state(c, "fmi2GetFMUstate", *FMUstate))) return fmi2Error;
    if (!allowed(c, "fmi2GetFMUstate", A_STATE)) status = fmi2Error; /* returned anyway */
    if (reuse) {
        *(State *)reuse->obj = c->s;
        return status;
    }
    *FMUstate = new_state(c, "fmi2GetFMUstate", &c->s);
    return *FMUstate ? status : fmi2Error;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = qt_instance(comp);
    QtSlot *slot;
    if (!c) return fmi2Error;
    if (!(slot = own_state(c, "fmi2SetFMUstate", FMUstate))) return fmi2Error;
    REQUIRE("fmi2SetFMUstate", A_STATE);
    c->s = *(const State *)slot->obj;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = qt_instance(comp);
    QtSlot *slot;
    if (!c) return fmi2Error;
    if (!FMUstate || !*FMUstate) return fmi2OK; /* FMI 2.0: a null pointer is ignored */
    if (!(slot = own_state(c, "fmi2FreeFMUstate", *FMUstate))) return fmi2Error;
    free(qt_end_state(slot));
    *FMUstate = NULL;
    return fmi2OK;
}

/* Serialized layout: 8-byte tag, version, sizeof(State), the GUID (40 bytes), then the State
 * bytes (the same binary only, as FMI 2.0 requires). */
#define GUID_BYTES 40
#define HEAD (sizeof TAG + 2 * sizeof(unsigned) + GUID_BYTES)

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                                  size_t *size)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    if (!own_state(c, "fmi2SerializedFMUstateSize", FMUstate)) return fmi2Error;
    if (need(c, "fmi2SerializedFMUstateSize", size, "the size pointer") != fmi2OK)
        return fmi2Error;
    *size = HEAD + sizeof(State);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size)
{
    Instance *c = qt_instance(comp);
    const unsigned head[2] = {VERSION, (unsigned)sizeof(State)};
    char guid[GUID_BYTES] = {0};
    QtSlot *slot;
    if (!c) return fmi2Error;
    if (!(slot = own_state(c, "fmi2SerializeFMUstate", FMUstate))) return fmi2Error;
    if (need(c, "fmi2SerializeFMUstate", serializedState, "the byte array") != fmi2OK)
        return fmi2Error;
    if (size < HEAD + sizeof(State))
        return refuse(c, "fmi2SerializeFMUstate: the byte array of %zu bytes is too small (%zu "
                      "needed)", size, HEAD + sizeof(State));
    strncpy(guid, QT_GUID, sizeof guid - 1);
    memcpy(serializedState, TAG, sizeof TAG);
    memcpy(serializedState + sizeof TAG, head, sizeof head);
    memcpy(serializedState + sizeof TAG + sizeof head, guid, sizeof guid);
    memcpy(serializedState + HEAD, slot->obj, sizeof(State));
    return fmi2OK;
}

static int flag(int v) { return v == 0 || v == 1; }

/* NULL if a deserialized state is one this FMU could have produced, else why not (into buf):
 * its values pass the checks the setters, the model build and the steps apply. */
static const char *state_problem(Instance *c, State *s, char *buf, size_t n)
{
    int vr;
    QtCtx m;
    const char *why;
    if (s->magic != MAGIC) return "the state's magic number is wrong";
    if (s->phase < 0 || s->phase >= NPHASES) {
        snprintf(buf, n, "state code %d is not an FMI state", s->phase);
        return buf;
    }
    if (!flag(s->stepped) || !flag(s->cache_valid) || !flag(s->outputs_stale)
        || !flag(s->built) || !flag(s->me))
        return "a flag is neither 0 nor 1";
    if (s->me != c->s.me) return "it is a state of the other FMU type (ME/CS)";
    if ((s->phase == EVENT || s->phase == CONT) && !s->me) return "an ME state in a CS instance";
    if (s->phase == STEP && s->me) return "a CS state in an ME instance";
    if (!isfinite(s->time) || !isfinite(s->start_time)) return "the time is not finite";
    if (memchr(s->failed, '\0', sizeof s->failed) == NULL) return "the error text is not ended";
    for (vr = 0; vr < QT_NVR; vr++) {
        const double v = s->r[vr];
        if (QT_KIND[vr] == QT_PARAM_REAL || QT_KIND[vr] == QT_PARAM_INTEGER) {
            const char *bound = param_problem(vr, v);
            if (bound) {
                char text[40];
                repr(v, text, sizeof text);
                snprintf(buf, n, "parameter %s=%s is not %s", QT_NAME[vr], text, bound);
                return buf;
            }
        } else if (QT_KIND[vr] == QT_OUTPUT && !isfinite(v)) {
            snprintf(buf, n, "output %s is not finite", QT_NAME[vr]);
            return buf;
        }
    }
    if (s->built && relation_problem(s->r, buf, n)) return buf;
    m = ctx(c, s);
    why = QT_FN(check)(&m); /* the model's own words first */
    if (why) {
        snprintf(buf, n, "%s", why);
        return buf;
    }
    for (vr = 0; vr < QT_MAXNX; vr++) {
        if (!isfinite(s->x[vr]) || (vr >= QT_NX && s->x[vr] != 0.0)) {
            snprintf(buf, n, "internal state value %d is not finite or not in use", vr);
            return buf;
        }
    }
    return NULL;
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp,
                                               const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    Instance *c = qt_instance(comp);
    unsigned head[2];
    char guid[GUID_BYTES] = {0};
    State tmp;
    QtSlot *reuse = NULL;
    char why[300];
    const char *problem;
    if (!c) return fmi2Error;
    if (need(c, "fmi2DeSerializeFMUstate", FMUstate, "the FMUstate pointer") != fmi2OK)
        return fmi2Error;
    if (*FMUstate && !(reuse = own_state(c, "fmi2DeSerializeFMUstate", *FMUstate)))
        return fmi2Error;
    if (size && need(c, "fmi2DeSerializeFMUstate", serializedState, "the byte array") != fmi2OK)
        return fmi2Error;
    /* a bad buffer is data, not a wrong call: it is refused and the instance stays usable */
    strncpy(guid, QT_GUID, sizeof guid - 1);
    if (!serializedState || size != HEAD + sizeof(State)
        || memcmp(serializedState, TAG, sizeof TAG) != 0)
        return reject(c, "not a serialized %s state (%zu bytes)", QT_MODEL_IDENTIFIER, size);
    memcpy(head, serializedState + sizeof TAG, sizeof head);
    if (head[0] != VERSION || head[1] != sizeof(State))
        return reject(c, "serialized state version %u/%u, expected %u/%u", head[0], head[1],
                      VERSION, (unsigned)sizeof(State));
    if (memcmp(serializedState + sizeof TAG + sizeof head, guid, sizeof guid) != 0)
        return reject(c, "the serialized state is of another FMU (GUID differs)");
    memcpy(&tmp, serializedState + HEAD, sizeof tmp);
    problem = state_problem(c, &tmp, why, sizeof why);
    if (problem) return reject(c, "corrupt serialized state: %s; it was not read", problem);
    if (reuse) {
        *(State *)reuse->obj = tmp;
        return fmi2OK;
    }
    *FMUstate = new_state(c, "fmi2DeSerializeFMUstate", &tmp);
    return *FMUstate ? fmi2OK : fmi2Error;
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
    return refuse(c, "fmi2GetDirectionalDerivative: directional derivatives are not provided");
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
    REQUIRE("fmi2SetRealInputDerivatives", A_SET);
    return nvr ? refuse(c, "input derivatives are not supported (canInterpolateInputs=false)")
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
    REQUIRE("fmi2GetRealOutputDerivatives", A_GET);
    return nvr ? refuse(c, "output derivatives are not provided") : fmi2OK;
}

static fmi2Status discard(Instance *c, double t, double h)
{
    char text[TEXT];
    snprintf(text, sizeof text, "%s '%s' step t=%.9g s, h=%.3g s discarded: %s", QT_BLOCK_NAME,
             c->name, t, h, c->why);
    emit(c, fmi2Discard, text);
    return fmi2Discard;
}

/* runtime.py do_step, kind by kind. */
FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = qt_instance(comp);
    const double t = currentCommunicationPoint, h = communicationStepSize;
    double y[QT_NOUTPUTS + 1];
    QtCtx m;
    int rc;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    if (c->s.phase != STEP) {
        if (c->s.phase == ERROR) { /* one line, naming the error the instance is stuck on */
            char text[2 * TEXT];
            snprintf(text, sizeof text, "%s '%s': fmi2DoStep is not allowed in state Error (no "
                     "step after the error \"%s\"; fmi2Reset clears it)", QT_BLOCK_NAME,
                     c->name, c->s.failed);
            emit(c, fmi2Error, text);
            return fmi2Error;
        }
        REQUIRE("fmi2DoStep", IN(STEP));
    }
    if (!(h > 0.0 && isfinite(h))) {
        char text[40];
        repr(h, text, sizeof text);
        return fail(c, "communication step size %s must be positive and finite", text);
    }
    /* runtime.py do_step: a step starts where the last one ended (to rounding) */
    if (t != c->s.time && !(fabs(t - c->s.time) <= 1e-9 * h + 1e-14 * fabs(c->s.time))) {
        char a[40], b[40];
        repr(t, a, sizeof a);
        repr(c->s.time, b, sizeof b);
        return refuse(c, "fmi2DoStep: communication point %s s is not the FMU's time %s s (the "
                      "end of its last step)", a, b);
    }
    if (!ensure_model(c)) return fmi2Error;
    m = ctx(c, &c->s);
    if (QT_BLOCK_KIND == QT_PLANT) {
        if (!inputs_finite(c)) {
            c->s.time = t;
            return fail(c, "%s", c->why);
        }
        rc = QT_FN(advance)(&m, t, h);
        if (rc == QT_DIVERGED) return discard(c, t, h);
        QT_FN(outputs)(&m, t + h, y);
    } else if (QT_BLOCK_KIND == QT_CONTROLLER) {
        if (!c->s.cache_valid) {
            rc = compute(c, y);
            if (rc == QT_DIVERGED) return discard(c, t, h);
            if (rc != QT_OK) {
                c->s.time = t;
                return fail(c, "%s", c->why);
            }
            if (!store(c, y)) return fmi2Error;
        }
        m = ctx(c, &c->s);
        QT_FN(advance)(&m, t, h);
    } else {
        rc = QT_FN(outputs)(&m, t + h, y);
        if (rc != QT_OK) {
            c->s.time = t;
            return fail(c, "%s", c->why);
        }
    }
    c->s.stepped = 1;
    c->s.time = t + h;
    c->s.cache_valid = 0;
    if (QT_BLOCK_KIND != QT_CONTROLLER && !store(c, y)) return fmi2Error;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    return refuse(c, "fmi2CancelStep: doStep is never asynchronous here");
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
    if (need(c, "fmi2GetRealStatus", value, "the value pointer") != fmi2OK) return fmi2Error;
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
    if (need(c, "fmi2GetBooleanStatus", value, "the value pointer") != fmi2OK) return fmi2Error;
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
    REQUIRE("fmi2EnterEventMode", A_ME);
    c->s.phase = EVENT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2NewDiscreteStates(fmi2Component comp, fmi2EventInfo *info)
{
    Instance *c = qt_instance(comp);
    if (!c || !info) return fmi2Error;
    REQUIRE("fmi2NewDiscreteStates", IN(EVENT));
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
    REQUIRE("fmi2EnterContinuousTimeMode", IN(EVENT));
    c->s.phase = CONT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CompletedIntegratorStep(fmi2Component comp,
                                                   fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                                   fmi2Boolean *enterEventMode,
                                                   fmi2Boolean *terminateSimulation)
{
    Instance *c = qt_instance(comp);
    QtCtx m;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c || !enterEventMode || !terminateSimulation) return fmi2Error;
    REQUIRE("fmi2CompletedIntegratorStep", IN(CONT));
    m = ctx(c, &c->s);
    if (QT_FN(check)(&m)) return fail(c, "%s", c->why); /* the integrator left the domain */
    *enterEventMode = fmi2False;
    *terminateSimulation = fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetTime(fmi2Component comp, fmi2Real time)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetTime", A_ME);
    if (!isfinite(time)) return fail(c, "fmi2SetTime: the time is not finite");
    c->s.time = time;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetContinuousStates(fmi2Component comp, const fmi2Real x[], size_t nx)
{
    Instance *c = qt_instance(comp);
    size_t k;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetContinuousStates", A_ME);
    if (nx != QT_NX || !x) return refuse(c, "fmi2SetContinuousStates: %zu states, not %d", nx,
                                         QT_NX);
    for (k = 0; k < nx; k++) {
        if (!isfinite(x[k])) {
            char v[40];
            repr(x[k], v, sizeof v);
            return fail(c, "state %s=%s is not finite", QT_NAME[QT_OUTPUT_FIRST + k], v);
        }
    }
    memcpy(c->s.x, x, nx * sizeof *x);
    c->s.outputs_stale = 1; /* the outputs are the states */
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDerivatives(fmi2Component comp, fmi2Real derivatives[], size_t nx)
{
    Instance *c = qt_instance(comp);
    QtCtx m;
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetDerivatives", IN(INIT) | A_ME | IN(TERMINATED) | IN(ERROR));
    if (nx != QT_NX || !derivatives)
        return refuse(c, "fmi2GetDerivatives: %zu states, not %d", nx, QT_NX);
    if (!ensure_model(c)) return fmi2Error;
    if (!inputs_finite(c)) return fail(c, "%s", c->why);
    m = ctx(c, &c->s);
    QT_FN(derivatives)(&m, c->s.x, derivatives);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetEventIndicators(fmi2Component comp, fmi2Real eventIndicators[],
                                              size_t ni)
{
    Instance *c = qt_instance(comp);
    (void)eventIndicators;
    if (!c) return fmi2Error;
    return ni ? refuse(c, "fmi2GetEventIndicators: the model has no event indicators") : fmi2OK;
}

FMI2_Export fmi2Status fmi2GetContinuousStates(fmi2Component comp, fmi2Real x[], size_t nx)
{
    Instance *c = qt_instance(comp);
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetContinuousStates", IN(INIT) | A_ME | IN(TERMINATED) | IN(ERROR));
    if (nx != QT_NX || !x) return refuse(c, "fmi2GetContinuousStates: %zu states, not %d", nx,
                                         QT_NX);
    if (!ensure_model(c)) return fmi2Error;
    memcpy(x, c->s.x, nx * sizeof *x);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component comp, fmi2Real x_nominal[],
                                                         size_t nx)
{
    Instance *c = qt_instance(comp);
    size_t k;
    if (!c) return fmi2Error;
    if (nx != QT_NX || !x_nominal) return refuse(c, "fmi2GetNominalsOfContinuousStates: %zu "
                                                 "states, not %d", nx, QT_NX);
    for (k = 0; k < nx; k++) x_nominal[k] = 1.0;
    return fmi2OK;
}

#endif
