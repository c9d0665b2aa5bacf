/* The batched runner's lanes (orchestration/cosim/batch.c, built with -DQT_LANES=W): W worlds
 * of one block stepped in the lanes of a GCC vector of W doubles, through the same template
 * as the scalar code (plant_rk4.h, lagrange.h, stsm_law.h), so each lane is bit for bit the
 * scalar result: IEEE +, -, *, / and sqrt round a lane exactly as a scalar register, nothing
 * contracts (qt_model.h, -ffp-contract=off). What a template needs beyond arithmetic is here,
 * lane by lane where a vector version would round otherwise: cos and sin are libm's scalar
 * functions (as Python's math); sgn is made of IEEE compares and bit selects of constants,
 * the same value as the scalar sgn in every lane. Included by the model files' QT_LANES
 * parts only: the twins never see it. */
#ifndef QT_LANES_H
#define QT_LANES_H
#include <math.h>
#include <stdint.h>

typedef double qt_vd __attribute__((vector_size(8 * QT_LANES)));
typedef int64_t qt_vi __attribute__((vector_size(8 * QT_LANES)));

/* the lanes' templates are inlined into their caller (compiled for AVX2 where the CPU has it) */
#define QT_LANE_INLINE inline __attribute__((always_inline))

/* c = cos(x), s = sin(x) lane by lane, libm's scalar functions (a vector libm rounds
 * otherwise), through memo m (qt_model.h's qt_cossin; NULL: none). */
static QT_LANE_INLINE void qt_vcossin(QtMemo *m, const qt_vd *x, qt_vd *c, qt_vd *s)
{
    int l;
    for (l = 0; l < QT_LANES; l++) {
        double cl, sl;
        qt_cossin(m, (*x)[l], &cl, &sl);
        (*c)[l] = cl;
        (*s)[l] = sl;
    }
}

/* QT_COSSIN(m, x, c, s) of a template on qt_vd: declares c and s */
#define QT_LANE_COSSIN(m, x, c, s)                                                            \
    qt_vd c, s;                                                                               \
    qt_vcossin((m), &(x), &c, &s)

/* k in every lane (0.0 + k is k, exactly: the scalar constant's value) */
#define QT_LANE_SPLAT(k) ((qt_vd){0} + (k))

/* sgn(x) of every lane, as the scalar x > 0 ? 1 : (x < 0 ? -1 : 0): +1.0, -1.0, or +0.0
 * (zero and NaN), selected by the compares' all-ones masks, without a branch. */
static QT_LANE_INLINE qt_vd qt_vsgn(qt_vd x)
{
    const qt_vd zero = {0};
    const qt_vi pos = x > zero, neg = x < zero;
    return (qt_vd)((pos & (qt_vi)QT_LANE_SPLAT(1.0)) | (neg & (qt_vi)QT_LANE_SPLAT(-1.0)));
}

/* sqrt(fabs(x)) lane by lane (sqrt is correctly rounded: the scalar instruction's value) */
static QT_LANE_INLINE qt_vd qt_vsqrt_abs(qt_vd x)
{
    qt_vd out;
    int l;
    for (l = 0; l < QT_LANES; l++) out[l] = sqrt(fabs(x[l]));
    return out;
}

#endif
