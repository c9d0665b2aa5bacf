/* TargetEstimator's filter: controllers/estimator.py (predict, update, _evaluate, outputs,
 * advance), in the Python operation order: a constant-acceleration Kalman filter per axis.
 *
 * Internal state x, in TargetEstimator.get_state()'s layout: started, the filter's instant
 * t_f (s), per axis X = (p, v, a) (9), per axis P as (P00, P01, P02, P11, P12, P22) (18), the
 * validity and the sample instant of the last message seen. QT_C_AGE_EPS is the Python
 * module's AGE_EPS (written into model_vars.h by fmus/native/build.py). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_vars.h"
#include "qt_model.h"

enum { STARTED = 0, T_FILTER = 1, X = 2, P = 11, PREV_VALID = 29, PREV_TAKEN = 30, NSTATE = 31 };

/* Python's max(a, b) of two finite numbers: b only if it is larger. */
static double pymax(double a, double b) { return b > a ? b : a; }

/* predict(): X and P of one axis predicted by d >= 0 (s), in place. */
static void predict(double *x, double *Pm, double d, double q)
{
    const double p = x[0], v = x[1], a = x[2];
    const double h = 0.5 * d * d;
    x[0] = p + d * v + h * a;
    x[1] = v + d * a;
    x[2] = a;
    const double p00 = Pm[0], p01 = Pm[1], p02 = Pm[2], p11 = Pm[3], p12 = Pm[4], p22 = Pm[5];
    const double r00 = p00 + d * p01 + h * p02, r01 = p01 + d * p11 + h * p12,
                 r02 = p02 + d * p12 + h * p22;
    const double r11 = p11 + d * p12, r12 = p12 + d * p22;
    const double r22 = p22;
    const double d2 = d * d;
    const double d3 = d2 * d;
    Pm[0] = r00 + d * r01 + h * r02 + q * d3 * d2 / 20.0;
    Pm[1] = r01 + d * r02 + q * d2 * d2 / 8.0;
    Pm[2] = r02 + q * d3 / 6.0;
    Pm[3] = r11 + d * r12 + q * d3 / 3.0;
    Pm[4] = r12 + q * d2 / 2.0;
    Pm[5] = r22 + q * d;
}

/* update(): X and P of one axis after the position measurement z of variance r2, Joseph
 * form, in place. */
static void update(double *x, double *Pm, double z, double r2)
{
    const double full[3][3] = {{Pm[0], Pm[1], Pm[2]}, {Pm[1], Pm[3], Pm[4]},
                               {Pm[2], Pm[4], Pm[5]}};
    const double s = Pm[0] + r2;
    const double k[3] = {Pm[0] / s, Pm[1] / s, Pm[2] / s};
    const double e = z - x[0];
    double ap[3][3];
    int i, j;
    x[0] = x[0] + k[0] * e;
    x[1] = x[1] + k[1] * e;
    x[2] = x[2] + k[2] * e;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++) ap[i][j] = full[i][j] - k[i] * full[0][j];
#define N(i, j) (ap[i][j] - ap[i][0] * k[j] + k[i] * k[j] * r2)
    Pm[0] = N(0, 0);
    Pm[1] = N(0, 1);
    Pm[2] = N(0, 2);
    Pm[3] = N(1, 1);
    Pm[4] = N(1, 2);
    Pm[5] = N(2, 2);
#undef N
}

int QT_FN(prepare)(QtCtx *c)
{
    (void)c;
    return QT_OK;
}

/* reset(): not started, the prior (position 0, the prior velocity and acceleration). */
void QT_FN(reset)(QtCtx *c)
{
    const double *r = c->r;
    double *x = c->x;
    int i;
    memset(x, 0, NSTATE * sizeof *x);
    for (i = 0; i < 3; i++) {
        x[X + 3 * i + 1] = r[VR_v0_x + i];
        x[X + 3 * i + 2] = r[VR_a0_x + i];
        x[P + 6 * i + 0] = pow(r[VR_sigma0_pos], 2.0);
        x[P + 6 * i + 3] = pow(r[VR_sigma0_vel], 2.0);
        x[P + 6 * i + 5] = pow(r[VR_sigma0_acc], 2.0);
    }
}

/* _evaluate(): the filter (t_f, X, P, into f) at t after the message now at the inputs, if it
 * is new. */
static void evaluate(const QtCtx *c, double t, double *f)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    const double valid = u[3], age = u[4];
    int i;
    memcpy(f, c->x, NSTATE * sizeof *f);
    if (f[STARTED] == 0.0) f[T_FILTER] = t;
    if (valid >= 0.5
        && (f[PREV_VALID] < 0.5 || t - age > f[PREV_TAKEN] + QT_C_AGE_EPS)) {
        const double a = r[VR_predict_to_now] != 0.0 ? pymax(age, 0.0) : 0.0;
        const double d = pymax(t - a - f[T_FILTER], 0.0);
        const double r2 = pow(r[VR_sigma_meas], 2.0);
        for (i = 0; i < 3; i++) {
            predict(f + X + 3 * i, f + P + 6 * i, d, r[VR_jerk_psd]);
            update(f + X + 3 * i, f + P + 6 * i, u[i], r2);
        }
        f[T_FILTER] = t - a;
    }
}

/* outputs(): the estimate predicted to t (target_x ... target_az) and the variances. */
int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    double f[NSTATE];
    int i;
    evaluate(c, t, f);
    for (i = 0; i < 3; i++) {
        double xi[3], Pi[6];
        memcpy(xi, f + X + 3 * i, sizeof xi);
        memcpy(Pi, f + P + 6 * i, sizeof Pi);
        predict(xi, Pi, pymax(t - f[T_FILTER], 0.0), c->r[VR_jerk_psd]);
        y[i] = xi[0];
        y[3 + i] = xi[1];
        y[6 + i] = xi[2];
        y[9 + i] = Pi[0];
        y[12 + i] = Pi[3];
        y[15 + i] = Pi[5];
    }
    return QT_OK;
}

/* advance(): process the message held at t if it is new; remember it. */
int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double *u = c->r + QT_INPUT_FIRST;
    double f[NSTATE];
    (void)h;
    evaluate(c, t, f);
    memcpy(c->x, f, NSTATE * sizeof *f);
    c->x[STARTED] = 1.0;
    c->x[PREV_VALID] = u[3];
    c->x[PREV_TAKEN] = t - u[4];
    return QT_OK;
}

const char *QT_FN(check)(const QtCtx *c)
{
    return (c->x[STARTED] == 0.0 || c->x[STARTED] == 1.0) ? NULL : "started is neither 0 nor 1";
}

QT_DEFINE_INFO;
