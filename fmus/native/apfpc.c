/* APFPCPositionController's law: controllers/apfpc.py (position_law, thrust_and_attitude,
 * _startup, advance), in the Python operation order. Internal state x: d̂1 (3, N), e_v of the
 * last outputs (3, m/s), started. Before the start, where the law is undefined (ρ = 0) or not
 * finite: hover, and the step's warning QT_C_STARTUP_NOTE (the Python module's words). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_vars.h"
#include "qt_model.h"

/* apf_b(): the repulsion magnitude b (m/s), a calculated parameter. */
int QT_FN(prepare)(QtCtx *c)
{
    double *r = c->r;
    const double e = exp((r[VR_rho_d] - r[VR_rho_min]) / r[VR_c]);
    if (isinf(e)) { /* Python's math.exp raises OverflowError */
        snprintf(c->why, c->nwhy, "OverflowError: math range error");
        return QT_FAIL;
    }
    r[VR_b] = r[VR_k] * e;
    return QT_OK;
}

enum { D_HAT = 0, EV = 3, STARTED = 6, LIMITED = 7 }; /* EV, LIMITED: of the last law() */

void QT_FN(reset)(QtCtx *c)
{
    int j;
    for (j = 0; j < 8; j++) c->x[j] = 0.0;
}

/* apf_gradient(): J'(ρ), m/s. */
static double gradient(double rho, double a, double k, double b, double c, double rho_min,
                       double rho_max)
{
    const double rs = rho < rho_min ? rho_min : (rho > rho_max ? rho_max : rho);
    return a * (k - b * exp(-(rs - rho_min) / c));
}

/* apf_curvature(): J''(ρ) inside (ρmin, ρmax), 0 outside, 1/s. */
static double curvature(double rho, double a, double b, double c, double rho_min,
                        double rho_max)
{
    if (rho <= rho_min || rho >= rho_max) return 0.0;
    return a * b / c * exp(-(rho - rho_min) / c);
}

/* limit_demand(): the thrust vector (Ux, Uy, w) into the cone and under U1_max; 1 if limited. */
static int limit_demand(double *Ux, double *Uy, double *w, double m, double tan_tilt,
                        double U1_max)
{
    int limited = 0;
    if (tan_tilt > 0.0) {
        if (*w < 0.0) {
            *w = 0.0;
            limited = 1;
        }
        const double h = sqrt(*Ux * *Ux + *Uy * *Uy);
        const double h_max = *w * tan_tilt;
        if (h > h_max) {
            const double s = h_max / h;
            *Ux = *Ux * s;
            *Uy = *Uy * s;
            limited = 1;
        }
    }
    if (U1_max > 0.0) {
        const double U1 = m * sqrt(*Ux * *Ux + *Uy * *Uy + *w * *w);
        if (U1 > U1_max) {
            const double s = U1_max / U1;
            *Ux = *Ux * s;
            *Uy = *Uy * s;
            *w = *w * s;
            limited = 1;
        }
    }
    return limited;
}

/* position_law(), limit_demand() and thrust_and_attitude() (_law_outputs): y, and e_v and
 * whether the demand was limited into the state. */
