/* qt_front.h: the logic quadtrack's two FMI fronts of the Python FMUs share, written once
 * (pythonfmu_shim.c in front of pythonfmu 0.7.0, FMI 2.0; pythonfmu3_shim.c in front of
 * pythonfmu3 0.3.4, FMI 3.0), as qt_glue.h is the core of the native twins' two glues. Each
 * front keeps what differs between the versions: its exported functions' signatures, the
 * importer's logger, instantiation, and what only one version has (docs/fmus.md):
 *   - loading pythonfmu's library next to the front, never unloading it, and releasing its
 *     interpreter state once from an exit handler (defect 1 of both fronts);
 *   - the instance (Front): the worst status the slave logged during a call, merged with the
 *     one pythonfmu returned; after Fatal every call refused with Fatal and the instance leaked;
 *   - refusing a careless host's call through the slave's channel (fmiXSetString on
 *     QT_FRONT_VR), after qt_guard.h's checks of value references, arrays and pointers;
 *   - the start of every call (FRONT), forwarding (FORWARD, FORWARD0), the checked getters
 *     and setters (CHECKED) and those of the types without variables (typeless);
 *   - the registry's FMU state handles standing for pythonfmu's states, and the six state
 *     calls, which FMI 2.0 and 3.0 name apart but define alike; freeing an instance; the
 *     debug-logging switch.
 *
 * A front defines _GNU_SOURCE (dladdr) before its first include and includes its FMI
 * headers and front_vars.h; then, before including this file: QT_FMI_VERSION (2 or 3: the
 * FMI types and statuses below and qt_guard.h's words), QT_REAL_FUNCTIONS(X) (pythonfmu's
 * functions it calls, each then in real_<name>), QT_REAL_REQUIRED(X) (those a library must
 * have to be loaded), QT_REAL_KIND (what a library without them is not), QT_FRONT_FIELDS (its
 * members of Front: the importer's callbacks) and the names of the calls this core makes:
 * QT_REAL_SET_STRING with QT_ONE_STRING(vr, value) (its arguments after the instance for one
 * String), QT_REAL_FREE_INSTANCE, QT_REAL_GET_STATE, QT_REAL_SET_STATE, QT_REAL_FREE_STATE,
 * QT_REAL_STATE_SIZE, QT_REAL_SERIALIZE, QT_REAL_DESERIALIZE. After it, it defines
 * host_log() (one line to the importer's logger) and front_fatal() (the line of a call on a
 * dead instance, or of a library that did not load). Every function of the core that starts
 * a call takes the host's handle as `instance` and the call's name from the front, which
 * its messages say.
 */
#ifndef QT_FRONT_H
#define QT_FRONT_H

#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

#include "qt_guard.h"

/* -- the resource location ---------------------------------------------------------------------- */

/* pythonfmu reads its slave from the resource location it is given, stripping "file://" and
 * nothing else: any other form (file:/p and file://localhost/p, which RFC 8089 allows and
 * fmpy and other importers write; percent-encoding; a folder that does not exist or is not
 * this FMU's) made pythonfmu crash (FMI 2.0: SIGSEGV) or hang (FMI 3.0) on its Python
 * exception. So the front parses the location itself, checks the folder is this FMU's
 * resources (slavemodule.txt naming this block's slave, and that script), and hands pythonfmu
 * a form it reads right; anything else is refused with NULL and one log line. */
static int qt_hex(int ch)
{
    if (ch >= '0' && ch <= '9') return ch - '0';
    if (ch >= 'a' && ch <= 'f') return ch - 'a' + 10;
    if (ch >= 'A' && ch <= 'F') return ch - 'A' + 10;
    return -1;
}

static int qt_alpha(int ch) { return (ch >= 'a' && ch <= 'z') || (ch >= 'A' && ch <= 'Z'); }

static int qt_word(int ch) { return qt_alpha(ch) || (ch >= '0' && ch <= '9') || ch == '_'; }

/* NULL when the slave script `module` is this block's (quadtrack[3]_<block>_<digest>, as
 * fmus/build.py names it), else why not. */
