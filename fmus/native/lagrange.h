/* plant/quadrotor.py _lagrange(): the independent entries of J(Θ) and C(Θ,Θ̇)·Θ̇ from cos/sin
 * of φ and θ, in the Python operation order. Shared by the plant and the STSM controller (its
 * nominal J0, C0).
 *
 * A template over the real type: included plainly it defines QtLagrange and qt_lagrange() on
 * double (what every twin uses); included with QT_R (a real type), QT_RN(name) (the names
 * of that instantiation) and QT_INLINE (its functions' specifiers) defined, it defines them
 * on QT_R, e.g. the batched runner's lanes of
 * worlds (plant_rk4.h), with the same operations in the same order. */
#ifndef QT_R
#ifndef QT_LAGRANGE_H
#define QT_LAGRANGE_H
#define QT_R double
#define QT_RN(name) name
#define QT_INLINE
#include "lagrange.h"
#undef QT_R
#undef QT_RN
#undef QT_INLINE
#endif
#else

typedef struct {
    QT_R j13, j22, j23, j33, h1, h2, h3;
} QT_RN(QtLagrange);

static QT_INLINE QT_RN(QtLagrange) QT_RN(qt_lagrange)(QT_R cf, QT_R sf, QT_R ct, QT_R st,
                                                       QT_R dp, QT_R dt_, QT_R dy, QT_R Ixx,
                                                       QT_R Iyy, QT_R Izz)
{
    QT_RN(QtLagrange) L;
    const QT_R cf2 = cf * cf, sf2 = sf * sf, ct2 = ct * ct;
    const QT_R cfsf = cf * sf, stct = st * ct;
    const QT_R iyz = Iyy - Izz;
    const QT_R c12 = iyz * (dt_ * cfsf + dy * sf2 * ct) - iyz * dy * cf2 * ct - Ixx * dy * ct;
    const QT_R c13 = -iyz * dy * cfsf * ct2;
    const QT_R c21 = -iyz * (dt_ * cfsf + dy * sf2 * ct) + iyz * dy * cf2 * ct + Ixx * dy * ct;
    const QT_R c22 = -iyz * dp * cfsf;
    const QT_R c23 = (-Ixx + Iyy * sf2 + Izz * cf2) * dy * stct;
    const QT_R c31 = iyz * dy * ct2 * cfsf - Ixx * dt_ * ct;
    const QT_R c32 = (-iyz * (dt_ * cfsf * st + dp * sf2 * ct) + iyz * dp * cf2 * ct
                      + (Ixx - Iyy * sf2 - Izz * cf2) * dy * stct);
    const QT_R c33 = iyz * dp * cfsf * ct2 + (Ixx - Iyy * sf2 - Izz * cf2) * dt_ * stct;
    L.j13 = -Ixx * st;
    L.j22 = Iyy * cf2 + Izz * sf2;
    L.j23 = iyz * cfsf * ct;
    L.j33 = Ixx * st * st + (Iyy * sf2 + Izz * cf2) * ct2;
    L.h1 = c12 * dt_ + c13 * dy;
    L.h2 = c21 * dp + c22 * dt_ + c23 * dy;
    L.h3 = c31 * dp + c32 * dt_ + c33 * dy;
    return L;
}

#endif