static int law(QtCtx *c, double *y)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    const double m = r[VR_m], g = r[VR_g], a = r[VR_a], k = r[VR_k], b = r[VR_b], cc = r[VR_c];
    const double rho_min = r[VR_rho_min], rho_max = r[VR_rho_max];
    const double gain = r[VR_alpha] + r[VR_beta], psi_d = r[VR_psi_ref];
    const double px = u[0] - u[6], py = u[1] - u[7], pz = u[2] - u[8];
    const double wx = u[3] - u[9], wy = u[4] - u[10], wz = u[5] - u[11];
    const double tax = u[12], tay = u[13], taz = u[14];
    double *d_hat = c->x + D_HAT, *ev = c->x + EV;
    /* position_law() */
    const double rho = qt_distance(px, py, pz);
    if (!(rho > 1e-9)) {
        char v[40];
        qt_repr(rho, v, sizeof v);
        snprintf(c->why, c->nwhy, "rho=%s: the quadrotor is at the target, n is undefined", v);
        return QT_DIVERGED;
    }
    const double nx = px / rho, ny = py / rho, nz = pz / rho;
    const double j1 = gradient(rho, a, k, b, cc, rho_min, rho_max);
    const double j2 = curvature(rho, a, b, cc, rho_min, rho_max);
    const double tt = j1 / rho;
    const double nv = (j2 - tt) * (nx * wx + ny * wy + nz * wz);
    const double hx = nv * nx + tt * wx, hy = nv * ny + tt * wy, hz = nv * nz + tt * wz;
    const double ex = wx + j1 * nx, ey = wy + j1 * ny, ez = wz + j1 * nz;
    double Ux = tax - hx - gain * ex - j1 * nx - d_hat[0] / m;
    double Uy = tay - hy - gain * ey - j1 * ny - d_hat[1] / m;
    const double Uz = taz - hz - gain * ez - j1 * nz - d_hat[2] / m;
    ev[0] = ex;
    ev[1] = ey;
    ev[2] = ez;
    /* thrust_and_attitude() */
    double w = Uz + g;
    c->x[LIMITED] = 0.0;
    if (r[VR_tilt_max] > 0.0 || r[VR_U1_max] > 0.0)
        c->x[LIMITED] = limit_demand(&Ux, &Uy, &w, m, tan(r[VR_tilt_max]), r[VR_U1_max]);
    const double U1 = m * sqrt(Ux * Ux + Uy * Uy + w * w);
    double cp, sp;
    qt_cossin(QT_CTX_MEMO(c), psi_d, &cp, &sp); /* the batched runner's memo: a parameter */
    const double arg = U1 > 0.0 ? m * (Ux * sp - Uy * cp) / U1 : 0.0;
    y[0] = U1;
    y[1] = asin(arg > 1.0 ? 1.0 : (arg < -1.0 ? -1.0 : arg));
    y[2] = atan2(Ux * cp + Uy * sp, w);
    y[3] = psi_d;
    y[4] = rho;
    return QT_OK;
}

static int all_finite(const double *y, int n)
{
    int k;
    for (k = 0; k < n; k++)
        if (!isfinite(y[k])) return 0;
    return 1;
}

/* _startup(): QT_OK with the law's outputs where they are defined and finite, else QT_NOTE
 * with hover in y and the warning in why. */
static int startup(QtCtx *c, double *y)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    const int rc = law(c, y);
    if (rc == QT_OK && all_finite(y, QT_NOUTPUTS)) return QT_OK;
    if (rc == QT_OK) snprintf(c->why, c->nwhy, "%s", QT_C_NOT_FINITE);
    strncat(c->why, QT_C_STARTUP_NOTE, c->nwhy - strlen(c->why) - 1);
    const double x = u[0] - u[6], y_ = u[1] - u[7], z = u[2] - u[8];
    const double rho = qt_distance(x, y_, z);
    y[0] = r[VR_m] * r[VR_g];
    y[1] = 0.0;
    y[2] = 0.0;
    y[3] = r[VR_psi_ref];
    y[4] = isfinite(rho) ? rho : DBL_MAX;
    return QT_NOTE;
}

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    (void)t;
    if (c->x[STARTED] != 0.0) return law(c, y);
    startup(c, y); /* the fallback is silent here: the step reports it */
    return QT_OK;
}

/* advance(): d̂1 += λ1·e_v·dt with the e_v of the last outputs; before the start, a step
 * whose law is undefined changes nothing and reports why (QT_NOTE). */
int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double g = c->r[VR_lam1] * h;
    double *d = c->x + D_HAT, *e = c->x + EV;
    (void)t;
    if (c->x[STARTED] == 0.0) {
        double y[QT_NOUTPUTS];
        if (startup(c, y) == QT_NOTE) return QT_NOTE;
        c->x[STARTED] = 1.0;
    }
    if (c->x[LIMITED] != 0.0) return QT_OK; /* anti-windup: d-hat held */
    d[0] = d[0] + g * e[0];
    d[1] = d[1] + g * e[1];
    d[2] = d[2] + g * e[2];
    return QT_OK;
}

const char *QT_FN(check)(const QtCtx *c)
{
    if (c->x[LIMITED] != 0.0 && c->x[LIMITED] != 1.0) return "limited is neither 0 nor 1";
    return (c->x[STARTED] == 0.0 || c->x[STARTED] == 1.0) ? NULL : "started is neither 0 nor 1";
}

QT_DEFINE_INFO;