static const char *qt_slave_problem(const char *module)
{
    const char *p = module, *name = QT_MODEL_IDENTIFIER;
    size_t n = strlen(name);
    if (strncmp(p, "quadtrack", 9) != 0) return "it names no quadtrack slave";
    p += 9;
#if QT_FMI_VERSION == 3
    if (*p++ != '3') return "it names the slave of another FMI version";
#endif
    if (*p++ != '_' || strncasecmp(p, name, n) != 0 || p[n] != '_')
        return "it names the slave of another block";
    for (p += n + 1; *p; p++)
        if (!qt_word((unsigned char)*p)) return "its slave name is not a module name";
    return NULL;
}

/* The FMU's resources folder, as a plain absolute path without a trailing slash, into dir
 * (n bytes), from the location an importer passed: a file URI (RFC 8089: file:///p, file:/p,
 * file://localhost/p, percent-encoded: FMI 2.0's fmuResourceLocation) or an absolute path
 * (FMI 3.0's resourcePath; either version takes both forms, as importers pass both). NULL when
 * it is usable, else the reason, written into why. */
static const char *qt_resource_dir(const char *loc, char *dir, size_t n, char *why, size_t nwhy)
{
    const char *p = loc, *bad;
    size_t k = 0;
    int uri = 0;
    struct stat st;
    char file[4400], module[256];
    FILE *f;
    if (loc[0] == '\0') {
        snprintf(why, nwhy, "the resource location is empty (expected this FMU's resources "
                 "folder, file:///path/resources)");
        return why;
    }
    if (strncasecmp(loc, "file:", 5) == 0) {
        uri = 1;
        p = loc + 5;
        if (p[0] == '/' && p[1] == '/') { /* an authority: empty or localhost only */
            const char *host = p + 2, *end = strchr(host, '/');
            size_t len = end != NULL ? (size_t)(end - host) : strlen(host);
            if (!(len == 0 || (len == 9 && strncasecmp(host, "localhost", 9) == 0))) {
                snprintf(why, nwhy, "resource location '%.200s' names the host '%.*s': only "
                         "local files are read (file:///path)", loc, (int)(len > 60 ? 60 : len),
                         host);
                return why;
            }
            p = end != NULL ? end : host + len;
        }
    } else {
        const char *q = loc; /* another scheme (RFC 3986: ALPHA *(ALPHA / DIGIT / + - .) ":") */
        if (qt_alpha((unsigned char)*q)) {
            while (qt_word((unsigned char)*q) || *q == '+' || *q == '-' || *q == '.') q++;
            if (*q == ':') {
                snprintf(why, nwhy, "resource location '%.200s' is neither a file: URI nor a "
                         "path", loc);
                return why;
            }
        }
    }
    if (p[0] != '/') {
        snprintf(why, nwhy, "resource location '%.200s' is not absolute (file:///path or "
                 "/path)", loc);
        return why;
    }
    for (; *p; p++) {
        int ch = (unsigned char)*p;
        if (uri && (ch == '?' || ch == '#')) {
            snprintf(why, nwhy, "resource location '%.200s' has a query or a fragment (a "
                     "folder is a path)", loc);
            return why;
        }
        if (uri && ch == '%') {
            int hi = qt_hex((unsigned char)p[1]), lo = hi < 0 ? -1 : qt_hex((unsigned char)p[2]);
            if (hi < 0 || lo < 0) {
                snprintf(why, nwhy, "resource location '%.200s': a '%%' is not followed by two "
                         "hexadecimal digits", loc);
                return why;
            }
            ch = hi * 16 + lo;
            p += 2;
            if (ch == 0) {
                snprintf(why, nwhy, "resource location '%.200s' encodes a NUL byte", loc);
                return why;
            }
        }
        if (k + 1 >= n) {
            snprintf(why, nwhy, "resource location is longer than %zu bytes", n - 1);
            return why;
        }
        dir[k++] = (char)ch;
    }
    while (k > 1 && dir[k - 1] == '/') k--;
    dir[k] = '\0';
    /* what pythonfmu would read otherwise than written (it replaces %20 and file://) */
    if (strstr(dir, "%20") != NULL || strstr(dir, "file://") != NULL) {
        snprintf(why, nwhy, "resource folder %.300s holds '%%20' or 'file://', which "
                 "pythonfmu misreads", dir);
        return why;
    }
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode)) {
        snprintf(why, nwhy, "resource location '%.200s': %.200s %s", loc, dir,
                 stat(dir, &st) != 0 ? "does not exist" : "is not a folder");
        return why;
    }
    snprintf(file, sizeof file, "%s/slavemodule.txt", dir);
    f = fopen(file, "r");
    module[0] = '\0';
    if (f != NULL) {
        if (fgets(module, sizeof module, f) == NULL) module[0] = '\0';
        fclose(f);
        module[strcspn(module, "\r\n")] = '\0';
    }
    bad = f == NULL ? "it has no slavemodule.txt" : qt_slave_problem(module);
    if (bad == NULL) {
        snprintf(file, sizeof file, "%s/%s.py", dir, module);
        if (stat(file, &st) != 0 || !S_ISREG(st.st_mode)) bad = "its slave script is missing";
    }
    if (bad != NULL) {
        snprintf(why, nwhy, "resource location '%.200s' is not this FMU's resources folder "
                 "(%s)", loc, bad);
        return why;
    }
    return NULL;
}

