/* TargetTrajectory's law: plant/target.py, per axis q(t) = offset + rate·t + amp·sin(freq·t +
 * phase) with its exact derivatives, in the Python operation order. No state. */
#include <math.h>
#include <stdio.h>

#include "model_vars.h"
#include "qt_model.h"

QT_DEFINE_STATELESS

/* axis(): (q, q', q'') of one axis at t; p = offset, rate, amp, freq, phase (by VR); sin and
 * cos through memo (the batched runner's: the argument is the same in every world of a lane
 * group whose freq and phase are; NULL: none). Inline: a call of it cost about a third of it
 * (callgrind, the batched runner). */
static inline int axis(const double *p, double t, double *q, double *dq, double *ddq,
                       QtMemo *memo, char *why, size_t n)
{
    const double offset = p[0], rate = p[1], amp = p[2], freq = p[3], phase = p[4];
    const double arg = freq * t + phase;
    if (isinf(arg)) { /* Python's math.sin raises here */
        snprintf(why, n, "math domain error");
        return QT_FAIL;
    }
    double sn, cs;
    qt_cossin(memo, arg, &cs, &sn);
    *q = offset + rate * t + amp * sn;
    *dq = rate + amp * freq * cs;
    *ddq = -amp * freq * freq * sn;
    return QT_OK;
}

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    const double *r = c->r;
    QtMemo *memo = QT_CTX_MEMO(c);
    if (axis(r + VR_x_offset, t, y + 0, y + 3, y + 6, memo, c->why, c->nwhy)
        || axis(r + VR_y_offset, t, y + 1, y + 4, y + 7, memo, c->why, c->nwhy)
        || axis(r + VR_z_offset, t, y + 2, y + 5, y + 8, memo, c->why, c->nwhy))
        return QT_FAIL;
    return QT_OK;
}

QT_DEFINE_INFO;
