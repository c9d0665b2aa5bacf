/* QuadrotorPlant's physics: a port of plant/quadrotor.py (derivatives, _lagrange,
 * solve_inertia, rk4_step, check_state) with the same operation order, so that compiled with
 * -ffp-contract=off it reproduces the Python plant bit for bit. The FMI side is fmi2_glue.c.
 * Internal state x: the 12 states, in the order of the outputs.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_vars.h"
#include "qt_model.h"
#include "lagrange.h" /* after qt_model.h: its floating-point pragma */

#define NX 12 /* states = outputs */

#if QT_NOUTPUTS != NX || QT_NINPUTS != 10
#error "the contract changed: port plant/quadrotor.py again"
#endif

/* derivatives(): s' for state s under inputs u (eqs. 1-2), with qt_lagrange (lagrange.h) and
 * solve_inertia inlined, in the same order of operations. */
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
    const QtLagrange L = qt_lagrange(cf, sf, ct, st, dp, dt_, dy, Ixx, Iyy, Izz);
    const double j13 = L.j13, j22 = L.j22, j23 = L.j23, j33 = L.j33;
    const double h1 = L.h1, h2 = L.h2, h3 = L.h3;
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

/* check_state(): QT_OK if the state is usable, else QT_DIVERGED with the reason. */
static int check_state(const double *x, char *why, size_t n)
{
    char v[40];
    int j;
    for (j = 0; j < NX; j++) {
        if (!isfinite(x[j])) {
            qt_repr(x[j], v, sizeof v);
            snprintf(why, n, "state %s=%s is not finite", QT_NAME[QT_OUTPUT_FIRST + j], v);
            return QT_DIVERGED;
        }
    }
    for (j = 6; j <= 7; j++) {
        if (fabs(x[j]) >= QT_HALF_PI) {
            const char *name = QT_NAME[QT_OUTPUT_FIRST + j];
            snprintf(why, n, "state %s=%.6g rad left |%s| < pi/2, where the Euler model is defined",
                     name, x[j], name);
            return QT_DIVERGED;
        }
    }
    return QT_OK;
}

int QT_FN(prepare)(QtCtx *c)
{
    (void)c;
    return QT_OK;
}

/* Quadrotor.reset(): the state from the initial-condition parameters. */
void QT_FN(reset)(QtCtx *c)
{
    const double *r = c->r;
    double *x = c->x;
    x[0] = r[VR_x0];
    x[1] = r[VR_y0];
    x[2] = r[VR_z0];
    x[3] = 0.0;
    x[4] = 0.0;
    x[5] = 0.0;
    x[6] = r[VR_phi0];
    x[7] = r[VR_theta0];
    x[8] = r[VR_psi0];
    x[9] = 0.0;
    x[10] = 0.0;
    x[11] = 0.0;
}

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    (void)t;
    memcpy(y, c->x, NX * sizeof *y);
    return QT_OK;
}

int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double *r = c->r;
    double next[NX];
    (void)t;
    rk4_step(c->x, r + QT_INPUT_FIRST, h, r[VR_m], r[VR_g], r[VR_Ixx], r[VR_Iyy], r[VR_Izz],
             r[VR_d2_mode] == 1.0, next);
    if (check_state(next, c->why, c->nwhy) != QT_OK) return QT_DIVERGED;
    memcpy(c->x, next, sizeof next);
    return QT_OK;
}

void QT_FN(derivatives)(QtCtx *c, const double *x, double *dx)
{
    const double *r = c->r;
    derivatives(x, r + QT_INPUT_FIRST, r[VR_m], r[VR_g], r[VR_Ixx], r[VR_Iyy], r[VR_Izz],
                r[VR_d2_mode] == 1.0, dx);
}

const char *QT_FN(check)(const QtCtx *c)
{
    return check_state(c->x, c->why, c->nwhy) == QT_OK ? NULL : c->why;
}

QT_DEFINE_INFO;
