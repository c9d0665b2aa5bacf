/* quadtrack QuadrotorPlant as a native FMI 2.0 Co-Simulation FMU (model identifier
 * QuadrotorPlantC).
 *
 * The physics is a line-by-line port of plant/quadrotor.py (derivatives, _lagrange,
 * solve_inertia, rk4_step, check_state), with the same operation order, so that compiled with
 * -ffp-contract=off it reproduces the Python plant bit for bit. Everything that describes the
 * variables (names, value references, defaults, ranges, the GUID) comes from the generated
 * header quadrotor_plant_vars.h, which fmus/native/build.py writes from
 * plant.quadrotor.QUADROTOR_PLANT; nothing of the contract is restated here.
 *
 * Behaviour (docs/native.md):
 *   - the FMI 2.0 Co-Simulation call sequence is enforced (Instantiated, InitializationMode,
 *     StepComplete, Terminated, Error; the ALLOWED_* masks below). A call the current state
 *     does not allow, NaN/inf input, a parameter outside its range or set when fixed: one log
 *     line at fmi2Error, nothing applied, fmi2Error, and the instance is in Error (it refuses
 *     to step) until fmi2Reset or fmi2SetFMUstate.
 *   - a step that leaves the model's domain (non-finite state, |phi| or |theta| >= pi/2): logged,
 *     the state stays as it was before the step, fmi2Discard.
 *   - get/set/serialize FMU state: the whole instance state (values, time, flags); a
 *     serialized state is checked (header, size, every value) before it is accepted.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "quadrotor_plant_vars.h"

#define NX 12 /* states = outputs */
#define NU 10 /* inputs */

#if QT_NOUTPUTS != NX || QT_NINPUTS != NU
#error "the contract changed: port plant/quadrotor.py again"
#endif

/* The FMI 2.0 Co-Simulation states, in the order a normal run passes them (Error aside). */
enum { PHASE_INSTANTIATED, PHASE_INIT, PHASE_STEP, PHASE_TERMINATED, PHASE_ERROR, PHASE_COUNT };
static const char *const PHASE_NAME[PHASE_COUNT] = {"Instantiated", "InitializationMode",
                                                    "StepComplete", "Terminated", "Error"};
