/* qt_clocked_front.h: what the FMI 3.0 front holds for the clocked variant of a Python
 * controller FMU (<Block>3Clocked.fmu, fmus/build.py build_clocked; QT_CLOCKED), because
 * pythonfmu3 0.3.4 cannot export a clock: event mode (it must be instantiated with
 * eventModeUsed), Event Mode and Step Mode, the input clock `tick` with its interval, the
 * fixed parameter T_tick (fmus/clocks.py), and the outputs of the last tick, held between
 * ticks. It answers these calls as the clocked twin's glue does (fmi3_glue.c, qt_glue.h
 * QT_CLOCKED), by the call sequence of fmus/states.py (qt_states.h, generated as for the
 * twins); everything else goes to pythonfmu3's slave as in <Block>3.fmu.
 *
 * The slave stays in its own Step Mode from fmi3ExitInitializationMode on; the front keeps
 * the instance's state (`ck.phase`: the slave's, except that Event Mode is the front's), set
 * to Error whenever a call answers Error (the slave went there: every refusal is its). A tick
 * (fmi3SetClock, then fmi3UpdateDiscreteStates) runs the slave's step as the twin runs its
 * model at a tick: the outputs of the inputs set in this Event Mode and the state before the
 * step (read from the slave first), then the slave's fmi3DoStep over T_tick, which advances
 * the model; those outputs are the tick's, answered until the next tick. fmi3DoStep of the
 * importer only moves the FMU's time (`ck.time`), as the twin's does. The model's time
 * (`ck.model_time`) is where its last step ended, so a tick must come where the previous one's
 * step ended: at every interval from the start, none skipped (a periodic clock's ticks); the
 * twin also takes a tick at another time, this front refuses it with a line.
 *
 * FMU states hold the front's part too: beside each state handle (qt_clock_states) and, in a
 * serialized state, QT_STATE_EXTRA bytes before the slave's; a serialized state without it
 * (or with one this FMU could not have written) is refused by fmi3SetFMUState, as the slave
 * refuses bytes that do not decode.
 *
 * Included twice by pythonfmu3_shim.c: before qt_front.h (its types and the core's hooks),
 * and at its end (the functions).
 */
#ifndef QT_FRONT_H
#ifndef QT_CLOCKED_TYPES_H
#define QT_CLOCKED_TYPES_H

#include "qt_guard.h"  /* QT_FMI, QT_MAX_STATES (qt_front.h includes it too) */
#include "qt_states.h" /* fmus/states.py: the states, masks, hints, the refusal's words */
#include "qt_model.h"  /* qt_repr: numbers in messages as Python's repr */

/* What the front holds of a clocked instance (plain data: a copy is a snapshot). */
typedef struct {
    int phase;          /* the call sequence's state (qt_states.h) */
    int clock_active;   /* fmi3SetClock activated the clock in this Event Mode */
    double time;        /* the FMU's time, moved by fmi3DoStep (s) */
    double model_time;  /* where the slave's (the model's) last step ended (s) */
    double interval;    /* T_tick (s) */
    double held[QT_NOUTPUTS]; /* the outputs of the last tick (or of initialization) */
} QtClock;

#define QT_CLOCK_FIELDS                                                                    \
    QtClock ck;                                                                            \
    QtClock pending;    /* read from a serialized state, for the handle it gets */        \
    const char *pending_invalid; /* why that state is refused when set, or NULL */       \
    int has_pending;

static void ck_start(void *front);
static void ck_kept(void *front, void *slot);
static const char *ck_check(void *front, const void *slot);
static void ck_set(void *front, const void *slot);
static void ck_write(const void *slot, unsigned char *bytes);
static size_t ck_read(void *front, const unsigned char *bytes, size_t size);

#define QT_ANSWERED(s, status)                                                             \
    do {                                                                                   \
        if ((status) >= QF_ERROR) (s)->ck.phase = ERROR;                                   \
    } while (0)