/* -- the FMI version's types and statuses ----------------------------------------------------- */

/* Handles (instances, FMU states) are void pointers in both versions: the core takes void *. */
#if QT_FMI_VERSION == 3
typedef fmi3Status QfStatus;
typedef fmi3Boolean QfBoolean;
typedef fmi3String QfString;
typedef fmi3Byte QfByte;
typedef fmi3ValueReference QfValueReference;
#define QF_OK fmi3OK
#define QF_WARNING fmi3Warning
#define QF_ERROR fmi3Error
#define QF_FATAL fmi3Fatal
#else
typedef fmi2Status QfStatus;
typedef fmi2Boolean QfBoolean;
typedef fmi2String QfString;
typedef fmi2Byte QfByte;
typedef fmi2ValueReference QfValueReference;
#define QF_OK fmi2OK
#define QF_WARNING fmi2Warning
#define QF_ERROR fmi2Error
#define QF_FATAL fmi2Fatal
#endif

/* -- the real library ------------------------------------------------------------------------- */

static void *real_lib = NULL;
static char real_path[4096];
static char load_error[4600];

#define DECLARE(f) static f##TYPE *real_##f = NULL;
QT_REAL_FUNCTIONS(DECLARE)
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
    int missing = 0;
    /* memcpy: ISO C has no cast from an object pointer to a function pointer */
#define RESOLVE(f) { void *p = dlsym(lib, #f); memcpy(&real_##f, &p, sizeof p); }
    QT_REAL_FUNCTIONS(RESOLVE)
#undef RESOLVE
#define REQUIRE(f) missing |= real_##f == NULL;
    QT_REAL_REQUIRED(REQUIRE)
#undef REQUIRE
    if (missing) {
        snprintf(load_error, sizeof load_error, "%s is not " QT_REAL_KIND, real_path);
        return 0;  /* never dlclose: pythonfmu does not survive being loaded again */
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
    void *inner;          /* pythonfmu's instance */
    void *handle;         /* what the host holds: this instance's slot in qt_guard.h */
    QT_FRONT_FIELDS
    QfBoolean logging_on; /* the importer's wish; pythonfmu itself always logs to the front */
    QfStatus worst;       /* the worst status logged during the current call */
    int dead;             /* pythonfmu answered Fatal (and released its Python objects) */
    char name[256];
} Front;

static void host_log(const Front *s, QfStatus status, const char *category, const char *text);
static void front_fatal(Front *s, const char *text);

/* Optional hooks of a front that holds state of its own beside the slave's (the clocked
 * FMI 3.0 front, QT_CLOCKED in pythonfmu3_shim.c): QT_ANSWERED(s, status) sees every merged
 * status (a refused call puts the slave in Error); QT_STATE_EXTRA bytes lead each serialized
 * state, QT_STATE_KEPT(s, slot) / QT_STATE_SET(s, slot) store the front's part with a state
 * handle and bring it back (QT_STATE_CHECK(s, slot): NULL, or why a state is refused when
 * set), QT_STATE_WRITE(s, slot, bytes) / QT_STATE_READ(s, bytes, size) (how many bytes it
 * took) write and read it. */
#ifndef QT_ANSWERED
#define QT_ANSWERED(s, status) ((void)0)
#endif
#ifndef QT_STATE_EXTRA
#define QT_STATE_EXTRA 0
#define QT_STATE_KEPT(s, slot) ((void)0)
#define QT_STATE_SET(s, slot) ((void)0)
#define QT_STATE_WRITE(s, slot, bytes) ((void)0)
#define QT_STATE_READ(s, bytes, size) ((size_t)0)
#define QT_STATE_CHECK(s, slot) ((const char *)NULL)
#define QT_STATE_READ_END(s) ((void)0)
#endif