/* The call that leads into each state of a normal run (the hint of a refused call). */
static const char *const PHASE_ENTRY[PHASE_TERMINATED + 1] = {
    "fmi2Reset", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode", "fmi2Terminate"};

/* In which states each call is allowed: one bit per state. */
#define IN(p) (1u << (p))
#define ALLOWED_SETUP IN(PHASE_INSTANTIATED)
#define ALLOWED_ENTER IN(PHASE_INSTANTIATED)
#define ALLOWED_EXIT IN(PHASE_INIT)
#define ALLOWED_STEP IN(PHASE_STEP)
#define ALLOWED_TERMINATE (IN(PHASE_STEP) | IN(PHASE_ERROR))
#define ALLOWED_SET (IN(PHASE_INSTANTIATED) | IN(PHASE_INIT) | IN(PHASE_STEP))
#define ALLOWED_FIXED (IN(PHASE_INSTANTIATED) | IN(PHASE_INIT)) /* every parameter is fixed */
#define ALLOWED_GET (IN(PHASE_INIT) | IN(PHASE_STEP) | IN(PHASE_TERMINATED) | IN(PHASE_ERROR))

/* Everything an FMU state holds: plain data, so a copy is a snapshot. */
typedef struct {
    unsigned magic;
    double r[QT_NVR];   /* Real values by value reference: parameters, inputs, outputs */
    int i[QT_NVR];      /* Integer values by value reference */
    double time;
    double start_time;
    int phase;          /* PHASE_* */
    int stepped;        /* 0 or 1: a step was taken since initialization */
} State;

typedef struct {
    State s;
    char *name;
    fmi2CallbackFunctions cb;
    int logging_on;
} Instance;

#define STATE_MAGIC 0x51545043u /* "QTPC" */
#define STATE_VERSION 2u /* 2: the Error state replaced the error text */
static const char SERIAL_TAG[8] = {'Q', 'T', 'P', 'L', 'A', 'N', 'T', 'C'};

/* -- physics: plant/quadrotor.py ------------------------------------------------------------ */

/* derivatives(): s' for state s under inputs u (eqs. 1-2), with _lagrange and solve_inertia
 * inlined in the same order of operations. */
static void derivatives(const double *s, const double *u, double m, double g, double Ixx,
                        double Iyy, double Izz, int d2_torque, double *out)
{
    const double phi = s[6], theta = s[7], psi = s[8];
    const double dp = s[9], dt_ = s[10], dy = s[11];
    const double U1 = u[0], U2 = u[1], U3 = u[2], U4 = u[3];
    const double f1 = u[4], f2 = u[5], f3 = u[6], a1 = u[7], a2 = u[8], a3 = u[9];
    const double cf = cos(phi), sf = sin(phi);
    const double ct = cos(theta), st = sin(theta);
    const double cp = cos(psi), sp = sin(psi);
    const double k = U1 / m;
    /* _lagrange(cf, sf, ct, st, dp, dt_, dy, Ixx, Iyy, Izz) */
    const double cf2 = cf * cf, sf2 = sf * sf, ct2 = ct * ct;
    const double cfsf = cf * sf, stct = st * ct;
    const double iyz = Iyy - Izz;
    const double j13 = -Ixx * st;
    const double j22 = Iyy * cf2 + Izz * sf2;
    const double j23 = iyz * cfsf * ct;
    const double j33 = Ixx * st * st + (Iyy * sf2 + Izz * cf2) * ct2;
    const double c12 = iyz * (dt_ * cfsf + dy * sf2 * ct) - iyz * dy * cf2 * ct - Ixx * dy * ct;
    const double c13 = -iyz * dy * cfsf * ct2;
    const double c21 = -iyz * (dt_ * cfsf + dy * sf2 * ct) + iyz * dy * cf2 * ct + Ixx * dy * ct;
    const double c22 = -iyz * dp * cfsf;
    const double c23 = (-Ixx + Iyy * sf2 + Izz * cf2) * dy * stct;
    const double c31 = iyz * dy * ct2 * cfsf - Ixx * dt_ * ct;
    const double c32 = (-iyz * (dt_ * cfsf * st + dp * sf2 * ct) + iyz * dp * cf2 * ct
                        + (Ixx - Iyy * sf2 - Izz * cf2) * dy * stct);
    const double c33 = iyz * dp * cfsf * ct2 + (Ixx - Iyy * sf2 - Izz * cf2) * dt_ * stct;
    const double h1 = c12 * dt_ + c13 * dy;
    const double h2 = c21 * dp + c22 * dt_ + c23 * dy;
    const double h3 = c31 * dp + c32 * dt_ + c33 * dy;
    double r1, r2, r3;
    if (d2_torque) {
        r1 = U2 + a1 - h1;
        r2 = U3 + a2 - h2;
        r3 = U4 + a3 - h3;
    } else {
        r1 = U2 - h1;
        r2 = U3 - h2;
        r3 = U4 - h3;
    }
    /* solve_inertia(Ixx, j13, j22, j23, j33, r1, r2, r3) */
    const double i11 = j22 * j33 - j23 * j23;
    const double i12 = j23 * j13;
    const double i13 = -j22 * j13;
    const double i22 = Ixx * j33 - j13 * j13;
    const double i23 = -Ixx * j23;
    const double i33 = Ixx * j22;
    const double inv_det = 1.0 / (Ixx * i11 + j13 * i13);
    double ddp = (i11 * r1 + i12 * r2 + i13 * r3) * inv_det;
    double ddt = (i12 * r1 + i22 * r2 + i23 * r3) * inv_det;
    double ddy = (i13 * r1 + i23 * r2 + i33 * r3) * inv_det;
    if (!d2_torque) {
        ddp += a1;
        ddt += a2;
        ddy += a3;
    }
    out[0] = s[3];
    out[1] = s[4];
    out[2] = s[5];
    out[3] = k * (cp * st * cf + sp * sf) + f1 / m;
    out[4] = k * (sp * st * cf - cp * sf) + f2 / m;
    out[5] = k * ct * cf - g + f3 / m;
    out[6] = dp;
    out[7] = dt_;
    out[8] = dy;
    out[9] = ddp;
    out[10] = ddt;
    out[11] = ddy;
}

/* rk4_step(): one classical RK4 step over dt with u held; new state into out. */
static void rk4_step(const double *s, const double *u, double dt, double m, double g,
                     double Ixx, double Iyy, double Izz, int d2_torque, double *out)
{
    double k1[NX], k2[NX], k3[NX], k4[NX], y[NX];
    const double h2 = 0.5 * dt;
    int j;
    derivatives(s, u, m, g, Ixx, Iyy, Izz, d2_torque, k1);
    for (j = 0; j < NX; j++) y[j] = s[j] + h2 * k1[j];
    derivatives(y, u, m, g, Ixx, Iyy, Izz, d2_torque, k2);
    for (j = 0; j < NX; j++) y[j] = s[j] + h2 * k2[j];
    derivatives(y, u, m, g, Ixx, Iyy, Izz, d2_torque, k3);
    for (j = 0; j < NX; j++) y[j] = s[j] + dt * k3[j];
    derivatives(y, u, m, g, Ixx, Iyy, Izz, d2_torque, k4);
    const double h6 = dt / 6.0;
    for (j = 0; j < NX; j++) out[j] = s[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
}

/* -- formatting and logging ----------------------------------------------------------------- */

/* Python's repr() of a float: shortest round-trip digits, "nan", "inf", "1.0". */
static void repr(double v, char *buf, size_t n)
{
    int p;
    if (isnan(v)) { snprintf(buf, n, "nan"); return; }
    if (isinf(v)) { snprintf(buf, n, v > 0 ? "inf" : "-inf"); return; }
    for (p = 15; p <= 17; p++) {
        snprintf(buf, n, "%.*g", p, v);
        if (strtod(buf, NULL) == v) break;
    }
    if (!strpbrk(buf, ".e")) strncat(buf, ".0", n - strlen(buf) - 1);
}

static void emit(Instance *c, fmi2Status status, const char *text)
{
    static const char *const CATEGORY[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                           "logStatusError", "logStatusFatal", "logAll"};
    char safe[1200];
    size_t i, j = 0;
    if (!c->cb.logger) return;
    if (status == fmi2OK && !c->logging_on) return;
    /* the message is a printf format for the importer: escape '%' */
    for (i = 0; text[i] && j + 2 < sizeof safe; i++) {
        if (text[i] == '%') safe[j++] = '%';
        safe[j++] = text[i];
    }
    safe[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name, status, CATEGORY[status], safe);
}

/* Log "QuadrotorPlantC 'name' at t=... s: <msg>" as fmi2Error; return fmi2Error. */
static fmi2Status vlog_error(Instance *c, const char *fmt, va_list ap)
{
    char msg[400], text[600];
    vsnprintf(msg, sizeof msg, fmt, ap);
    snprintf(text, sizeof text, "%s '%s' at t=%.9g s: %s", QT_MODEL_IDENTIFIER, c->name,
             c->s.time, msg);
    emit(c, fmi2Error, text);
    return fmi2Error;
}

/* A refused call: log it as above and put the instance into Error (no step until reset). */
static fmi2Status fail(Instance *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_error(c, fmt, ap);
    va_end(ap);
    c->s.phase = PHASE_ERROR;
    return fmi2Error;
}

/* Rejected data that leaves the instance as it was and usable (a bad serialized state). */
static fmi2Status reject(Instance *c, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vlog_error(c, fmt, ap);
    va_end(ap);
    return fmi2Error;
}

/* Log "<Block> 'name': <text>" as fmi2Error (the wording the Python FMUs share), go to Error. */
static fmi2Status refuse(Instance *c, const char *text)
{
    char line[400];
    snprintf(line, sizeof line, "%s '%s': %s", QT_BLOCK_NAME, c->name, text);
    emit(c, fmi2Error, line);
    c->s.phase = PHASE_ERROR;
    return fmi2Error;
}

/* What to call so that a call allowed in the states `allowed` becomes possible: the entry of
 * the next such state of a normal run, else fmi2Reset. */
static const char *remedy(int phase, unsigned allowed)
{
    int p;
    if (phase != PHASE_ERROR)
        for (p = phase + 1; p <= PHASE_TERMINATED; p++)
            if (allowed & IN(p)) return PHASE_ENTRY[p];
    return PHASE_ENTRY[PHASE_INSTANTIATED];
}

/* "fmi2DoStep is not allowed in state Instantiated (call fmi2ExitInitializationMode first)" */
static fmi2Status refuse_call(Instance *c, const char *call, unsigned allowed)
{
    char text[300];
    snprintf(text, sizeof text, "%s is not allowed in state %s (call %s first)", call,
             PHASE_NAME[c->s.phase], remedy(c->s.phase, allowed));
    return refuse(c, text);
}

/* Refuse `call` unless the current state is one of `allowed` (one test on the hot path). */
#define REQUIRE(call, allowed)                                                               \
    do {                                                                                     \
        if (!((allowed) & IN(c->s.phase))) return refuse_call(c, call, allowed);             \
    } while (0)

/* -- state ------------------------------------------------------------------------------------ */

/* Quadrotor.reset(): the state from the initial-condition parameters. */
static void initial_state(State *s)
{
    double *x = s->r + QT_OUTPUT_FIRST;
    x[0] = s->r[VR_x0];
    x[1] = s->r[VR_y0];
    x[2] = s->r[VR_z0];
    x[3] = 0.0;
    x[4] = 0.0;
    x[5] = 0.0;
    x[6] = s->r[VR_phi0];
    x[7] = s->r[VR_theta0];
    x[8] = s->r[VR_psi0];
    x[9] = 0.0;
    x[10] = 0.0;
    x[11] = 0.0;
}

/* The state right after instantiation: defaults, start values, time 0. */
static void defaults(State *s)
{
    int vr;
    memset(s, 0, sizeof *s);
    s->magic = STATE_MAGIC;
    for (vr = 0; vr < QT_NVR; vr++) {
        if (QT_KIND[vr] == QT_PARAM_INTEGER) s->i[vr] = (int)QT_START[vr];
        else s->r[vr] = QT_START[vr];
    }
    initial_state(s);
    s->phase = PHASE_INSTANTIATED;
}

/* check_state(): NULL if the state is usable, else why not (into buf). */
static const char *check_state(const double *x, char *buf, size_t n)
{
    char v[40];
    int j;
    for (j = 0; j < NX; j++) {
        if (!isfinite(x[j])) {
            repr(x[j], v, sizeof v);
            snprintf(buf, n, "state %s=%s is not finite", QT_NAME[QT_OUTPUT_FIRST + j], v);
            return buf;
        }
    }
    for (j = 6; j <= 7; j++) {
        if (fabs(x[j]) >= QT_HALF_PI) {
            const char *name = QT_NAME[QT_OUTPUT_FIRST + j];
            snprintf(buf, n, "state %s=%.6g rad left |%s| < pi/2, where the Euler model is defined",
                     name, x[j], name);
            return buf;
        }
    }
    return NULL;
}

/* Parameter.check(): NULL if `v` is a valid value of parameter `vr`. */
static int param_ok(fmi2ValueReference vr, double v)
{
    int k, hit;
    if (!isfinite(v)) return 0;
    if (QT_KIND[vr] == QT_PARAM_INTEGER && QT_NCHOICES[vr] > 0) {
        for (k = 0, hit = 0; k < QT_NCHOICES[vr]; k++) hit |= (int)v == QT_CHOICES[vr][k];
        if (!hit) return 0;
    }
    if (QT_HAS_MIN[vr] && (v < QT_MIN[vr] || (QT_MIN_OPEN[vr] && v == QT_MIN[vr]))) return 0;
    if (QT_HAS_MAX[vr] && (v > QT_MAX[vr] || (QT_MAX_OPEN[vr] && v == QT_MAX[vr]))) return 0;
    return 1;
}

static fmi2Status bad_param(Instance *c, fmi2ValueReference vr, double v, int integer)
{
    char text[40];
    if (integer) snprintf(text, sizeof text, "%d", (int)v);
    else repr(v, text, sizeof text);
    return fail(c, "parameter %s=%s must be %s; the value was not applied", QT_NAME[vr], text,
                isfinite(v) ? QT_BOUNDS[vr] : "finite");
}

static int parameters_settable(Instance *c, fmi2ValueReference vr)
{
    char text[200];
    if (ALLOWED_FIXED & IN(c->s.phase)) return 1;
    snprintf(text, sizeof text,
             "parameter %s is fixed; it can only be set before fmi2ExitInitializationMode",
             QT_NAME[vr]);
    refuse(c, text);
    return 0;
}

#define CHECK_VRS(vr, nvr)                                                                   \
    do {                                                                                     \
        size_t k_;                                                                           \
        if (nvr > 0 && !vr) return fail(c, "NULL value reference array");                     \
        for (k_ = 0; k_ < nvr; k_++)                                                         \
            if (vr[k_] >= QT_NVR) return fail(c, "unknown value reference %u", vr[k_]);      \
    } while (0)

/* -- FMI 2.0: common functions ---------------------------------------------------------------- */

FMI2_Export const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

FMI2_Export const char *fmi2GetVersion(void) { return fmi2Version; }

FMI2_Export fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                          fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                          const fmi2CallbackFunctions *functions,
                                          fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance tmp, *c;
    (void)fmuResourceLocation;
    (void)visible;
    memset(&tmp, 0, sizeof tmp);
    if (functions) tmp.cb = *functions;
    tmp.name = (char *)(instanceName ? instanceName : "?");
    if (!instanceName || !instanceName[0]) {
        emit(&tmp, fmi2Error, QT_MODEL_IDENTIFIER ": fmi2Instantiate needs an instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        emit(&tmp, fmi2Error, QT_MODEL_IDENTIFIER " is a Co-Simulation FMU only");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, QT_GUID) != 0) {
        char text[300];
        snprintf(text, sizeof text, QT_MODEL_IDENTIFIER ": GUID %s does not match %s",
                 fmuGUID ? fmuGUID : "(null)", QT_GUID);
        emit(&tmp, fmi2Error, text);
        return NULL;
    }
    c = calloc(1, sizeof *c);
    if (!c) return NULL;
    c->name = malloc(strlen(instanceName) + 1);
    if (!c->name) {
        free(c);
        return NULL;
    }
    strcpy(c->name, instanceName);
    c->cb = tmp.cb;
    c->logging_on = loggingOn != fmi2False;
    defaults(&c->s);
    return c;
}

FMI2_Export void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = comp;
    if (!c) return;
    free(c->name);
    free(c);
}

FMI2_Export fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn,
                                           size_t nCategories, const fmi2String categories[])
{
    Instance *c = comp;
    (void)nCategories;
    (void)categories;
    if (!c) return fmi2Error;
    c->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                                           fmi2Real tolerance, fmi2Real startTime,
                                           fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetupExperiment", ALLOWED_SETUP);
    if (!isfinite(startTime)) return fail(c, "start time %g is not finite", startTime);
    c->s.start_time = c->s.time = startTime;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = comp;
    if (!c) return fmi2Error;
    REQUIRE("fmi2EnterInitializationMode", ALLOWED_ENTER);
    c->s.phase = PHASE_INIT;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = comp;
    if (!c) return fmi2Error;
    REQUIRE("fmi2ExitInitializationMode", ALLOWED_EXIT);
    c->s.phase = PHASE_STEP;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = comp;
    if (!c) return fmi2Error;
    REQUIRE("fmi2Terminate", ALLOWED_TERMINATE);
    c->s.phase = PHASE_TERMINATED;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = comp;
    if (!c) return fmi2Error;
    defaults(&c->s);
    return fmi2OK;
}