#define QT_CLOCK_MAGIC "QTCK"
#define QT_STATE_EXTRA (8 + sizeof(QtClock))
#define QT_STATE_KEPT(s, slot) ck_kept((s), (slot))
#define QT_STATE_SET(s, slot) ck_set((s), (slot))
#define QT_STATE_CHECK(s, slot) ck_check((s), (slot))
#define QT_STATE_WRITE(s, slot, bytes) ck_write((slot), (unsigned char *)(bytes))
#define QT_STATE_READ(s, bytes, size) ck_read((s), (const unsigned char *)(bytes), (size))
#define QT_STATE_READ_END(s) ((s)->has_pending = 0)

#endif /* QT_CLOCKED_TYPES_H */
#else  /* after qt_front.h: the functions */
#ifndef QT_CLOCKED_FUNCTIONS_H
#define QT_CLOCKED_FUNCTIONS_H

#include <math.h>
#include <stdarg.h>

#define CK_IN(p) (1u << (p))

/* the front's part of each FMU state, by the state handle's slot (qt_guard.h), and why a
 * deserialized one is refused when set (NULL: it is not) */
static QtClock qt_clock_states[QT_MAX_STATES];
static const char *qt_clock_invalid[QT_MAX_STATES];

/* the outputs' value references, for the slave's getter (consecutive: fmus/native/build.py) */
static fmi3ValueReference ck_out_vr[QT_NOUTPUTS];

/* The state right after instantiation (and fmi3Reset): T_tick at its start value. */
static void ck_start(void *front)
{
    Front *s = (Front *)front;
    size_t k;
    for (k = 0; k < QT_NOUTPUTS; k++) ck_out_vr[k] = (fmi3ValueReference)(QT_OUTPUT_FIRST + k);
    memset(&s->ck, 0, sizeof s->ck);
    s->ck.phase = INSTANTIATED;
    s->ck.interval = QT_INTERVAL_START;
    s->has_pending = 0;
}

static size_t ck_index(const void *slot) { return (size_t)((const QtSlot *)slot - qt_state_slots); }

static void ck_kept(void *front, void *slot)
{
    Front *s = (Front *)front;
    qt_clock_states[ck_index(slot)] = s->has_pending ? s->pending : s->ck;
    qt_clock_invalid[ck_index(slot)] = s->has_pending ? s->pending_invalid : NULL;
    s->has_pending = 0;
}

static const char *ck_check(void *front, const void *slot)
{
    (void)front;
    return qt_clock_invalid[ck_index(slot)];
}

static void ck_set(void *front, const void *slot)
{
    ((Front *)front)->ck = qt_clock_states[ck_index(slot)];
}

static void ck_write(const void *slot, unsigned char *bytes)
{
    const unsigned version = 1;
    memcpy(bytes, QT_CLOCK_MAGIC, 4);
    memcpy(bytes + 4, &version, 4);
    memcpy(bytes + 8, &qt_clock_states[ck_index(slot)], sizeof(QtClock));
}

/* Why the front's part of a serialized state is not one this FMU could have written (the
 * twin's checks of its state: the states, the clock's flag in Event Mode only, finite times,
 * a usable interval), or NULL. */
static const char *ck_problem(const unsigned char *bytes, size_t size, QtClock *c)
{
    unsigned version;
    if (size < QT_STATE_EXTRA || memcmp(bytes, QT_CLOCK_MAGIC, 4) != 0)
        return "it does not start with the clocked front's part";
    memcpy(&version, bytes + 4, 4);
    if (version != 1) return "the clocked front's part is of another version";
    memcpy(c, bytes + 8, sizeof *c);
    if (c->phase < 0 || c->phase >= NPHASES || c->phase == CONT)
        return "its state code is not a state of this FMU";
    if (!(c->clock_active == 0 || c->clock_active == 1) || (c->clock_active && c->phase != EVENT))
        return "the clock's flag is neither 0 nor 1, or set outside Event Mode";
    if (!isfinite(c->time) || !isfinite(c->model_time)) return "the time is not finite";
    if (!(isfinite(c->interval) && c->interval > 0)) return "the clock's interval is not usable";
    return NULL;
}

/* The front's part of a serialized state into s->pending, for the handle the slave's part
 * gets; how many bytes it takes (none of a state without it: refused when set). */
static size_t ck_read(void *front, const unsigned char *bytes, size_t size)
{
    Front *s = (Front *)front;
    QtClock c;
    const char *why = ck_problem(bytes, size, &c);
    s->pending = why == NULL ? c : s->ck;
    s->pending_invalid = why;
    s->has_pending = 1;
    return why == NULL ? QT_STATE_EXTRA : 0;
}

