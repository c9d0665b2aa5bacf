/* QuadrotorPlant's physics: a port of plant/quadrotor.py (derivatives, _lagrange,
 * solve_inertia, _euler_torques, rk4_staged, rotor_command, motor_lag, mixing, check_state)
 * with the same operation order, so that compiled with -ffp-contract=off it reproduces the
 * Python plant bit for bit. The FMI side is fmi2_glue.c.
 * Internal state x (Quadrotor.get_state()): the 12 states, the applied U1..U4 and the
 * saturated flag (so x[0..16] are the outputs, in order), then the rotors' four omega^2.
 * Model Exchange integrates the 12 states only (QT_NCONT).
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model_vars.h"
#include "qt_model.h" /* before plant_rk4.h: its floating-point pragma */

#define NS 12            /* rigid-body states */
#define APPLIED NS       /* x[APPLIED..+3]: U1..U4 applied; x[SAT]: the saturated flag */
#define SAT (NS + 4)
#define ROTORS (NS + 5)  /* x[ROTORS..+3]: the rotors' omega^2 */
#define NX (NS + 9)

#if QT_NOUTPUTS != SAT + 1 || QT_NINPUTS != 10 || QT_NX != NX || QT_NCONT != NS
#error "the contract changed: port plant/quadrotor.py again"
#endif

/* derivatives() and rk4_staged() on double; the batched runner's lanes (QT_LANES) at the end */
#include "plant_rk4.h"

/* The flags the plant's arithmetic branches on, from its parameters: d2 acts as a torque
 * (d2_mode 1), the torques are in body axes (torque_frame 1), the rotor model (actuation 1). */
static int d2_torque_of(const double *r) { return r[VR_d2_mode] == 1.0; }
static int body_of(const double *r) { return r[VR_torque_frame] == 1.0; }
static int rotors_of(const double *r) { return r[VR_actuation] == 1.0; }

/* omega_sq_max(): each rotor's omega^2 limit. */
static double w_max_of(const double *r)
{
    return r[VR_thrust_to_weight] * r[VR_m] * r[VR_g] / (4.0 * r[VR_b1]);
}

/* mixing(): U1..U4 from the four omega^2 into U. */
static void mixing(const double *w, const double *r, double *U)
{
    const double b1 = r[VR_b1], l = r[VR_l], c1 = r[VR_c1];
    U[0] = b1 * (w[0] + w[1] + w[2] + w[3]);
    U[1] = l * b1 * (w[3] - w[1]);
    U[2] = l * b1 * (w[2] - w[0]);
    U[3] = c1 * (w[0] - w[1] + w[2] - w[3]);
}

/* rotor_command(): inverse_mixing() of U clamped to [0, w_max] into w; 1 if any was clamped. */
static int rotor_command(const double *U, const double *r, double w_max, double *w)
{
    const double b1 = r[VR_b1], l = r[VR_l], c1 = r[VR_c1];
    const double a = U[0] / (4.0 * b1), rr = U[1] / (2.0 * l * b1);
    const double p = U[2] / (2.0 * l * b1), q = U[3] / (4.0 * c1);
    int j, saturated = 0;
    w[0] = a - p + q;
    w[1] = a - rr - q;
    w[2] = a + p + q;
    w[3] = a + rr - q;
    for (j = 0; j < 4; j++) {
        if (w[j] < 0.0) {
            w[j] = 0.0;
            saturated = 1;
        } else if (w[j] > w_max) {
            w[j] = w_max;
            saturated = 1;
        }
    }
    return saturated;
}

/* motor_lag(): the first-order lag from w0 towards w_cmd, exp(-t/tau) = decay, into w. */
static void motor_lag(const double *w0, const double *w_cmd, double decay, double w_max,
                      double *w)
{
    int j;
    for (j = 0; j < 4; j++) {
        const double v = w_cmd[j] + (w0[j] - w_cmd[j]) * decay;
        w[j] = v < 0.0 ? 0.0 : v > w_max ? w_max : v;
    }
}

