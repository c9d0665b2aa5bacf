/* The interface between the shared FMI 2.0 glue (fmi2_glue.c) and one block's model file.
 *
 * A model file holds only the physics or the law of its block. It sees the block's values by
 * value reference (r: parameters, calculated parameters, inputs and outputs; Integer parameters
 * are stored as doubles, as in fmus/runtime.py) and its own internal state x, and implements
 * five functions named <prefix>_<what> (QT_FN). The glue does everything FMI: call sequence,
 * checks of parameters and inputs, logging, FMU state.
 *
 * The generated header model_vars.h (fmus/native/build.py, from the block's Block) defines
 * the value references (VR_<name>), QT_PREFIX and the tables the glue reads.
 */
#ifndef QT_MODEL_H
#define QT_MODEL_H

/* No fused multiply-add: every product and sum rounds as in Python (fmus/native/build.py also
 * passes -ffp-contract=off; this keeps it for builds from sources/ with other flags, e.g.
 * `fmpy compile`, whose cmake uses -std=gnu99, where gcc contracts on targets with FMA). */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#endif

#include <math.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* Python's repr() of a float (shortest round-trip digits, "nan", "inf", "1.0"), so that the
 * messages read as the Python blocks' do. */
static inline void qt_repr(double v, char *buf, size_t n)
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

/* ||(x, y, z)||: controllers/common.py's distance(), step for step (bit for bit): the plain
 * sqrt(x*x + y*y + z*z) where that sum is finite, else the components scaled by the largest
 * first, so that a representable distance is never inf. */
static inline double qt_distance(double x, double y, double z)
{
    const double s = x * x + y * y + z * z;
    if (isfinite(s)) return sqrt(s);
    const double big = fmax(fabs(x), fmax(fabs(y), fabs(z)));
    if (!isfinite(big)) return sqrt(s);
    const double a = x / big, b = y / big, c = z / big;
    return big * sqrt(a * a + b * b + c * c);
}

/* The internal state x holds QT_MAXNX doubles, or QT_NX if a model needs more (QT_NX comes
 * from fmus/native/build.py's table TWINS). */
#define QT_MAXNX 32

/* Results of a model function. QT_DIVERGED: the state would leave the model's domain (the
 * Python models' DivergenceError; a step is then discarded). QT_FAIL: any other failure (the
 * Python ValueError/ArithmeticError). QT_PARAMETER (prepare): the parameter values break a
 * rule of the model's own (its ParameterError). QT_NOTE (a controller's advance): the step was
 * made, with a warning (the Python advance() returned a note). The reason is written to why. */
enum { QT_OK = 0, QT_DIVERGED = 1, QT_FAIL = 2, QT_PARAMETER = 3, QT_NOTE = 4 };

typedef struct QtMemo QtMemo; /* the batched runner's memo of cos and sin (below) */

typedef struct {
    double *r;    /* values by value reference */
    double *x;    /* the model's internal state (QT_MAXNX doubles, or QT_NX if more) */
    char *why;    /* the reason of a failure, nwhy bytes */
    size_t nwhy;
#ifdef QT_LANES
    QtMemo *memo; /* the batched runner's build only: its thread's memo, or NULL */
#endif
} QtCtx;

#ifdef QT_LANES
#include <stdint.h>
/* The batched runner's memo of libm's cos and sin (orchestration/cosim/batch.c, built with
 * -DQT_LANES): the values of the last arguments seen, keyed by the argument's bits (not by
 * ==: -0.0 == +0.0, but sin(-0.0) is -0.0), so a value found is bit for bit the one libm
 * gives that argument. It pays where one argument comes back: a controller's cos/sin of the
 * plant's attitude at t are the plant's RK4 stage 1's; a source's argument (a function of t)
 * is the same in every world of a lane group, which step in lockstep; a parameter's (APF&PC's
 * ψd) in every step. One memo per thread (its worlds only), direct-mapped: a slot's argument
 * is replaced by the next one hashed to it. Measured: docs/native.md "The batched runner". */
#define QT_MEMO_BITS 8
typedef struct {
    uint64_t key; /* the argument's bits */
    double c, s;  /* libm's cos and sin of it */
} QtMemoSlot;
struct QtMemo {
    QtMemoSlot slot[1 << QT_MEMO_BITS];
};

/* qt_memo_init(): every slot holds +0.0 and libm's cos and sin of it, so that no slot is empty. */
static inline void qt_memo_init(QtMemo *m)
{
    const double zero = 0.0, c = cos(zero), s = sin(zero);
    size_t k;
    for (k = 0; k < sizeof m->slot / sizeof m->slot[0]; k++) {
        m->slot[k].key = 0;
        m->slot[k].c = c;
        m->slot[k].s = s;
    }
}