/* fmus/states.py hint(), as the twins' glue looks it up (qt_glue.h hint()) */
static const char *ck_hint(int phase, unsigned allowed)
{
    size_t k;
    for (k = 0; k + 1 < sizeof QT_HINTS / sizeof QT_HINTS[0]; k++) {
        const QtHint *h = &QT_HINTS[k];
        if ((h->in & CK_IN(phase)) && (h->any & allowed) && (!h->only || allowed == h->only))
            return h->text;
    }
    return QT_HINTS[k].text;
}

/* 1 if `call` may be made in the front's state, else refused (the twin's words) and 0. */
static int ck_allowed(Front *s, const char *call, unsigned mask)
{
    char text[500];
    if (mask & CK_IN(s->ck.phase)) return 1;
    snprintf(text, sizeof text, QT_REFUSAL, call, PHASE_NAME[s->ck.phase],
             ck_hint(s->ck.phase, mask));
    refuse(s, text);
    return 0;
}

#define CK_ALLOWED(call, name) ck_allowed(s, call, QT_ALLOWED_##name)

/* A refusal through the slave's channel from a format (the words of the twin's refuse()). */
static fmi3Status ck_refuse(Front *s, const char *fmt, ...)
{
    char text[600];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    return refuse(s, text);
}

/* -- the call sequence -------------------------------------------------------------------- */

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    /* the times first, as in <Block>3.fmu (defect 4 of pythonfmu3_shim.c) */
    const fmi3ValueReference vr[5] = {QT_START_TIME_VR, QT_START_TIME_VR, QT_START_TIME_VR,
                                      QT_START_TIME_VR, QT_START_TIME_VR};
    const fmi3Float64 times[5] = {startTime, stopTimeDefined ? 1.0 : 0.0, stopTime,
                                  toleranceDefined ? 1.0 : 0.0, tolerance};
    fmi3Status status, entered;
    FRONT("fmi3EnterInitializationMode");
    /* the slave is in Step Mode where the front is in Event Mode: refused with its name */
    if (s->ck.phase == EVENT && !CK_ALLOWED("fmi3EnterInitializationMode",
                                            EnterInitializationMode))
        return fmi3Error;
    status = merged(s, real_fmi3SetFloat64(s->inner, vr, 5, times, 5));
    if (status >= fmi3Error) return status;
    s->worst = fmi3OK;
    entered = merged(s, real_fmi3EnterInitializationMode(
        s->inner, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime));
    if (entered > status) status = entered;
    if (status <= fmi3Warning) {
        s->ck.phase = QT_NEXT_EnterInitializationMode;
        s->ck.time = s->ck.model_time = startTime;
    }
    return status;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    fmi3Status status, got;
    FRONT("fmi3ExitInitializationMode");
    if (s->ck.phase == EVENT && !CK_ALLOWED("fmi3ExitInitializationMode",
                                            ExitInitializationMode))
        return fmi3Error;
    status = merged(s, real_fmi3ExitInitializationMode(s->inner));
    if (status > fmi3Warning) return status;
    /* the outputs of initialization: held until the first tick */
    got = merged(s, real_fmi3GetFloat64(s->inner, ck_out_vr, QT_NOUTPUTS, s->ck.held,
                                         QT_NOUTPUTS));
    if (got > fmi3Warning) return got;
    s->ck.phase = QT_NEXT_ExitInitializationMode_ME; /* Event Mode: an FMU with event mode */
    s->ck.clock_active = 0;
    return got > status ? got : status;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    fmi3Status status;
    FRONT("fmi3Terminate");
    status = merged(s, real_fmi3Terminate(s->inner));
    if (status <= fmi3Warning) {
        s->ck.phase = QT_NEXT_Terminate;
        s->ck.clock_active = 0;
    }
    return status;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    fmi3Status status;
    FRONT("fmi3Reset");
    status = merged(s, real_fmi3Reset(s->inner));
    if (status <= fmi3Warning) ck_start(s);
    return status;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    FRONT("fmi3EnterEventMode");
    if (!CK_ALLOWED("fmi3EnterEventMode", EnterEventModeCS)) return fmi3Error;
    s->ck.phase = QT_NEXT_EnterEventModeCS;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    FRONT("fmi3EnterStepMode");
    s->ck.clock_active = 0; /* an activation without fmi3UpdateDiscreteStates is dropped */
    if (!CK_ALLOWED("fmi3EnterStepMode", EnterStepMode)) return fmi3Error;
    s->ck.phase = QT_NEXT_EnterStepMode;
    return fmi3OK;
}

