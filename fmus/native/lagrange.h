/* plant/quadrotor.py _lagrange(): the independent entries of J(Θ) and C(Θ,Θ̇)·Θ̇ from cos/sin
 * of φ and θ, in the Python operation order. Shared by the plant and the STSM controller (its
 * nominal J0, C0). */
#ifndef QT_LAGRANGE_H
#define QT_LAGRANGE_H

typedef struct {
    double j13, j22, j23, j33, h1, h2, h3;
} QtLagrange;

static QtLagrange qt_lagrange(double cf, double sf, double ct, double st, double dp, double dt_,
                              double dy, double Ixx, double Iyy, double Izz)
{
    QtLagrange L;
    const double cf2 = cf * cf, sf2 = sf * sf, ct2 = ct * ct;
    const double cfsf = cf * sf, stct = st * ct;
    const double iyz = Iyy - Izz;
    const double c12 = iyz * (dt_ * cfsf + dy * sf2 * ct) - iyz * dy * cf2 * ct - Ixx * dy * ct;
    const double c13 = -iyz * dy * cfsf * ct2;
    const double c21 = -iyz * (dt_ * cfsf + dy * sf2 * ct) + iyz * dy * cf2 * ct + Ixx * dy * ct;
    const double c22 = -iyz * dp * cfsf;
    const double c23 = (-Ixx + Iyy * sf2 + Izz * cf2) * dy * stct;
    const double c31 = iyz * dy * ct2 * cfsf - Ixx * dt_ * ct;
    const double c32 = (-iyz * (dt_ * cfsf * st + dp * sf2 * ct) + iyz * dp * cf2 * ct
                        + (Ixx - Iyy * sf2 - Izz * cf2) * dy * stct);
    const double c33 = iyz * dp * cfsf * ct2 + (Ixx - Iyy * sf2 - Izz * cf2) * dt_ * stct;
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