/* -- getters and setters ---------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   fmi2Real value[])
{
    Instance *c = comp;
    size_t k;
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetReal", ALLOWED_GET);
    CHECK_VRS(vr, nvr);
    for (k = 0; k < nvr; k++) {
        if (QT_KIND[vr[k]] == QT_PARAM_INTEGER)
            return fail(c, "%s is an Integer, not a Real", QT_NAME[vr[k]]);
        value[k] = c->s.r[vr[k]];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Integer value[])
{
    Instance *c = comp;
    size_t k;
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetInteger", ALLOWED_GET);
    CHECK_VRS(vr, nvr);
    for (k = 0; k < nvr; k++) {
        if (QT_KIND[vr[k]] != QT_PARAM_INTEGER)
            return fail(c, "%s is a Real, not an Integer", QT_NAME[vr[k]]);
        value[k] = c->s.i[vr[k]];
    }
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, fmi2Boolean value[])
{
    Instance *c = comp;
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetBoolean", ALLOWED_GET);
    return nvr ? fail(c, "the FMU has no Boolean variables") : fmi2OK;
}

FMI2_Export fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[],
                                     size_t nvr, fmi2String value[])
{
    Instance *c = comp;
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetString", ALLOWED_GET);
    return nvr ? fail(c, "the FMU has no String variables") : fmi2OK;
}

FMI2_Export fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                                   const fmi2Real value[])
{
    Instance *c = comp;
    size_t k;
    int reinit = 0;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetReal", ALLOWED_SET);
    CHECK_VRS(vr, nvr);
    /* check everything first: a refused call changes nothing */
    for (k = 0; k < nvr; k++) {
        const fmi2ValueReference r = vr[k];
        const double v = value[k];
        switch (QT_KIND[r]) {
        case QT_INPUT:
            if (!isfinite(v)) {
                char text[40];
                repr(v, text, sizeof text);
                return fail(c, "input %s=%s is not finite; the value was not applied",
                            QT_NAME[r], text);
            }
            break;
        case QT_PARAM_REAL:
            if (!parameters_settable(c, r)) return fmi2Error;
            if (!param_ok(r, v)) return bad_param(c, r, v, 0);
            reinit = 1;
            break;
        case QT_PARAM_INTEGER:
            return fail(c, "%s is an Integer: set it with fmi2SetInteger", QT_NAME[r]);
        default:
            return fail(c, "%s is an output: it cannot be set", QT_NAME[r]);
        }
    }
    for (k = 0; k < nvr; k++) c->s.r[vr[k]] = value[k];
    if (reinit) initial_state(&c->s); /* outputs follow the initial-condition parameters */
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Integer value[])
{
    Instance *c = comp;
    size_t k;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetInteger", ALLOWED_SET);
    CHECK_VRS(vr, nvr);
    for (k = 0; k < nvr; k++) {
        if (QT_KIND[vr[k]] != QT_PARAM_INTEGER)
            return fail(c, "%s is not an Integer parameter", QT_NAME[vr[k]]);
        if (!parameters_settable(c, vr[k])) return fmi2Error;
        if (!param_ok(vr[k], (double)value[k])) return bad_param(c, vr[k], value[k], 1);
    }
    for (k = 0; k < nvr; k++) c->s.i[vr[k]] = value[k];
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[],
                                      size_t nvr, const fmi2Boolean value[])
{
    Instance *c = comp;
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetBoolean", ALLOWED_SET);
    return nvr ? fail(c, "the FMU has no Boolean variables") : fmi2OK;
}