/* The twin's do_step of a clocked FMU: the step's checks, then the time moves (the model
 * steps at the ticks). What only the slave's state decides goes to the slave, whose words
 * are the twin's: a step outside Step Mode and Event Mode, a step size that is not positive
 * and finite. */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    const double t = currentCommunicationPoint, h = communicationStepSize;
    FRONT("fmi3DoStep");
    if (eventHandlingNeeded == NULL || terminateSimulation == NULL || earlyReturn == NULL
        || lastSuccessfulTime == NULL)
        return refuse(s, "fmi3DoStep: NULL argument");
    *eventHandlingNeeded = fmi3False;
    *earlyReturn = fmi3False;
    *terminateSimulation = fmi3False;
    *lastSuccessfulTime = s->ck.time;
    if (s->ck.phase == EVENT)
        return CK_ALLOWED("fmi3DoStep", DoStep) ? fmi3OK : fmi3Error;
    if (s->ck.phase != STEP || !(h > 0.0 && isfinite(h)))
        return merged(s, real_fmi3DoStep(s->inner, s->ck.model_time, h,
                                         noSetFMUStatePriorToCurrentPoint, eventHandlingNeeded,
                                         terminateSimulation, earlyReturn, lastSuccessfulTime));
    /* runtime.py do_step: a step starts where the last one ended (to rounding) */
    if (t != s->ck.time
        && !(fabs(t - s->ck.time) <= 1e-9 * h + 1e-14 * fabs(s->ck.time))) {
        char a[40], b[40];
        qt_repr(t, a, sizeof a);
        qt_repr(s->ck.time, b, sizeof b);
        return ck_refuse(s, "fmi3DoStep: communication point %s s is not the FMU's time %s s "
                         "(the end of its last step)", a, b);
    }
    s->ck.time = t + h;
    *lastSuccessfulTime = s->ck.time;
    return fmi3OK;
}

/* -- values: T_tick is the front's, the outputs between ticks too ------------------------- */

/* Whether the slave's outputs are the FMU's now (the twin's outputs_follow): during
 * initialization (provisional) and in an Event Mode whose clock is active; else the held
 * outputs of the last tick. */
static int ck_follows(const Front *s)
{
    return s->ck.phase == INIT || (s->ck.phase == EVENT && s->ck.clock_active);
}

static int ck_held(const Front *s, fmi3ValueReference vr)
{
    return vr >= QT_OUTPUT_FIRST && vr < QT_OUTPUT_FIRST + QT_NOUTPUTS
           && s->ck.phase != INSTANTIATED && !ck_follows(s);
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues)
{
    fmi3ValueReference fwd[QT_NVR];
    fmi3Float64 got[QT_NVR];
    size_t k, n = 0;
    fmi3Status status = fmi3OK;
    FRONT("fmi3GetFloat64");
    if (check_values(s, "fmi3GetFloat64", 'R', vr, nvr, values, nValues) != QF_OK)
        return fmi3Error;
    for (k = 0; k < nvr; k++)  /* nvr <= QT_NVR: checked */
        if (vr[k] != QT_INTERVAL_VR && !ck_held(s, vr[k])) fwd[n++] = vr[k];
    if (n > 0)
        status = merged(s, real_fmi3GetFloat64(s->inner, fwd, n, got, n));
    else if (!CK_ALLOWED("fmi3GetFloat64", GetValues))
        status = fmi3Error; /* refused, the values answered anyway (as the twin's) */
    for (k = 0, n = 0; k < nvr; k++) {
        if (vr[k] == QT_INTERVAL_VR) values[k] = s->ck.interval;
        else if (ck_held(s, vr[k])) values[k] = s->ck.held[vr[k] - QT_OUTPUT_FIRST];
        else values[k] = got[n++];
    }
    return status;
}