static QfStatus merged(Front *s, QfStatus returned)
{
    QfStatus logged, out;
    if (returned == QF_FATAL) {
        s->dead = 1;
        return QF_FATAL;
    }
    logged = s->worst == QF_FATAL ? QF_ERROR : s->worst;
    out = logged > returned ? logged : returned;
    QT_ANSWERED(s, out);
    return out;
}

static int usable(Front *s, const char *call)
{
    if (s->dead) {
        char text[320];
        snprintf(text, sizeof text, "%s: the instance answered " QT_FMI "Fatal before and "
                 "cannot be used any more (free it and instantiate a new one)", call);
        front_fatal(s, text);
        return 0;
    }
    s->worst = QF_OK;
    return 1;
}

/* Every call starts here: the host's handle to our instance (else Error: there is no
 * instance to log to), and one that has not died. */
#define FRONT(call)                                                  \
    Front *s = (Front *)qt_instance(instance);                       \
    if (s == NULL) return QF_ERROR;                                  \
    if (!usable(s, call)) return QF_FATAL

/* A function pythonfmu's library lacks: Error and a line. */
static QfStatus absent(Front *s, const char *call)
{
    char text[200];
    snprintf(text, sizeof text, "%s is not provided by pythonfmu", call);
    host_log(s, QF_ERROR, "logStatusError", text);
    return QF_ERROR;
}

