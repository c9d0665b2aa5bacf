/* STSMAttitudeController's law: controllers/stsm.py (outputs, advance, filter_coefficients),
 * in the Python operation order. Internal state x: started, filtered Θd (3), Θ̇d (3), the
 * super-twisting integral v (3), the raw reference (3) and s (3) of the last outputs. */
#include <math.h>
#include <stdio.h>

#include "model_vars.h"
#include "qt_model.h"
#include "lagrange.h" /* after qt_model.h: its floating-point pragma */

enum { STARTED = 0, REF = 1, REF_DOT = 4, V = 7, RAW = 10, S = 13 };

static double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

/* reaching_term(): −k1|s|^½sgn(s) + v − k3·sgn(s) − k4·s */
static double reaching(double s, double v, double k1, double k3, double k4)
{
    const double sg = sgn(s);
    return -k1 * sqrt(fabs(s)) * sg + v - k3 * sg - k4 * s;
}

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

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    double *x = c->x;
    const double phi = u[0], theta = u[1], psi = u[2], dp = u[3], dt_ = u[4], dy = u[5];
    const double rp = u[6], rt = u[7], ry = u[8];
    const double lam = r[VR_lam], k1 = r[VR_k1], k3 = r[VR_k3], k4 = r[VR_k4];
    const double wn = r[VR_filter_wn], zeta = r[VR_filter_zeta];
    const double w2 = wn * wn, d = 2.0 * zeta * wn;
    const double Ixx = r[VR_Ixx], Iyy = r[VR_Iyy], Izz = r[VR_Izz];
    (void)t;
    if (x[STARTED] == 0.0) { /* the filter starts at the first reference it sees */
        x[REF] = rp;
        x[REF + 1] = rt;
        x[REF + 2] = ry;
        x[REF_DOT] = x[REF_DOT + 1] = x[REF_DOT + 2] = 0.0;
        x[STARTED] = 1.0;
    }
    const double f1 = x[REF], f2 = x[REF + 1], f3 = x[REF + 2];
    const double g1 = x[REF_DOT], g2 = x[REF_DOT + 1], g3 = x[REF_DOT + 2];
    const double v1 = x[V], v2 = x[V + 1], v3 = x[V + 2];
    const double e2a = dp - g1, e2b = dt_ - g2, e2c = dy - g3;
    const double sa = lam * (phi - f1) + e2a;
    const double sb = lam * (theta - f2) + e2b;
    const double sc = lam * (psi - f3) + e2c;
    const double wa = w2 * (rp - f1) - d * g1 - lam * e2a + reaching(sa, v1, k1, k3, k4);
    const double wb = w2 * (rt - f2) - d * g2 - lam * e2b + reaching(sb, v2, k1, k3, k4);
    const double wc = w2 * (ry - f3) - d * g3 - lam * e2c + reaching(sc, v3, k1, k3, k4);
    const QtLagrange L = qt_lagrange(cos(phi), sin(phi), cos(theta), sin(theta), dp, dt_, dy,
                                     Ixx, Iyy, Izz);
    x[RAW] = rp;
    x[RAW + 1] = rt;
    x[RAW + 2] = ry;
    x[S] = sa;
    x[S + 1] = sb;
    x[S + 2] = sc;
    y[0] = L.h1 + Ixx * wa + L.j13 * wc;
    y[1] = L.h2 + L.j22 * wb + L.j23 * wc;
    y[2] = L.h3 + L.j13 * wa + L.j23 * wb + L.j33 * wc;
    return QT_OK;
}

/* filter_coefficients(): one RK4 step of f'' = wn²(r − f) − 2ζwn·f' applied to the unit
 * vectors: x⁺ = Φ·x + Γ·r as (p11, p12, p21, p22, g1, g2). */
static void rk4(double x, double xd, double rr, double w2, double d, double dt, double *xo,
                double *xdo)
{
    const double a1 = xd, b1 = w2 * (rr - x) - d * xd;
    const double xa = x + 0.5 * dt * a1, xda = xd + 0.5 * dt * b1;
    const double a2 = xda, b2 = w2 * (rr - xa) - d * xda;
    const double xb = x + 0.5 * dt * a2, xdb = xd + 0.5 * dt * b2;
    const double a3 = xdb, b3 = w2 * (rr - xb) - d * xdb;
    const double xc = x + dt * a3, xdc = xd + dt * b3;
    const double a4 = xdc, b4 = w2 * (rr - xc) - d * xdc;
    *xo = x + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    *xdo = xd + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
}

int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double *r = c->r;
    double *x = c->x;
    const double wn = r[VR_filter_wn], zeta = r[VR_filter_zeta];
    const double w2 = wn * wn, d = 2.0 * zeta * wn;
    double p11, p12, p21, p22, g1, g2;
    int j;
    (void)t;
    rk4(1.0, 0.0, 0.0, w2, d, h, &p11, &p21);
    rk4(0.0, 1.0, 0.0, w2, d, h, &p12, &p22);
    rk4(0.0, 0.0, 1.0, w2, d, h, &g1, &g2);
    const double k2dt = r[VR_k2] * h;
    for (j = 0; j < 3; j++) {
        const double f = x[REF + j], dd = x[REF_DOT + j], raw = x[RAW + j];
        x[REF + j] = p11 * f + p12 * dd + g1 * raw;
        x[REF_DOT + j] = p21 * f + p22 * dd + g2 * raw;
        x[V + j] = x[V + j] - k2dt * sgn(x[S + j]);
    }
    return QT_OK;
}

const char *QT_FN(check)(const QtCtx *c)
{
    return (c->x[STARTED] == 0.0 || c->x[STARTED] == 1.0) ? NULL : "started is neither 0 nor 1";
}

QT_DEFINE_INFO;