/* T_tick as the twin sets a fixed parameter (set_values): the state, then the bound; the
 * other values go to the slave, and T_tick is taken only when it takes them. */
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues)
{
    fmi3ValueReference fwd[QT_NVR];
    fmi3Float64 put[QT_NVR];
    size_t k, n = 0;
    int has_interval = 0;
    double interval = 0.0;
    fmi3Status status = fmi3OK;
    FRONT("fmi3SetFloat64");
    if (check_values(s, "fmi3SetFloat64", 'R', vr, nvr, values, nValues) != QF_OK)
        return fmi3Error;
    for (k = 0; k < nvr; k++) {
        if (vr[k] != QT_INTERVAL_VR) {
            fwd[n] = vr[k];
            put[n++] = values[k];
            continue;
        }
        if (!CK_ALLOWED("fmi3SetFloat64", SetValues)) return fmi3Error;
        if (!(QT_ALLOWED_SetFixedParameter & CK_IN(s->ck.phase)))
            return ck_refuse(s, QT_FIXED_WORDS, QT_NAME[QT_INTERVAL_VR]);
        if (!isfinite(values[k]) || values[k] < QT_INTERVAL_MIN
            || (QT_INTERVAL_MIN_OPEN && values[k] == QT_INTERVAL_MIN)) {
            char text[40];
            qt_repr(values[k], text, sizeof text);
            return ck_refuse(s, "parameter %s=%s must be %s; the value was not applied",
                             QT_NAME[QT_INTERVAL_VR], text,
                             isfinite(values[k]) ? QT_INTERVAL_BOUNDS : "finite");
        }
        has_interval = 1;
        interval = values[k];
    }
    if (n > 0 || !has_interval)
        status = merged(s, real_fmi3SetFloat64(s->inner, fwd, n, put, n));
    if (status <= fmi3Warning && has_interval) s->ck.interval = interval;
    return status;
}

/* -- the clock ---------------------------------------------------------------------------- */

/* OK if every value reference of a clock call is the clock's and the arrays are given (the
 * twin's clock_refs). */
static fmi3Status ck_refs(Front *s, const char *call, const fmi3ValueReference vr[], size_t n,
                          const void *values)
{
    size_t k;
    if (n && (!vr || !values)) return ck_refuse(s, "%s: NULL array", call);
    for (k = 0; k < n; k++)
        if (vr[k] != QT_CLOCK_VR)
            return ck_refuse(s, "%s: value reference %u is not a clock (the clock %s is %u)",
                             call, (unsigned)vr[k], QT_NAME[QT_CLOCK_VR], (unsigned)QT_CLOCK_VR);
    return fmi3OK;
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    FRONT("fmi3GetClock");
    if (ck_refs(s, "fmi3GetClock", valueReferences, nValueReferences, values) != fmi3OK)
        return fmi3Error;
    return nValueReferences ? ck_refuse(s, "fmi3GetClock: %s is an input clock (set it with "
                                        "fmi3SetClock)", QT_NAME[QT_CLOCK_VR])
                            : fmi3OK;
}

/* fmi3True activates the clock in this Event Mode (the tick is the next
 * fmi3UpdateDiscreteStates), fmi3False leaves it as it is. */
fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    size_t k;
    FRONT("fmi3SetClock");
    if (ck_refs(s, "fmi3SetClock", valueReferences, nValueReferences, values) != fmi3OK)
        return fmi3Error;
    if (!CK_ALLOWED("fmi3SetClock", SetClock)) return fmi3Error;
    for (k = 0; k < nValueReferences; k++)
        if (values[k]) s->ck.clock_active = 1;
    return fmi3OK;
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    size_t k;
    FRONT("fmi3GetIntervalDecimal");
    if (ck_refs(s, "fmi3GetIntervalDecimal", vr, nvr, intervals) != fmi3OK) return fmi3Error;
    if (nvr && !qualifiers) return ck_refuse(s, "fmi3GetIntervalDecimal: NULL array");
    if (!CK_ALLOWED("fmi3GetIntervalDecimal", GetInterval)) return fmi3Error;
    for (k = 0; k < nvr; k++) { /* a fixed clock: new in Initialization Mode, unchanged after */
        intervals[k] = s->ck.interval;
        qualifiers[k] = s->ck.phase == INIT ? fmi3IntervalChanged : fmi3IntervalUnchanged;
    }
    return fmi3OK;
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    size_t k;
    FRONT("fmi3GetShiftDecimal");
    if (ck_refs(s, "fmi3GetShiftDecimal", vr, nvr, shifts) != fmi3OK) return fmi3Error;
    if (!CK_ALLOWED("fmi3GetShiftDecimal", GetInterval)) return fmi3Error;
    for (k = 0; k < nvr; k++) shifts[k] = QT_SHIFT;
    return fmi3OK;
}