FMI2_Export fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[],
                                     size_t nvr, const fmi2String value[])
{
    Instance *c = comp;
    (void)vr;
    (void)value;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetString", ALLOWED_SET);
    return nvr ? fail(c, "the FMU has no String variables") : fmi2OK;
}

/* -- FMU state -------------------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    Instance *c = comp;
    State *s;
    if (!c || !FMUstate) return fmi2Error;
    s = *FMUstate; /* an earlier state may be handed back for reuse */
    if (!s) {
        s = malloc(sizeof *s);
        if (!s) return fail(c, "out of memory for an FMU state");
    } else if (s->magic != STATE_MAGIC) {
        return fail(c, "fmi2GetFMUstate was given a state that is not a " QT_MODEL_IDENTIFIER
                       " state");
    }
    *s = c->s;
    *FMUstate = s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate FMUstate)
{
    Instance *c = comp;
    const State *s = FMUstate;
    if (!c) return fmi2Error;
    if (!s || s->magic != STATE_MAGIC)
        return fail(c, "fmi2SetFMUstate was given a state that is not a " QT_MODEL_IDENTIFIER
                       " state");
    c->s = *s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *FMUstate)
{
    (void)comp;
    if (!FMUstate) return fmi2OK;
    if (*FMUstate) ((State *)*FMUstate)->magic = 0;
    free(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

/* Serialized layout: 8-byte tag, version, sizeof(State), then the State bytes (same binary
 * only, as FMI 2.0 requires). */
#define SERIAL_HEAD (sizeof SERIAL_TAG + 2 * sizeof(unsigned))

FMI2_Export fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate FMUstate,
                                                  size_t *size)
{
    (void)comp;
    (void)FMUstate;
    if (!size) return fmi2Error;
    *size = SERIAL_HEAD + sizeof(State);
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate FMUstate,
                                             fmi2Byte serializedState[], size_t size)
{
    Instance *c = comp;
    const State *s = FMUstate;
    const unsigned head[2] = {STATE_VERSION, (unsigned)sizeof(State)};
    if (!c) return fmi2Error;
    if (!s || s->magic != STATE_MAGIC) return fail(c, "not a " QT_MODEL_IDENTIFIER " state");
    if (!serializedState || size < SERIAL_HEAD + sizeof(State))
        return fail(c, "serialization buffer of %zu bytes is too small (%zu needed)", size,
                    SERIAL_HEAD + sizeof(State));
    memcpy(serializedState, SERIAL_TAG, sizeof SERIAL_TAG);
    memcpy(serializedState + sizeof SERIAL_TAG, head, sizeof head);
    memcpy(serializedState + SERIAL_HEAD, s, sizeof(State));
    return fmi2OK;
}

/* NULL if a deserialized state is one this FMU could have produced, else why not (into buf):
 * the values must pass the checks the setters and doStep apply. */
static const char *state_problem(const State *s, char *buf, size_t n)
{
    int vr;
    if (s->magic != STATE_MAGIC) return "the state's magic number is wrong";
    if (s->phase < 0 || s->phase >= PHASE_COUNT) {
        snprintf(buf, n, "state code %d is not an FMI state", s->phase);
        return buf;
    }
    if (s->stepped != 0 && s->stepped != 1) return "the step flag is neither 0 nor 1";
    if (!isfinite(s->time) || !isfinite(s->start_time)) return "the time is not finite";
    for (vr = 0; vr < QT_NVR; vr++) {
        const int integer = QT_KIND[vr] == QT_PARAM_INTEGER;
        const double v = integer ? (double)s->i[vr] : s->r[vr];
        /* the slot of the other type is never used and always 0 */
        if (integer ? s->r[vr] != 0.0 : s->i[vr] != 0) {
            snprintf(buf, n, "unused slot of %s is not 0", QT_NAME[vr]);
            return buf;
        }
        if (QT_KIND[vr] == QT_PARAM_REAL || integer) {
            if (!param_ok((fmi2ValueReference)vr, v)) {
                char text[40];
                if (integer) snprintf(text, sizeof text, "%d", s->i[vr]);
                else repr(v, text, sizeof text);
                snprintf(buf, n, "parameter %s=%s is not %s", QT_NAME[vr], text,
                         isfinite(v) ? QT_BOUNDS[vr] : "finite");
                return buf;
            }
        } else if (QT_KIND[vr] == QT_INPUT && !isfinite(v)) {
            snprintf(buf, n, "input %s is not finite", QT_NAME[vr]);
            return buf;
        }
    }
    return check_state(s->r + QT_OUTPUT_FIRST, buf, n);
}

FMI2_Export fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp,
                                               const fmi2Byte serializedState[], size_t size,
                                               fmi2FMUstate *FMUstate)
{
    Instance *c = comp;
    unsigned head[2];
    State tmp, *s;
    char why[200];
    const char *problem;
    /* a bad buffer is data, not a wrong call: it is refused and the instance stays usable */
    if (!c || !FMUstate) return fmi2Error;
    if (!serializedState || size != SERIAL_HEAD + sizeof(State)
        || memcmp(serializedState, SERIAL_TAG, sizeof SERIAL_TAG) != 0)
        return reject(c, "not a serialized " QT_MODEL_IDENTIFIER " state (%zu bytes)", size);
    memcpy(head, serializedState + sizeof SERIAL_TAG, sizeof head);
    if (head[0] != STATE_VERSION || head[1] != sizeof(State))
        return reject(c, "serialized state version %u/%u, expected %u/%u", head[0], head[1],
                      STATE_VERSION, (unsigned)sizeof(State));
    memcpy(&tmp, serializedState + SERIAL_HEAD, sizeof tmp);
    problem = state_problem(&tmp, why, sizeof why);
    if (problem) return reject(c, "corrupt serialized state: %s; it was not read", problem);
    s = *FMUstate;
    if (!s) {
        s = malloc(sizeof *s);
        if (!s) return reject(c, "out of memory for an FMU state");
    } else if (s->magic != STATE_MAGIC) {
        return reject(c, "fmi2DeSerializeFMUstate was given a state that is not a "
                         QT_MODEL_IDENTIFIER " state");
    }
    *s = tmp;
    *FMUstate = s;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp,
                                                    const fmi2ValueReference vUnknown_ref[],
                                                    size_t nUnknown,
                                                    const fmi2ValueReference vKnown_ref[],
                                                    size_t nKnown, const fmi2Real dvKnown[],
                                                    fmi2Real dvUnknown[])
{
    Instance *c = comp;
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    if (!c) return fmi2Error;
    return fail(c, "directional derivatives are not provided");
}

