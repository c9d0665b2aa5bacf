/* SMC2Controller's law: controllers/smc2.py (_law, _startup, advance), in the Python
 * operation order. Internal state x: started, the stand-off direction n0 (3). Before the
 * start, where the law is undefined (ρ = 0, no thrust direction) or not finite: hover, and
 * the step's warning QT_C_STARTUP_NOTE (the Python module's words). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "model_vars.h"
#include "qt_model.h"

/* the paper's manifold coefficients c1..c4 */
#define C1 10.0
#define C2 5.0
#define C3 1.0
#define C4 5.0

static double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }

int QT_FN(prepare)(QtCtx *c)
{
    (void)c;
    return QT_OK;
}

void QT_FN(reset)(QtCtx *c)
{
    int j;
    for (j = 0; j < 4; j++) c->x[j] = 0.0;
}

/* _law(): the outputs for the stand-off direction n0; QT_DIVERGED where undefined. */
static int law(QtCtx *c, const double *n0, double *out)
{
    const double *r = c->r, *u = c->r + QT_INPUT_FIRST;
    const double m = r[VR_m], g = r[VR_g], Ixx = r[VR_Ixx], Iyy = r[VR_Iyy], Izz = r[VR_Izz];
    const double x = u[0], y = u[1], z = u[2], vx = u[3], vy = u[4], vz = u[5];
    const double phi = u[6], theta = u[7], psi = u[8], dp = u[9], dt_ = u[10], dy = u[11];
    const double tx = u[12], ty = u[13], tz = u[14], tvx = u[15], tvy = u[16], tvz = u[17];
    const double tax = u[18], tay = u[19], taz = u[20];
    const double rd = r[VR_rho_d];
    double ex = x - tx - rd * n0[0], ey = y - ty - rd * n0[1];
    const double ez = z - tz - rd * n0[2];
    double dex = vx - tvx, dey = vy - tvy;
    const double dez = vz - tvz;
    double cf, sf, ct, st, cp, sp;
    /* through the batched runner's memo: the plant's RK4 stage 1 takes them up */
    qt_cossin(QT_CTX_MEMO(c), phi, &cf, &sf);
    qt_cossin(QT_CTX_MEMO(c), theta, &ct, &st);
    qt_cossin(QT_CTX_MEMO(c), psi, &cp, &sp);
    /* B1: altitude */
    const double sz = r[VR_cz] * ez + dez;
    const double cfct = cf * ct;
    if (fabs(cfct) < 1e-6) {
        snprintf(c->why, c->nwhy, "cos(phi)cos(theta)=%.3g: thrust cannot act vertically", cfct);
        return QT_DIVERGED;
    }
    const double U1 = m * (g + taz - r[VR_cz] * dez - r[VR_eps1] * sgn(sz) - r[VR_eta1] * sz)
                      / cfct;
    /* B2: yaw (ψd constant) */
    const double epsi = psi - r[VR_psi_ref];
    const double spsi = r[VR_cpsi] * epsi + dy;
    const double U4 = (Izz * (-r[VR_cpsi] * dy - r[VR_eps2] * sgn(spsi) - r[VR_eta2] * spsi)
                       - (Ixx - Iyy) * dp * dt_);
    const double k = U1 / m;
    const double ax = k * (cf * st * cp + sf * sp);
    const double ay = k * (cf * st * sp - sf * cp);
    double eax = ax - tax, eay = ay - tay;
    double theta_ff, phi_ff, kx, ky;
    if (r[VR_variant] == 1.0) { /* heading frame: rotate by −ψ */
        double a, b;
        a = ex, b = ey;
        ex = cp * a + sp * b, ey = -sp * a + cp * b;
        a = dex, b = dey;
        dex = cp * a + sp * b, dey = -sp * a + cp * b;
        a = eax, b = eay;
        eax = cp * a + sp * b, eay = -sp * a + cp * b;
        const double rax = cp * tax + sp * tay, ray = -sp * tax + cp * tay;
        theta_ff = atan2(rax, g + taz);
        phi_ff = atan2(-ray * cos(theta_ff), g + taz);
        kx = k * cf;
        ky = k;
    } else {
        theta_ff = phi_ff = 0.0;
        kx = k * cf * cp;
        ky = k * cp;
    }
    if (fabs(kx) < 1e-9 || fabs(ky) < 1e-9) {
        snprintf(c->why, c->nwhy,
                 "thrust gain U1\u00b7cos(phi)(\u00b7cos(psi))/m vanished in the x/y manifold");
        return QT_DIVERGED;
    }
    const double c1 = C1 / kx, c2 = C2 / kx;
    const double c5 = -C1 / ky, c6 = -C2 / ky;
    /* B3: x–θ, B4: y–φ */
    const double sx = c1 * dex + c2 * ex + C3 * dt_ + C4 * (theta - theta_ff);
    const double sy = c5 * dey + c6 * ey + C3 * dp + C4 * (phi - phi_ff);
    const double U3 = (Iyy / C3) * (-r[VR_eps3] * sgn(sx) - r[VR_eta3] * sx - c1 * eax
                                    - c2 * dex - C4 * dt_) - (Izz - Ixx) * dp * dy;
    const double U2 = (Ixx / C3) * (-r[VR_eps4] * sgn(sy) - r[VR_eta4] * sy - c5 * eay
                                    - c6 * dey - C4 * dp) - (Iyy - Izz) * dt_ * dy;
    out[0] = U1;
    out[1] = U2;
    out[2] = U3;
    out[3] = U4;
    out[4] = phi_ff;
    out[5] = theta_ff;
    out[6] = r[VR_psi_ref];
    return QT_OK;
}