/* The call's answer is pythonfmu's function `name`'s, merged with what the slave logged. */
#define FORWARD(name, ...)                                           \
    if (real_##name == NULL) return absent(s, #name);                \
    return merged(s, real_##name(s->inner, __VA_ARGS__))

/* A call that takes the instance only: pythonfmu's answer, merged with what the slave logged. */
#define FORWARD0(name)                                               \
    FRONT(#name);                                                    \
    return merged(s, real_##name(s->inner))

/* Refuse a careless call as the slave refuses any call: through the channel, the slave logs
 * "<Block> '<instance>': <why>" at Error and goes to Error (as the twins' glue does). */
static QfStatus refuse(Front *s, const char *why)
{
    char text[600];
    const QfValueReference vr = QT_FRONT_VR;
    QfString value = text;
    size_t i;
    snprintf(text, sizeof text, "%s", why);
    for (i = 0; text[i] != '\0'; i++) /* pythonfmu decodes the text as UTF-8 */
        if ((unsigned char)text[i] > 127) text[i] = '?';
    s->worst = QF_OK;
    if (QT_REAL_SET_STRING != NULL) {
        QfStatus status = merged(s, QT_REAL_SET_STRING(s->inner, QT_ONE_STRING(&vr, &value)));
        if (status == QF_FATAL) return QF_FATAL;
        if (s->worst >= QF_ERROR) return QF_ERROR;
    }
    /* a slave without the channel: the line at least */
    snprintf(text, sizeof text, "%s '%s': %s", QT_BLOCK_NAME, s->name, why);
    host_log(s, QF_ERROR, "logStatusError", text);
    return QF_ERROR;
}

/* A function the front needs and pythonfmu's library lacks: the refusal. */
static QfStatus not_provided(Front *s, const char *call)
{
    char text[200];
    snprintf(text, sizeof text, "%s is not provided", call);
    return refuse(s, text);
}

/* qt_guard.h's check of a get or set call (nValues must be nvr: the FMU has scalars only;
 * FMI 2.0 passes nvr): OK, or the refusal. */
static QfStatus check_values(Front *s, const char *call, char type, const QfValueReference vr[],
                             size_t nvr, const void *values, size_t nValues)
{
    char buf[300];
    const char *why;
    if (nvr != nValues) {
        snprintf(buf, sizeof buf, "%s: %zu values for %zu value references (every variable is "
                 "a scalar)", call, nValues, nvr);
        return refuse(s, buf);
    }
    why = qt_values_problem(call, type, vr, nvr, values, buf, sizeof buf);
    return why != NULL ? refuse(s, why) : QF_OK;
}

/* A checked get or set of a type the FMU has variables of, in a function whose arguments
 * are (instance, vr, nvr, ...): the check of `values` (nValues of them), then pythonfmu's
 * `name` with vr, nvr and the rest of the host's arguments. */
#define CHECKED(name, type, values, nValues, ...)                                            \
    FRONT(#name);                                                                            \
    if (check_values(s, #name, type, vr, nvr, values, nValues) != QF_OK) return QF_ERROR;    \
    FORWARD(name, vr, nvr, __VA_ARGS__)

/* A get or set of a type the FMU has no variables of (Boolean, String): any value reference
 * is refused (the variable it is, and its type), nvr = 0 does nothing. */
static QfStatus typeless(void *instance, const char *call, char type,
                         const QfValueReference vr[], size_t nvr, const void *values,
                         size_t nValues)
{
    FRONT(call);
    return check_values(s, call, type, vr, nvr, values, nValues);
}

/* A pointer argument that must not be NULL: OK, or the refusal. */
static QfStatus need(Front *s, const char *call, const void *p, const char *what)
{
    char buf[200];
    const char *why = qt_pointer_problem(call, p, what, buf, sizeof buf);
    return why != NULL ? refuse(s, why) : QF_OK;
}

/* The host's switch: not forwarded, pythonfmu must keep logging to the front. */
static QfStatus set_logging(void *instance, const char *call, QfBoolean loggingOn)
{
    FRONT(call);
    s->logging_on = loggingOn;
    return QF_OK;
}

/* -- FMU states: our handles for pythonfmu's -------------------------------------------------- */

/* The registry slot of state handle `st` if it is one of s's live states, else NULL
 * (refused). The slot's object is pythonfmu's state. */
static QtSlot *own_state(Front *s, const char *call, void *st)
{
    char buf[500];
    int why;
    void *owner = NULL;
    const Front *o;
    QtSlot *slot = qt_state(s->handle, st, &why, &owner);
    if (slot != NULL) return slot;
    o = (const Front *)qt_instance(owner);
    refuse(s, qt_state_problem(call, why, o != NULL ? o->name : "?", buf, sizeof buf));
    return NULL;
}

static void free_inner_state(Front *s, void *inner)
{
    if (inner != NULL && QT_REAL_FREE_STATE != NULL) QT_REAL_FREE_STATE(s->inner, &inner);
}

/* A second call, or one with a pointer the front never handed out, does nothing. */
static void free_front(void *instance)
{
    Front *s = (Front *)qt_instance(instance);
    void *inner;
    if (s == NULL) return;
    while ((inner = qt_pop_state(instance)) != NULL) /* all the instance's memory */
        if (!s->dead) free_inner_state(s, inner);
    qt_end_instance(instance);
    if (s->dead) return;  /* leaked on purpose: pythonfmu points into s */
    QT_REAL_FREE_INSTANCE(s->inner);
    free(s);
}

/* pythonfmu's new state `inner` behind the host's handle: into the slot `reuse` (the old one
 * freed), or a new handle into *FMUstate. */
static QfStatus keep_state(Front *s, const char *call, QtSlot *reuse, void *inner,
                           void **FMUstate, QfStatus status)
{
    char text[300];
    void *h;
    if (inner == NULL) return status > QF_ERROR ? status : QF_ERROR;
    if (reuse != NULL) {
        void *old = reuse->obj;
        reuse->obj = inner;
        free_inner_state(s, old);
        QT_STATE_KEPT(s, reuse);
        return status;
    }
    h = qt_new_state(s->handle, inner);
    if (h == NULL) {
        free_inner_state(s, inner);
        snprintf(text, sizeof text, "%s: %s", call, QT_TOO_MANY_STATES);
        return refuse(s, text);
    }
    QT_STATE_KEPT(s, (QtSlot *)h);
    *FMUstate = h;
    return status;
}

static QfStatus get_state(void *instance, const char *call, void **FMUstate)
{
    QtSlot *reuse = NULL;
    void *inner = NULL;
    FRONT(call);
    if (need(s, call, FMUstate, "the " QT_FMUSTATE " pointer") != QF_OK) return QF_ERROR;
    /* an earlier state of this instance may be handed back for reuse (pythonfmu ignores it) */
    if (*FMUstate != NULL && (reuse = own_state(s, call, *FMUstate)) == NULL) return QF_ERROR;
    if (QT_REAL_GET_STATE == NULL) return not_provided(s, call);
    return keep_state(s, call, reuse, inner, FMUstate,
                      merged(s, QT_REAL_GET_STATE(s->inner, &inner)));
}

static QfStatus set_state(void *instance, const char *call, void *FMUstate)
{
    QtSlot *slot;
    FRONT(call);
    if ((slot = own_state(s, call, FMUstate)) == NULL) return QF_ERROR;
    if (QT_REAL_SET_STATE == NULL) return absent(s, call);
    {
        const char *why = QT_STATE_CHECK(s, slot);
        QfStatus status;
        if (why != NULL) {
            char text[400];
            snprintf(text, sizeof text, "%s: not a valid state of this FMU (%s); nothing was "
                     "changed", call, why);
            return refuse(s, text);
        }
        status = merged(s, QT_REAL_SET_STATE(s->inner, slot->obj));
        if (status <= QF_WARNING) QT_STATE_SET(s, slot);
        return status;
    }
}

static QfStatus free_state(void *instance, const char *call, void **FMUstate)
{
    QtSlot *slot;
    FRONT(call);
    if (FMUstate == NULL || *FMUstate == NULL) return QF_OK; /* FMI: ignored */
    if ((slot = own_state(s, call, *FMUstate)) == NULL) return QF_ERROR;
    free_inner_state(s, qt_end_state(slot));
    *FMUstate = NULL;
    return merged(s, QF_OK);
}

static QfStatus state_size(void *instance, const char *call, void *FMUstate, size_t *size)
{
    QtSlot *slot;
    FRONT(call);
    if ((slot = own_state(s, call, FMUstate)) == NULL) return QF_ERROR;
    if (need(s, call, size, "the size pointer") != QF_OK) return QF_ERROR;
    if (QT_REAL_STATE_SIZE == NULL) return absent(s, call);
    {
        QfStatus status = merged(s, QT_REAL_STATE_SIZE(s->inner, slot->obj, size));
        if (status <= QF_WARNING) *size += QT_STATE_EXTRA;
        return status;
    }
}

static QfStatus serialize_state(void *instance, const char *call, void *FMUstate,
                                QfByte serializedState[], size_t size)
{
    QtSlot *slot;
    size_t needed = 0;
    QfStatus status;
    char text[200];
    FRONT(call);
    if ((slot = own_state(s, call, FMUstate)) == NULL) return QF_ERROR;
    if (need(s, call, serializedState, "the byte array") != QF_OK) return QF_ERROR;
    if (QT_REAL_STATE_SIZE == NULL || QT_REAL_SERIALIZE == NULL) return not_provided(s, call);
    /* pythonfmu copies `size` bytes whatever the state's length: give it the length */
    status = merged(s, QT_REAL_STATE_SIZE(s->inner, slot->obj, &needed));
    if (status > QF_WARNING) return status;
    if (size < needed + QT_STATE_EXTRA) {
        snprintf(text, sizeof text, "%s: the byte array of %zu bytes is too small (%zu needed)",
                 call, size, needed + (size_t)QT_STATE_EXTRA);
        return refuse(s, text);
    }
    QT_STATE_WRITE(s, slot, serializedState);
    return merged(s, QT_REAL_SERIALIZE(s->inner, slot->obj, serializedState + QT_STATE_EXTRA,
                                       needed));
}

static QfStatus deserialize_state(void *instance, const char *call,
                                  const QfByte serializedState[], size_t size, void **FMUstate)
{
    QtSlot *reuse = NULL;
    void *inner = NULL;
    FRONT(call);
    if (need(s, call, FMUstate, "the " QT_FMUSTATE " pointer") != QF_OK) return QF_ERROR;
    if (*FMUstate != NULL && (reuse = own_state(s, call, *FMUstate)) == NULL) return QF_ERROR;
    if (size > 0 && need(s, call, serializedState, "the byte array") != QF_OK) return QF_ERROR;
    if (QT_REAL_DESERIALIZE == NULL) return not_provided(s, call);
    {
        /* the front's part first (as the slave decodes: never refused here; a state that
         * does not hold it is refused when set) */
        const size_t skip = QT_STATE_READ(s, serializedState, size);
        QfStatus status = keep_state(s, call, reuse, inner, FMUstate,
                                     merged(s, QT_REAL_DESERIALIZE(s->inner, serializedState
                                                                   + skip, size - skip,
                                                                   &inner)));
        QT_STATE_READ_END(s);
        return status;
    }
}

#endif