/* *c = cos(x), *s = sin(x), libm's, from memo m where it holds x, else computed (and kept);
 * without a memo (m NULL) computed. */
static inline void qt_cossin(QtMemo *m, double x, double *c, double *s)
{
    uint64_t bits;
    QtMemoSlot *e;
    /* libm's sincos, named: gcc makes the twins' cos(x), sin(x) one call of it, but not always
     * where the results go to memory (the same values: tests/fmus/test_batch_memo.py) */
    if (!m) {
        __builtin_sincos(x, s, c);
        return;
    }
    memcpy(&bits, &x, sizeof bits);
    /* Fibonacci hashing: every bit of the argument moves the slot */
    e = &m->slot[(bits * 0x9e3779b97f4a7c15ULL) >> (64 - QT_MEMO_BITS)];
    if (e->key != bits) {
        e->key = bits;
        __builtin_sincos(x, &e->s, &e->c);
    }
    *c = e->c;
    *s = e->s;
}
#define QT_CTX_MEMO(c) ((c)->memo)
#else
/* *c = cos(x), *s = sin(x), libm's (a twin has no memo: m is NULL). */
static inline void qt_cossin(QtMemo *m, double x, double *c, double *s)
{
    (void)m;
    *c = cos(x);
    *s = sin(x);
}
#define QT_CTX_MEMO(c) ((QtMemo *)0)
#endif

/* Which static information a model exposes to a program that links it without the glue
 * (fmus/native/floor.c): the generated tables. */
typedef struct {
    const char *block;
    int kind; /* QT_PLANT, QT_SOURCE, QT_CONTROLLER */
    int nvr, input_first, ninputs, output_first, noutputs;
    const char *const *name;
    const double *start;
} QtInfo;

enum { QT_PLANT, QT_SOURCE, QT_CONTROLLER };

#define QT_CAT2(a, b) a##_##b
#define QT_CAT(a, b) QT_CAT2(a, b)
#define QT_FN(what) QT_CAT(QT_PREFIX, what)

/* Calculated parameters from the parameters (APF&PC's b); QT_FAIL if they give no model,
 * QT_PARAMETER if they break a rule of the model's own. */
int QT_FN(prepare)(QtCtx *c);
/* The internal state from the parameters (what the Python model's reset() does). */
void QT_FN(reset)(QtCtx *c);
/* The outputs at time t into y (QT_NOUTPUTS). A controller reads its inputs (checked finite by
 * the glue) and may update its state as the Python outputs() does. */
int QT_FN(outputs)(QtCtx *c, double t, double *y);
/* Advance over [t, t+h] with the inputs held: the plant's RK4 step (state unchanged on
 * QT_DIVERGED), a controller's advance(h) (QT_NOTE: made, with a warning); nothing for a
 * source. */
int QT_FN(advance)(QtCtx *c, double t, double h);
/* NULL if x is a state the model could be in, else why not (for deserialized states). */
const char *QT_FN(check)(const QtCtx *c);
extern const QtInfo QT_FN(info);
#ifdef QT_HAS_ME
/* Model Exchange (the plant): the time derivative dx of the continuous state x (its first
 * QT_NCONT values); QT_FAIL with the reason in why if the parameters offer no Model Exchange. */
int QT_FN(derivatives)(QtCtx *c, const double *x, double *dx);
#endif

/* A block whose outputs are a function of time alone (a source) has nothing to prepare,
 * reset, advance or check: its model file says QT_DEFINE_STATELESS once (the C side of
 * contract.protocol.Stateless) and defines only its outputs. */
#define QT_DEFINE_STATELESS                                                                  \
    int QT_FN(prepare)(QtCtx *c) { (void)c; return QT_OK; }                                   \
    void QT_FN(reset)(QtCtx *c) { (void)c; }                                                   \
    int QT_FN(advance)(QtCtx *c, double t, double h) { (void)c; (void)t; (void)h; return QT_OK; } \
    const char *QT_FN(check)(const QtCtx *c) { (void)c; return NULL; }

/* A model file ends with QT_DEFINE_INFO; the tables come from model_vars.h. */
#define QT_DEFINE_INFO                                                                       \
    const QtInfo QT_FN(info) = {QT_BLOCK_NAME,   QT_BLOCK_KIND, QT_NVR,      QT_INPUT_FIRST, \
                                QT_NINPUTS,      QT_OUTPUT_FIRST, QT_NOUTPUTS, QT_NAME,      \
                                QT_START}

#endif
