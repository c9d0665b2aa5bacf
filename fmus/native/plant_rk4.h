/* The plant's arithmetic (plant/quadrotor.py derivatives, solve_inertia, _euler_torques,
 * rk4_staged), a template over the real type so that the batched runner steps several worlds
 * in vector lanes with the very operations, in the very order, the twin uses on one.
 *
 * Included plainly (plant.c) it defines derivatives() and rk4_staged() on double. Included with
 * QT_R (a real type: orchestration/cosim/batch.c's lanes use a GCC vector of doubles),
 * QT_RN(name) (the instantiation's names), QT_INLINE (its functions' specifiers: the lanes
 * inline them into their caller, compiled for AVX2 where the CPU has it) and
 * QT_COSSIN(m, x, c, s) (declares c = cos(x) and s = sin(x), through the memo m: qt_model.h's
 * qt_cossin) defined, after lagrange.h was included with the same QT_R, it defines them on
 * QT_R. IEEE +, -, *, / round the same in a vector lane as in a scalar register and nothing
 * here contracts (qt_model.h, -ffp-contract=off), so each lane is bit for bit the scalar
 * result; sin and cos stay libm's scalar ones, lane by lane (QT_COSSIN), as Python's are.
 * The flags the code branches on (d2_torque, body) are plain ints: one value for all lanes.
 * Needs NS (the 12 rigid-body states) and QT_RN(qt_lagrange). */
#ifndef QT_R
#ifndef QT_PLANT_RK4_H
#define QT_PLANT_RK4_H
#include "lagrange.h"
#define QT_R double
#define QT_RN(name) name
#define QT_INLINE
#define QT_COSSIN(m, x, c, s)                                                                 \
    double c, s;                                                                              \
    qt_cossin((m), (x), &c, &s)
#include "plant_rk4.h"
#undef QT_R
#undef QT_RN
#undef QT_INLINE
#undef QT_COSSIN
#endif
#else

/* derivatives(): s' for state s under inputs u (eqs. 1-2), with qt_lagrange (lagrange.h) and
 * solve_inertia inlined, in the same order of operations. */
static QT_INLINE void QT_RN(derivatives)(const QT_R *s, const QT_R *u, QT_R m, QT_R g,
                                         QT_R Ixx, QT_R Iyy, QT_R Izz, int d2_torque,
                                         int body, QtMemo *memo, QT_R *out)
{
    const QT_R phi = s[6], theta = s[7], psi = s[8];
    const QT_R dp = s[9], dt_ = s[10], dy = s[11];
    const QT_R U1 = u[0];
    QT_R U2 = u[1], U3 = u[2], U4 = u[3];
    const QT_R f1 = u[4], f2 = u[5], f3 = u[6], a1 = u[7], a2 = u[8], a3 = u[9];
    QT_COSSIN(memo, phi, cf, sf);
    QT_COSSIN(memo, theta, ct, st);
    QT_COSSIN(memo, psi, cp, sp);
    if (body) { /* _euler_torques: tau_Euler = W^T tau_body */
        const QT_R t1 = U2, t2 = U3, t3 = U4;
        U2 = t1;
        U3 = cf * t2 - sf * t3;
        U4 = -st * t1 + sf * ct * t2 + cf * ct * t3;
    }
    const QT_R k = U1 / m;
    const QT_RN(QtLagrange) L = QT_RN(qt_lagrange)(cf, sf, ct, st, dp, dt_, dy, Ixx, Iyy, Izz);
    const QT_R j13 = L.j13, j22 = L.j22, j23 = L.j23, j33 = L.j33;
    const QT_R h1 = L.h1, h2 = L.h2, h3 = L.h3;
    QT_R r1, r2, r3;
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
    const QT_R i11 = j22 * j33 - j23 * j23;
    const QT_R i12 = j23 * j13;
    const QT_R i13 = -j22 * j13;
    const QT_R i22 = Ixx * j33 - j13 * j13;
    const QT_R i23 = -Ixx * j23;
    const QT_R i33 = Ixx * j22;
    const QT_R inv_det = 1.0 / (Ixx * i11 + j13 * i13);
    QT_R ddp = (i11 * r1 + i12 * r2 + i13 * r3) * inv_det;
    QT_R ddt = (i12 * r1 + i22 * r2 + i23 * r3) * inv_det;
    QT_R ddy = (i13 * r1 + i23 * r2 + i33 * r3) * inv_det;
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

/* rk4_staged(): one classical RK4 step over dt, u1 at t, u2 at t + dt/2, u4 at t + dt; new
 * state into out (rk4_step: the same u for all). Stage 1's cos and sin through memo (the
 * state at t, whose attitude a controller read at t: the batched runner's; NULL: none), the
 * other stages' computed (their arguments are new). */
static QT_INLINE void QT_RN(rk4_staged)(const QT_R *s, const QT_R *u1, const QT_R *u2,
                                        const QT_R *u4, double dt, QT_R m, QT_R g, QT_R Ixx,
                                        QT_R Iyy, QT_R Izz, int d2_torque, int body,
                                        QtMemo *memo, QT_R *out)
{
    QT_R k1[NS], k2[NS], k3[NS], k4[NS], y[NS];
    const double h2 = 0.5 * dt;
    int j;
    QT_RN(derivatives)(s, u1, m, g, Ixx, Iyy, Izz, d2_torque, body, memo, k1);
    for (j = 0; j < NS; j++) y[j] = s[j] + h2 * k1[j];
    QT_RN(derivatives)(y, u2, m, g, Ixx, Iyy, Izz, d2_torque, body, NULL, k2);
    for (j = 0; j < NS; j++) y[j] = s[j] + h2 * k2[j];
    QT_RN(derivatives)(y, u2, m, g, Ixx, Iyy, Izz, d2_torque, body, NULL, k3);
    for (j = 0; j < NS; j++) y[j] = s[j] + dt * k3[j];
    QT_RN(derivatives)(y, u4, m, g, Ixx, Iyy, Izz, d2_torque, body, NULL, k4);
    const double h6 = dt / 6.0;
    for (j = 0; j < NS; j++) out[j] = s[j] + h6 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
}

#endif
