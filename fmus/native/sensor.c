/* TargetSensor's model: plant/sensor.py (splitmix64, uniform, gaussian, draw_sample,
 * TargetSensor._evaluate/outputs/advance), in the Python operation order, the noise stream
 * included: the same seed gives the same samples, bit for bit.
 *
 * Internal state x, in TargetSensor.get_state()'s layout: next_k, the generator's 64-bit
 * state as its high and low 32 bits, the held sample (taken at s, x, y, z, valid), the number
 * n of samples in flight, then n samples of 5 values, oldest first; the rest is 0. The queue
 * holds at most latency_s·rate_hz + 2 samples, so x is sized for QT_C_MAX_IN_FLIGHT of them.
 * QT_C_TIME_EPS, QT_C_MAX_IN_FLIGHT and QT_C_STATE_HEAD are the Python module's constants,
 * written into model_vars.h by fmus/native/build.py. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "model_vars.h"
#include "qt_model.h"

#ifndef M_PI
#define M_PI 3.141592653589793 /* Python's math.pi (M_PI is not ISO C) */
#endif

enum { NEXT_K = 0, RNG_HI = 1, RNG_LO = 2, HELD = 3, COUNT = QT_C_STATE_HEAD - 1,
       QUEUE = QT_C_STATE_HEAD };

/* splitmix64(): one draw, the state advanced. */
static uint64_t splitmix64(uint64_t *state)
{
    uint64_t z;
    *state += 0x9E3779B97F4A7C15ull;
    z = *state;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* uniform(): u in the open interval (0, 1). */
static double uniform(uint64_t *state)
{
    return ((double)(splitmix64(state) >> 11) + 0.5) * 0x1p-53;
}

/* gaussian(): n ~ N(0, 1), Box-Muller's cosine branch (two uniforms per draw). */
static double gaussian(uint64_t *state)
{
    const double u1 = uniform(state), u2 = uniform(state);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * M_PI * u2);
}

static double in_flight(const double *r) { return r[VR_latency_s] * r[VR_rate_hz]; }

static int capacity(const double *r) { return (int)in_flight(r) + 2; }

/* TargetSensor.__init__'s rule on the queue's size. */
int QT_FN(prepare)(QtCtx *c)
{
    const double *r = c->r;
    if (in_flight(r) > QT_C_MAX_IN_FLIGHT) {
        char lat[40], rate[40];
        qt_repr(r[VR_latency_s], lat, sizeof lat);
        qt_repr(r[VR_rate_hz], rate, sizeof rate);
        snprintf(c->why, c->nwhy, "parameter latency_s=%s with rate_hz=%s puts %g samples in "
                 "flight; at most %d are allowed", lat, rate, in_flight(r), QT_C_MAX_IN_FLIGHT);
        return QT_PARAMETER;
    }
    return QT_OK;
}

void QT_FN(reset)(QtCtx *c)
{
    memset(c->x, 0, QT_NX * sizeof *c->x); /* a larger queue of other parameters included */
    c->x[RNG_HI] = 0.0; /* the seed is below 2^31 */
    c->x[RNG_LO] = c->r[VR_seed];
}

static uint64_t rng_of(const double *x)
{
    return ((uint64_t)x[RNG_HI] << 32) | (uint64_t)x[RNG_LO];
}

/* The sample due at t, if any: (the generator advanced, the sample appended at `slot`,
 * next_k moved on); 1 if one was drawn. draw_sample(): the dropout draw first, always. */
static int draw_due(const double *r, const double *u, double t, double *next_k, uint64_t *rng,
                    double *slot)
{
    int i;
    if (!(t >= *next_k / r[VR_rate_hz] - QT_C_TIME_EPS)) return 0;
    const double v = uniform(rng);
    slot[0] = t;
    for (i = 0; i < 3; i++) {
        const double n = gaussian(rng);
        slot[1 + i] = u[i] + r[VR_sigma_m] * n;
    }
    slot[4] = v >= r[VR_dropout] ? 1.0 : 0.0;
    const double k = floor((t + QT_C_TIME_EPS) * r[VR_rate_hz]) + 1.0;
    *next_k = k > *next_k + 1.0 ? k : *next_k + 1.0; /* max(next_k + 1, k) */
    return 1;
}