/* stand_off_direction(): n0 = P_r/|P_r|; QT_DIVERGED at ρ = 0. */
static int stand_off_direction(QtCtx *c, double *n0)
{
    const double *u = c->r + QT_INPUT_FIRST;
    const double x = u[0], y = u[1], z = u[2], tx = u[12], ty = u[13], tz = u[14];
    const double rr = qt_distance(x - tx, y - ty, z - tz);
    if (!(rr > 1e-9)) {
        snprintf(c->why, c->nwhy, "rho=0 at the first sample: the stand-off direction is undefined");
        return QT_DIVERGED;
    }
    n0[0] = (x - tx) / rr;
    n0[1] = (y - ty) / rr;
    n0[2] = (z - tz) / rr;
    return QT_OK;
}

/* _startup(): QT_OK with the law's outputs (and n0 into n0) where they are defined and
 * finite, else QT_NOTE with hover in out and the warning in why. */
static int startup(QtCtx *c, double *n0, double *out)
{
    const double *r = c->r;
    int rc = stand_off_direction(c, n0), k;
    if (rc == QT_OK) rc = law(c, n0, out);
    if (rc == QT_OK) {
        for (k = 0; k < QT_NOUTPUTS && isfinite(out[k]); k++) {}
        if (k == QT_NOUTPUTS) return QT_OK;
        snprintf(c->why, c->nwhy, "%s", QT_C_NOT_FINITE);
    }
    strncat(c->why, QT_C_STARTUP_NOTE, c->nwhy - strlen(c->why) - 1);
    out[0] = r[VR_m] * r[VR_g];
    for (k = 1; k < 6; k++) out[k] = 0.0;
    out[6] = r[VR_psi_ref];
    return QT_NOTE;
}

int QT_FN(outputs)(QtCtx *c, double t, double *out)
{
    double n0[3];
    (void)t;
    if (c->x[0] != 0.0) return law(c, c->x + 1, out);
    startup(c, n0, out); /* the fallback is silent here: the step reports it */
    return QT_OK;
}

/* advance(): nothing integrates inside 2-SMC; the first step whose law is defined fixes n0
 * (before that, QT_NOTE: nothing changes). */
int QT_FN(advance)(QtCtx *c, double t, double h)
{
    double n0[3], out[QT_NOUTPUTS];
    (void)t;
    (void)h;
    if (c->x[0] != 0.0) return QT_OK;
    if (startup(c, n0, out) == QT_NOTE) return QT_NOTE;
    c->x[1] = n0[0];
    c->x[2] = n0[1];
    c->x[3] = n0[2];
    c->x[0] = 1.0;
    return QT_OK;
}

const char *QT_FN(check)(const QtCtx *c)
{
    return (c->x[0] == 0.0 || c->x[0] == 1.0) ? NULL : "started is neither 0 nor 1";
}

QT_DEFINE_INFO;