/* check_state(): QT_OK if the rigid-body state is usable, else QT_DIVERGED with the reason. */
static int check_state(const double *x, char *why, size_t n)
{
    char v[40];
    int j;
    for (j = 0; j < NS; j++) {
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

/* commit_rigid(): the end of a step without the rotor model: the new rigid-body state next
 * checked and taken (take_rigid), U1..U4 applied as commanded, not saturated; QT_DIVERGED
 * (state kept) if next is not a usable state. */
static void take_rigid(QtCtx *c, const double *next)
{
    memcpy(c->x, next, NS * sizeof *next);
    memcpy(c->x + APPLIED, c->r + QT_INPUT_FIRST, 4 * sizeof *next);
    c->x[SAT] = 0.0;
}

static int commit_rigid(QtCtx *c, const double *next)
{
    if (check_state(next, c->why, c->nwhy) != QT_OK) return QT_DIVERGED;
    take_rigid(c, next);
    return QT_OK;
}

int QT_FN(prepare)(QtCtx *c)
{
    c->r[VR_omega_max] = sqrt(w_max_of(c->r));
    return QT_OK;
}

/* Quadrotor.reset(): the state from the initial-condition parameters, the rotors at hover. */
void QT_FN(reset)(QtCtx *c)
{
    const double *r = c->r;
    double *x = c->x;
    const double w_max = w_max_of(r);
    double hover = r[VR_m] * r[VR_g] / (4.0 * r[VR_b1]);
    int j;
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
    if (w_max < hover) hover = w_max; /* Python's min(hover, w_max) */
    for (j = 0; j < 4; j++) x[ROTORS + j] = hover;
    mixing(x + ROTORS, r, x + APPLIED);
    x[SAT] = 0.0;
}

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    (void)t;
    memcpy(y, c->x, QT_NOUTPUTS * sizeof *y);
    return QT_OK;
}

int QT_FN(advance)(QtCtx *c, double t, double h)
{
    const double *r = c->r;
    const double *u = r + QT_INPUT_FIRST;
    const int d2_torque = d2_torque_of(r), body = body_of(r);
    double next[NS], w_cmd[4], w_mid[4], w_end[4], u1[10], u2[10], u4[10];
    int j, saturated;
    (void)t;
    if (!rotors_of(r)) {
        rk4_staged(c->x, u, u, u, h, r[VR_m], r[VR_g], r[VR_Ixx], r[VR_Iyy], r[VR_Izz],
                   d2_torque, body, QT_CTX_MEMO(c), next);
        return commit_rigid(c, next);
    }
    const double w_max = w_max_of(r), tau = r[VR_tau_motor];
    saturated = rotor_command(u, r, w_max, w_cmd);
    memcpy(u1, u, sizeof u1);
    memcpy(u2, u, sizeof u2);
    memcpy(u4, u, sizeof u4);
    if (tau > 0.0) {
        motor_lag(c->x + ROTORS, w_cmd, exp(-0.5 * h / tau), w_max, w_mid);
        motor_lag(c->x + ROTORS, w_cmd, exp(-h / tau), w_max, w_end);
        mixing(c->x + ROTORS, r, u1);
        mixing(w_mid, r, u2);
        mixing(w_end, r, u4);
        rk4_staged(c->x, u1, u2, u4, h, r[VR_m], r[VR_g], r[VR_Ixx], r[VR_Iyy], r[VR_Izz],
                   d2_torque, body, QT_CTX_MEMO(c), next);
    } else {
        memcpy(w_end, w_cmd, sizeof w_end);
        mixing(w_end, r, u4);
        rk4_staged(c->x, u4, u4, u4, h, r[VR_m], r[VR_g], r[VR_Ixx], r[VR_Iyy], r[VR_Izz],
                   d2_torque, body, QT_CTX_MEMO(c), next);
    }
    if (check_state(next, c->why, c->nwhy) != QT_OK) return QT_DIVERGED;
    memcpy(c->x, next, sizeof next);
    for (j = 0; j < 4; j++) c->x[ROTORS + j] = w_end[j];
    mixing(w_end, r, c->x + APPLIED);
    c->x[SAT] = saturated ? 1.0 : 0.0;
    return QT_OK;
}

/* Model Exchange: the 12 rigid-body states under the inputs as commanded. The rotor model
 * acts per communication step (its applied thrusts and flag are step outputs), so it is
 * refused here rather than ignored. */
int QT_FN(derivatives)(QtCtx *c, const double *x, double *dx)
{
    const double *r = c->r;
    if (rotors_of(r)) {
        snprintf(c->why, c->nwhy,
                 "actuation=1 (rotors) is available in Co-Simulation only, not Model Exchange");
        return QT_FAIL;
    }
    derivatives(x, r + QT_INPUT_FIRST, r[VR_m], r[VR_g], r[VR_Ixx], r[VR_Iyy], r[VR_Izz],
                d2_torque_of(r), body_of(r), NULL, dx);
    return QT_OK;
}

/* Quadrotor.set_state() accepts what get_state() gives: a usable rigid-body state, the flag 0
 * or 1, the rotors within [0, omega_max^2]. */
const char *QT_FN(check)(const QtCtx *c)
{
    const double w_max = w_max_of(c->r);
    int j;
    if (check_state(c->x, c->why, c->nwhy) != QT_OK) return c->why;
    if (c->x[SAT] != 0.0 && c->x[SAT] != 1.0) return "the saturated flag is neither 0 nor 1";
    for (j = 0; j < 4; j++)
        if (!(c->x[ROTORS + j] >= 0.0 && c->x[ROTORS + j] <= w_max))
            return "a rotor's omega^2 is outside [0, omega_max^2]";
    return NULL;
}

#ifdef QT_LANES
/* The batched runner's lanes (orchestration/cosim/batch.c, built with -DQT_LANES=W): the RK4
 * step of up to W worlds at once, each world in a lane of a GCC vector of W doubles, through
 * the same template (plant_rk4.h) as the scalar step, so each world's new state is bit for bit
 * the one advance() gives it alone. */
#include "qt_lanes.h"

#define QT_R qt_vd
#define QT_RN(name) name##_lanes
#define QT_INLINE QT_LANE_INLINE
#define QT_COSSIN QT_LANE_COSSIN
#include "lagrange.h"
#include "plant_rk4.h"
#undef QT_R
#undef QT_RN
#undef QT_COSSIN
#undef QT_INLINE

/* Which worlds may share a lane group: -1 for none (the rotor model, stepped by advance()),
 * else a key of the flags the arithmetic branches on (worlds of one key step together). */
int QT_FN(lane_key)(const QtCtx *c)
{
    const double *r = c->r;
    if (rotors_of(r)) return -1;
    return 2 * d2_torque_of(r) + body_of(r);
}

/* check_state()'s test of every lane at once: nonzero in a lane whose state is not usable (a
 * value not finite: its exponent bits all ones, so adding 1 to them carries into the sign
 * bit; or |φ| or |θ| >= π/2), without a branch. A lane it flags is checked again by
 * check_state(), which gives the reason; the others pass check_state(), the same test. */
static QT_LANE_INLINE qt_vi unusable_lanes(const qt_vd *x)
{
    const qt_vi exp_bits = (qt_vi){0} + 0x7ff0000000000000LL;
    const qt_vi sign = (qt_vi){0} + INT64_MIN;
    qt_vi carry = {0};
    int j;
    for (j = 0; j < NS; j++) carry |= ((qt_vi)x[j] & exp_bits) + (1LL << 52);
    const qt_vd phi = (qt_vd)((qt_vi)x[6] & ~sign), theta = (qt_vd)((qt_vi)x[7] & ~sign);
    const qt_vd half_pi = QT_LANE_SPLAT(QT_HALF_PI);
    return (carry & sign) | (phi >= half_pi) | (theta >= half_pi);
}

/* advance() of n (1..QT_LANES) worlds of one lane_key() >= 0 over [t, t+h]: rc[i] is world
 * c[i]'s result, its state changed as advance() changes it. Lanes past n repeat world 0 (their
 * results are dropped). A world's outputs after QT_OK are finite if its inputs are (batch.c
 * then does not test them): the 12 states passed check_state's finiteness test, U1..U4
 * applied are the inputs, the saturated flag is 0. */
__attribute__((target_clones("avx2", "default"))) void QT_FN(advance_lanes)(
    QtCtx *const *c, int n, double h, int *rc)
{
    qt_vd s[NS], u[QT_NINPUTS], next[NS], m, g, Ixx, Iyy, Izz;
    const double *r0 = c[0]->r;
    double one[NS];
    int j, l;
    for (l = 0; l < QT_LANES; l++) {
        const QtCtx *w = c[l < n ? l : 0];
        const double *r = w->r;
        for (j = 0; j < NS; j++) s[j][l] = w->x[j];
        for (j = 0; j < QT_NINPUTS; j++) u[j][l] = r[QT_INPUT_FIRST + j];
        m[l] = r[VR_m];
        g[l] = r[VR_g];
        Ixx[l] = r[VR_Ixx];
        Iyy[l] = r[VR_Iyy];
        Izz[l] = r[VR_Izz];
    }
    rk4_staged_lanes(s, u, u, u, h, m, g, Ixx, Iyy, Izz, d2_torque_of(r0), body_of(r0),
                     c[0]->memo, next); /* the group's worlds are one thread's: one memo */
    const qt_vi bad = unusable_lanes(next);
    for (l = 0; l < n; l++) {
        for (j = 0; j < NS; j++) one[j] = next[j][l];
        if (bad[l]) rc[l] = commit_rigid(c[l], one); /* check_state() says why */
        else {
            take_rigid(c[l], one);
            rc[l] = QT_OK;
        }
    }
}
#endif

QT_DEFINE_INFO;