/* What a released sample e does to the held one. */
static void release(double *held, const double *e)
{
    if (e[4] != 0.0) {
        int j;
        for (j = 0; j < 5; j++) held[j] = e[j];
    } else {
        held[0] = e[0];
        held[4] = 0.0;
    }
}

static int arrived(const double *r, const double *e, double t)
{
    return e[0] + r[VR_latency_s] <= t + QT_C_TIME_EPS;
}

/* outputs(): meas_x meas_y meas_z meas_valid meas_age at t; the state is not changed. */
int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST, *x = c->x;
    const int n = (int)x[COUNT];
    double held[5], next_k = x[NEXT_K], due[5];
    uint64_t rng = rng_of(x);
    int j;
    for (j = 0; j < 5; j++) held[j] = x[HELD + j];
    const int drawn = draw_due(r, u, t, &next_k, &rng, due);
    for (j = 0; j < n; j++)
        if (arrived(r, x + QUEUE + 5 * j, t)) release(held, x + QUEUE + 5 * j);
    if (drawn && arrived(r, due, t)) release(held, due);
    y[0] = held[1];
    y[1] = held[2];
    y[2] = held[3];
    y[3] = held[4];
    y[4] = t - held[0];
    return QT_OK;
}

/* advance(): take the sample due at t, release what has arrived (the rest stays queued, in
 * order); the state is unchanged if the queue would overflow. */
int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    double *x = c->x, due[5], next_k = x[NEXT_K];
    const int n = (int)x[COUNT], cap = capacity(r);
    int j, kept = 0;
    uint64_t rng = rng_of(x);
    (void)h;
    const int drawn = draw_due(r, u, t, &next_k, &rng, due);
    for (j = 0; j < n; j++) kept += !arrived(r, x + QUEUE + 5 * j, t);
    kept += drawn && !arrived(r, due, t);
    if (kept > cap) { /* cannot happen: one sample per step at most */
        snprintf(c->why, c->nwhy, "%d samples in flight > %d", kept, cap);
        return QT_FAIL;
    }
    kept = 0;
    for (j = 0; j < n; j++) {
        double *e = x + QUEUE + 5 * j;
        if (arrived(r, e, t)) {
            release(x + HELD, e);
        } else {
            if (kept != j) memmove(x + QUEUE + 5 * kept, e, 5 * sizeof *e);
            kept++;
        }
    }
    if (drawn) {
        if (arrived(r, due, t)) release(x + HELD, due);
        else memcpy(x + QUEUE + 5 * kept++, due, sizeof due);
    }
    for (j = QUEUE + 5 * kept; j < QUEUE + 5 * (n + 1) && j < QT_NX; j++) x[j] = 0.0;
    x[COUNT] = kept;
    x[NEXT_K] = next_k;
    x[RNG_HI] = (double)(rng >> 32);
    x[RNG_LO] = (double)(rng & 0xFFFFFFFFull);
    return QT_OK;
}

static int whole(double v, double lo, double hi) { return v == floor(v) && v >= lo && v <= hi; }

const char *QT_FN(check)(const QtCtx *c)
{
    const double *x = c->x;
    const int cap = capacity(c->r);
    int j;
    if (!whole(x[NEXT_K], 0.0, 9007199254740992.0)) return "next_k is not a sample index";
    if (!whole(x[RNG_HI], 0.0, 4294967295.0) || !whole(x[RNG_LO], 0.0, 4294967295.0))
        return "the generator state is not two 32-bit halves";
    if (x[HELD + 4] != 0.0 && x[HELD + 4] != 1.0) return "the held sample's validity is not 0 or 1";
    if (!whole(x[COUNT], 0.0, cap)) return "the number of samples in flight is out of range";
    for (j = 0; j < (int)x[COUNT]; j++)
        if (x[QUEUE + 5 * j + 4] != 0.0 && x[QUEUE + 5 * j + 4] != 1.0)
            return "a queued sample's validity is not 0 or 1";
    for (j = QUEUE + 5 * (int)x[COUNT]; j < QT_NX; j++)
        if (x[j] != 0.0) return "a free queue slot is not 0";
    return NULL;
}

QT_DEFINE_INFO;