/* the calls that would change or read the clock otherwise: its interval is T_tick, its shift
 * fixed (the twin's CLOCK_FIXED) */
#define CK_FIXED(call, n)                                                                  \
    FRONT(call);                                                                           \
    return (n) ? refuse(s, call ": " QT_CLOCK_FIXED) : fmi3OK

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)vr; (void)counters; (void)resolutions; (void)qualifiers;
    CK_FIXED("fmi3GetIntervalFraction", nvr);
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr; (void)counters; (void)resolutions;
    CK_FIXED("fmi3GetShiftFraction", nvr);
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    (void)vr; (void)intervals;
    CK_FIXED("fmi3SetIntervalDecimal", nvr);
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)vr; (void)counters; (void)resolutions;
    CK_FIXED("fmi3SetIntervalFraction", nvr);
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    (void)vr; (void)shifts;
    CK_FIXED("fmi3SetShiftDecimal", nvr);
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr; (void)counters; (void)resolutions;
    CK_FIXED("fmi3SetShiftFraction", nvr);
}

/* One tick: the outputs of the inputs set and the state before the step (read first), then
 * the slave's step over T_tick at the tick's time; the outputs held from then on. */
static fmi3Status ck_tick(Front *s)
{
    fmi3Float64 y[QT_NOUTPUTS];
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = 0.0;
    fmi3Status got, stepped;
    const double t = s->ck.time, tm = s->ck.model_time, h = s->ck.interval;
    if (t != tm && !(fabs(t - tm) <= 1e-9 * h + 1e-14 * fabs(tm))) {
        char a[40], b[40], c[40];
        qt_repr(t, a, sizeof a);
        qt_repr(tm, b, sizeof b);
        qt_repr(h, c, sizeof c);
        return ck_refuse(s, "fmi3UpdateDiscreteStates: the clock %s ticks at t=%s s, but the "
                         "controller's last step ended at t=%s s: its clock ticks every "
                         "T_tick=%s s from the start, and a tick may not be skipped",
                         QT_NAME[QT_CLOCK_VR], a, b, c);
    }
    got = merged(s, real_fmi3GetFloat64(s->inner, ck_out_vr, QT_NOUTPUTS, y, QT_NOUTPUTS));
    if (got > fmi3Warning) return got;
    s->worst = fmi3OK;
    stepped = merged(s, real_fmi3DoStep(s->inner, tm, h, fmi3False, &event, &terminate, &early,
                                        &last));
    if (stepped > fmi3Warning) return stepped;
    memcpy(s->ck.held, y, sizeof y);
    s->ck.model_time = last;
    s->ck.clock_active = 0;
    return stepped > got ? stepped : got;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    FRONT("fmi3UpdateDiscreteStates");
    if (!CK_ALLOWED("fmi3UpdateDiscreteStates", UpdateDiscreteStates)) return fmi3Error;
    if (!discreteStatesNeedUpdate || !terminateSimulation || !nominalsOfContinuousStatesChanged
        || !valuesOfContinuousStatesChanged || !nextEventTimeDefined || !nextEventTime)
        return refuse(s, "fmi3UpdateDiscreteStates: NULL argument");
    *discreteStatesNeedUpdate = fmi3False; /* a fixed point after one call */
    *terminateSimulation = fmi3False;
    *nominalsOfContinuousStatesChanged = fmi3False;
    *valuesOfContinuousStatesChanged = fmi3False;
    *nextEventTimeDefined = fmi3False; /* the clock is the importer's to activate */
    *nextEventTime = 0.0;
    return s->ck.clock_active ? ck_tick(s) : fmi3OK;
}

#endif /* QT_CLOCKED_FUNCTIONS_H */
#endif /* QT_FRONT_H */