/* -- FMI 2.0: Co-Simulation ------------------------------------------------------------------- */

FMI2_Export fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp,
                                                   const fmi2ValueReference vr[], size_t nvr,
                                                   const fmi2Integer order[],
                                                   const fmi2Real value[])
{
    Instance *c = comp;
    (void)vr;
    (void)order;
    (void)value;
    if (!c) return fmi2Error;
    REQUIRE("fmi2SetRealInputDerivatives", ALLOWED_SET);
    return nvr ? fail(c, "input derivatives are not supported (canInterpolateInputs=false)")
               : fmi2OK;
}

FMI2_Export fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp,
                                                    const fmi2ValueReference vr[], size_t nvr,
                                                    const fmi2Integer order[], fmi2Real value[])
{
    Instance *c = comp;
    (void)vr;
    (void)order;
    (void)value;
    if (!c) return fmi2Error;
    REQUIRE("fmi2GetRealOutputDerivatives", ALLOWED_GET);
    return nvr ? fail(c, "output derivatives are not provided") : fmi2OK;
}

FMI2_Export fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                                  fmi2Real communicationStepSize,
                                  fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = comp;
    double next[NX];
    char why[200], text[400];
    const double *r;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!c) return fmi2Error;
    REQUIRE("fmi2DoStep", ALLOWED_STEP);
    if (!(communicationStepSize > 0.0 && isfinite(communicationStepSize))) {
        char h[40];
        repr(communicationStepSize, h, sizeof h);
        return fail(c, "communication step size %s must be positive and finite", h);
    }
    if (!isfinite(currentCommunicationPoint)) {
        char t[40];
        repr(currentCommunicationPoint, t, sizeof t);
        return fail(c, "communication point %s is not finite", t);
    }
    r = c->s.r;
    rk4_step(r + QT_OUTPUT_FIRST, r + QT_INPUT_FIRST, communicationStepSize, r[VR_m], r[VR_g],
             r[VR_Ixx], r[VR_Iyy], r[VR_Izz], c->s.i[VR_d2_mode] == 1, next);
    if (check_state(next, why, sizeof why)) {
        snprintf(text, sizeof text, "%s '%s' step t=%.9g s, h=%.3g s discarded: %s",
                 QT_MODEL_IDENTIFIER, c->name, currentCommunicationPoint, communicationStepSize,
                 why);
        emit(c, fmi2Discard, text);
        return fmi2Discard;
    }
    memcpy(c->s.r + QT_OUTPUT_FIRST, next, sizeof next);
    c->s.time = currentCommunicationPoint + communicationStepSize;
    c->s.stepped = 1;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = comp;
    if (!c) return fmi2Error;
    return fail(c, "fmi2CancelStep: doStep is never asynchronous here");
}

FMI2_Export fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s,
                                     fmi2Status *value)
{
    (void)comp;
    (void)s;
    (void)value;
    return fmi2Discard; /* only defined after fmi2Pending, which this FMU never returns */
}

FMI2_Export fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s,
                                         fmi2Real *value)
{
    Instance *c = comp;
    if (!c || !value) return fmi2Error;
    if (s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = c->s.time;
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Integer *value)
{
    (void)comp;
    (void)s;
    (void)value;
    return fmi2Discard;
}

FMI2_Export fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s,
                                            fmi2Boolean *value)
{
    Instance *c = comp;
    if (!c || !value) return fmi2Error;
    if (s != fmi2Terminated) return fmi2Discard;
    *value = fmi2False; /* the plant never asks to end the simulation */
    return fmi2OK;
}

FMI2_Export fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s,
                                           fmi2String *value)
{
    (void)comp;
    (void)s;
    (void)value;
    return fmi2Discard;
}
