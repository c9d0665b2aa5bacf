/* PaperDisturbance's law: plant/disturbance.py, d1(t) and d2(t) times scale, in the Python
 * operation order. No state. */
#include <math.h>
#include <stdio.h>

#include "model_vars.h"
#include "qt_model.h"

QT_DEFINE_STATELESS

int QT_FN(outputs)(QtCtx *c, double t, double *y)
{
    const double w = 0.1 * 3.141592653589793; /* _W = 0.1 * math.pi */
    const double scale = c->r[VR_scale];
    const double arg = w * t;
    if (isinf(arg)) { /* Python's math.sin raises here */
        snprintf(c->why, c->nwhy, "math domain error");
        return QT_FAIL;
    }
    double s, co;
    qt_cossin(QT_CTX_MEMO(c), arg, &co, &s); /* the batched runner's memo: one t, every world */
    y[0] = scale * 0.1 * s;
    y[1] = scale * 0.1 * co;
    y[2] = scale * 0.1 * co;
    y[3] = scale * (0.3 * s + 0.1);
    y[4] = scale * (0.4 * co + 0.1);
    y[5] = scale * (0.5 * s + 0.2);
    return QT_OK;
}

QT_DEFINE_INFO;
