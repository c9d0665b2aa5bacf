/* STSMAttitudeController's law: controllers/stsm.py (outputs, advance, filter_coefficients),
 * in the Python operation order. Internal state x: started, filtered Θd (3), Θ̇d (3), the
 * super-twisting integral v (3), the raw reference (3) and s (3) of the last outputs. */
#include <math.h>
#include <stdio.h>

#include "model_vars.h"
#include "qt_model.h" /* before stsm_law.h: its floating-point pragma */

#if QT_NINPUTS != 9 || QT_NOUTPUTS != 3
#error "the contract changed: port controllers/stsm.py again"
#endif

enum { STARTED = 0, REF = 1, REF_DOT = 4, V = 7, RAW = 10, S = 13 };

/* stsm_law() and stsm_step() on double; the batched runner's lanes (QT_LANES) at the end */
#include "stsm_law.h"

int QT_FN(prepare)(QtCtx *c)
{
    (void)c;
    return QT_OK;
}

void QT_FN(reset)(QtCtx *c)
{
    int j;
    for (j = 0; j < 16; j++) c->x[j] = 0.0;
}

/* The filter starts at the first reference it sees (u: the inputs, the raw reference at 6). */
static void start_filter(double *x, const double *u)
{
    if (x[STARTED] == 0.0) {
        x[REF] = u[6];
        x[REF + 1] = u[7];
        x[REF + 2] = u[8];
        x[REF_DOT] = x[REF_DOT + 1] = x[REF_DOT + 2] = 0.0;
        x[STARTED] = 1.0;
    }
}

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    double *x = c->x;
    double s[3];
    (void)t;
    start_filter(x, u);
    stsm_law(u, x + REF, x + REF_DOT, x + V, r[VR_lam], r[VR_k1], r[VR_k3], r[VR_k4],
             r[VR_filter_wn], r[VR_filter_zeta], r[VR_Ixx], r[VR_Iyy], r[VR_Izz], QT_CTX_MEMO(c),
             s, y);
    x[RAW] = u[6];
    x[RAW + 1] = u[7];
    x[RAW + 2] = u[8];
    x[S] = s[0];
    x[S + 1] = s[1];
    x[S + 2] = s[2];
    return QT_OK;
}

int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double *r = c->r;
    double *x = c->x;
    (void)t;
    stsm_step(x + REF, x + REF_DOT, x + V, x + RAW, x + S, r[VR_filter_wn], r[VR_filter_zeta],
              r[VR_k2], h);
    return QT_OK;
}

const char *QT_FN(check)(const QtCtx *c)
{
    return (c->x[STARTED] == 0.0 || c->x[STARTED] == 1.0) ? NULL : "started is neither 0 nor 1";
}

#ifdef QT_LANES
/* The batched runner's lanes (orchestration/cosim/batch.c, built with -DQT_LANES=W): outputs()
 * and advance() of up to W worlds at once, each in a lane of a GCC vector, through the same
 * template (stsm_law.h) as the scalar functions: each world's outputs and state are bit for
 * bit the ones it gets alone. Neither fails nor warns, so there is no lane to redo. */
#include "qt_lanes.h"

#define QT_R qt_vd
#define QT_RN(name) name##_lanes
#define QT_INLINE QT_LANE_INLINE
#define QT_COSSIN QT_LANE_COSSIN
#define QT_SGN(x) qt_vsgn(x)
#define QT_SQRT_ABS(x) qt_vsqrt_abs(x)
#define QT_SPLAT QT_LANE_SPLAT
#include "lagrange.h"
#include "stsm_law.h"
#undef QT_R
#undef QT_RN
#undef QT_INLINE
#undef QT_COSSIN
#undef QT_SGN
#undef QT_SQRT_ABS
#undef QT_SPLAT

/* outputs() of n (1..QT_LANES) worlds into y[0..n): each y[i] (3 torques) and world c[i]'s
 * state as outputs() makes them; always QT_OK. Lanes past n repeat world 0 (dropped). */
__attribute__((target_clones("avx2", "default"))) void QT_FN(outputs_lanes)(
    QtCtx *const *c, int n, double *const *y)
{
    qt_vd u[QT_NINPUTS], f[3], g[3], v[3], s[3], out[3];
    qt_vd lam, k1, k3, k4, wn, zeta, Ixx, Iyy, Izz;
    int j, l;
    for (l = 0; l < QT_LANES; l++) {
        QtCtx *w = c[l < n ? l : 0];
        const double *r = w->r;
        double *x = w->x;
        if (l < n) start_filter(x, r + QT_INPUT_FIRST);
        for (j = 0; j < QT_NINPUTS; j++) u[j][l] = r[QT_INPUT_FIRST + j];
        for (j = 0; j < 3; j++) {
            f[j][l] = x[REF + j];
            g[j][l] = x[REF_DOT + j];
            v[j][l] = x[V + j];
        }
        lam[l] = r[VR_lam];
        k1[l] = r[VR_k1];
        k3[l] = r[VR_k3];
        k4[l] = r[VR_k4];
        wn[l] = r[VR_filter_wn];
        zeta[l] = r[VR_filter_zeta];
        Ixx[l] = r[VR_Ixx];
        Iyy[l] = r[VR_Iyy];
        Izz[l] = r[VR_Izz];
    }
    stsm_law_lanes(u, f, g, v, lam, k1, k3, k4, wn, zeta, Ixx, Iyy, Izz, c[0]->memo, s, out);
    for (l = 0; l < n; l++) {
        double *x = c[l]->x;
        for (j = 0; j < 3; j++) {
            x[RAW + j] = u[6 + j][l];
            x[S + j] = s[j][l];
            y[l][j] = out[j][l];
        }
    }
}

/* advance() of n (1..QT_LANES) worlds over [t, t+h]: rc[i] is world c[i]'s result (QT_OK, as
 * advance()'s), its state changed as advance() changes it. */
__attribute__((target_clones("avx2", "default"))) void QT_FN(advance_lanes)(
    QtCtx *const *c, int n, double h, int *rc)
{
    qt_vd f[3], g[3], v[3], raw[3], s[3], wn, zeta, k2;
    int j, l;
    for (l = 0; l < QT_LANES; l++) {
        const QtCtx *w = c[l < n ? l : 0];
        const double *r = w->r, *x = w->x;
        for (j = 0; j < 3; j++) {
            f[j][l] = x[REF + j];
            g[j][l] = x[REF_DOT + j];
            v[j][l] = x[V + j];
            raw[j][l] = x[RAW + j];
            s[j][l] = x[S + j];
        }
        wn[l] = r[VR_filter_wn];
        zeta[l] = r[VR_filter_zeta];
        k2[l] = r[VR_k2];
    }
    stsm_step_lanes(f, g, v, raw, s, wn, zeta, k2, h);
    for (l = 0; l < n; l++) {
        double *x = c[l]->x;
        for (j = 0; j < 3; j++) {
            x[REF + j] = f[j][l];
            x[REF_DOT + j] = g[j][l];
            x[V + j] = v[j][l];
        }
        rc[l] = QT_OK;
    }
}
#endif

QT_DEFINE_INFO;
