/* STSM's arithmetic (controllers/stsm.py outputs, reaching_term, filter_coefficients and
 * advance), a template over the real type, like plant_rk4.h: included plainly (stsm.c) it
 * defines stsm_law() and stsm_step() on double, what the twin computes; included with QT_R,
 * QT_RN(name), QT_INLINE, QT_COSSIN(m, x, c, s) (through the memo m, as plant_rk4.h's),
 * QT_SGN(x), QT_SQRT_ABS(x) and QT_SPLAT(k) (k in every lane) defined, after lagrange.h with
 * the same QT_R, it defines them on QT_R: the batched runner's lanes of worlds (qt_lanes.h),
 * with the same operations in the same order.
 * The branches on values of the scalar code (sgn) are QT_SGN: compares and selects. */
#ifndef QT_R
#ifndef QT_STSM_LAW_H
#define QT_STSM_LAW_H
#include "lagrange.h"
static double qt_sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }
#define QT_R double
#define QT_RN(name) name
#define QT_INLINE
#define QT_COSSIN(m, x, c, s)                                                                 \
    double c, s;                                                                              \
    qt_cossin((m), (x), &c, &s)
#define QT_SGN(x) qt_sgn(x)
#define QT_SQRT_ABS(x) sqrt(fabs(x))
#define QT_SPLAT(k) (k)
#include "stsm_law.h"
#undef QT_R
#undef QT_RN
#undef QT_INLINE
#undef QT_COSSIN
#undef QT_SGN
#undef QT_SQRT_ABS
#undef QT_SPLAT
#endif
#else

/* reaching_term(): −k1|s|^½sgn(s) + v − k3·sgn(s) − k4·s */
static QT_INLINE QT_R QT_RN(stsm_reaching)(QT_R s, QT_R v, QT_R k1, QT_R k3, QT_R k4)
{
    const QT_R sg = QT_SGN(s);
    return -k1 * QT_SQRT_ABS(s) * sg + v - k3 * sg - k4 * s;
}

/* outputs(): the torques y (3, N·m) and the sliding variables s (3) from the inputs u (Θ,
 * Θ̇ in rad and rad/s, the raw reference Θr in rad: 9), the filter's state f (Θd), g (Θ̇d)
 * and the integral v (3 each), and the gains and inertias; cos and sin of Θ through memo
 * (the batched runner's: the plant's RK4 stage 1 takes them up; NULL: none). */
static QT_INLINE void QT_RN(stsm_law)(const QT_R *u, const QT_R *f, const QT_R *g,
                                      const QT_R *v, QT_R lam, QT_R k1, QT_R k3, QT_R k4,
                                      QT_R wn, QT_R zeta, QT_R Ixx, QT_R Iyy, QT_R Izz,
                                      QtMemo *memo, QT_R *s, QT_R *y)
{
    const QT_R phi = u[0], theta = u[1], psi = u[2], dp = u[3], dt_ = u[4], dy = u[5];
    const QT_R rp = u[6], rt = u[7], ry = u[8];
    const QT_R w2 = wn * wn, d = 2.0 * zeta * wn;
    const QT_R f1 = f[0], f2 = f[1], f3 = f[2];
    const QT_R g1 = g[0], g2 = g[1], g3 = g[2];
    const QT_R v1 = v[0], v2 = v[1], v3 = v[2];
    const QT_R e2a = dp - g1, e2b = dt_ - g2, e2c = dy - g3;
    const QT_R sa = lam * (phi - f1) + e2a;
    const QT_R sb = lam * (theta - f2) + e2b;
    const QT_R sc = lam * (psi - f3) + e2c;
    const QT_R wa = w2 * (rp - f1) - d * g1 - lam * e2a + QT_RN(stsm_reaching)(sa, v1, k1, k3, k4);
    const QT_R wb = w2 * (rt - f2) - d * g2 - lam * e2b + QT_RN(stsm_reaching)(sb, v2, k1, k3, k4);
    const QT_R wc = w2 * (ry - f3) - d * g3 - lam * e2c + QT_RN(stsm_reaching)(sc, v3, k1, k3, k4);
    QT_COSSIN(memo, phi, cf, sf);
    QT_COSSIN(memo, theta, ct, st);
    const QT_RN(QtLagrange) L = QT_RN(qt_lagrange)(cf, sf, ct, st, dp, dt_, dy, Ixx, Iyy, Izz);
    s[0] = sa;
    s[1] = sb;
    s[2] = sc;
    y[0] = L.h1 + Ixx * wa + L.j13 * wc;
    y[1] = L.h2 + L.j22 * wb + L.j23 * wc;
    y[2] = L.h3 + L.j13 * wa + L.j23 * wb + L.j33 * wc;
}

/* filter_coefficients(): one RK4 step of f'' = wn²(r − f) − 2ζwn·f' applied to the unit
 * vectors: x⁺ = Φ·x + Γ·r as (p11, p12, p21, p22, g1, g2). */
static QT_INLINE void QT_RN(stsm_rk4)(QT_R x, QT_R xd, QT_R rr, QT_R w2, QT_R d, double dt,
                                      QT_R *xo, QT_R *xdo)
{
    const QT_R a1 = xd, b1 = w2 * (rr - x) - d * xd;
    const QT_R xa = x + 0.5 * dt * a1, xda = xd + 0.5 * dt * b1;
    const QT_R a2 = xda, b2 = w2 * (rr - xa) - d * xda;
    const QT_R xb = x + 0.5 * dt * a2, xdb = xd + 0.5 * dt * b2;
    const QT_R a3 = xdb, b3 = w2 * (rr - xb) - d * xdb;
    const QT_R xc = x + dt * a3, xdc = xd + dt * b3;
    const QT_R a4 = xdc, b4 = w2 * (rr - xc) - d * xdc;
    *xo = x + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    *xdo = xd + dt / 6.0 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
}

/* advance(): the filter's state f, g (3 each) and the integral v (3) over h (s), from the
 * raw reference raw and the sliding variables s of the last outputs. */
static QT_INLINE void QT_RN(stsm_step)(QT_R *f, QT_R *g, QT_R *v, const QT_R *raw,
                                       const QT_R *s, QT_R wn, QT_R zeta, QT_R k2, double h)
{
    const QT_R w2 = wn * wn, d = 2.0 * zeta * wn;
    const QT_R one = QT_SPLAT(1.0), zero = QT_SPLAT(0.0);
    QT_R p11, p12, p21, p22, g1, g2;
    int j;
    QT_RN(stsm_rk4)(one, zero, zero, w2, d, h, &p11, &p21);
    QT_RN(stsm_rk4)(zero, one, zero, w2, d, h, &p12, &p22);
    QT_RN(stsm_rk4)(zero, zero, one, w2, d, h, &g1, &g2);
    const QT_R k2dt = k2 * h;
    for (j = 0; j < 3; j++) {
        const QT_R ff = f[j], dd = g[j], rr = raw[j];
        f[j] = p11 * ff + p12 * dd + g1 * rr;
        g[j] = p21 * ff + p22 * dd + g2 * rr;
        v[j] = v[j] - k2dt * QT_SGN(s[j]);
    }
}

#endif
