/* A C stand-in for one component's fmi2DoStep (tests/fmus/test_kernel.py), compiled by the test.
 *
 * It passes every call to the real fmi2DoStep, except that it answers fmi2Discard, without
 * stepping, `times` times to the step from t_fail (whatever its size), and fmi2Warning after
 * the step from t_warn (the step is made). It is compiled code, so the master's stepping
 * kernel calls it (the kernel refuses Python callables), and the Python loop calls the same
 * function: both routes see the same statuses. One stand-in per process.
 */
#include <math.h>

#include "fmi2FunctionTypes.h"

static fmi2DoStepTYPE *real = 0;
static double t_fail = -1.0, t_warn = -1.0;
static int left = 0;
static long calls = 0;

void stand_in_arm(fmi2DoStepTYPE *fn, double fail_at, int times, double warn_at)
{
    real = fn;
    t_fail = fail_at;
    left = times;
    t_warn = warn_at;
    calls = 0;
}

long stand_in_calls(void) { return calls; }

fmi2Status stand_in_do_step(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean flag)
{
    fmi2Status status;
    calls++;
    if (left > 0 && fabs(t - t_fail) < 1e-12) {
        left--;
        return fmi2Discard;
    }
    status = real(c, t, h, flag);
    if (status == fmi2OK && fabs(t - t_warn) < 1e-12)
        return fmi2Warning;
    return status;
}
