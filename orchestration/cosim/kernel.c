/* quadtrack's stepping kernel: the master's fixed-step exchange, in C.
 *
 * The master (cosim/master.py) flattens one communication step into three tables of raw FMI
 * calls, in the order of its scheme (Gauss-Seidel or Jacobi): the reads (fmi2GetReal of each
 * component's outputs into the output vector y, with Gauss-Seidel's early fmi2SetReal of a
 * feedthrough component's inputs), the remaining sets (fmi2SetReal, each gathering its values
 * from y first) and the steps (fmi2DoStep). cosim/kernel.py builds these tables from the
 * master's Call and Step records; this file runs them for a chunk of steps, exactly as the
 * Python loop of Cosimulation.run does:
 *
 *   for each step i:   READ    every call of the read table at t_i
 *                      RECORD  the row (t_i, y) if i % every == 0 or i is the last point
 *                      CHECK   the end of the run (i == n), then the stop flag
 *                      SET     every call of the set table at t_i
 *                      STEP    fmi2DoStep(t_i, h) of every component
 *
 * with t_i = t0 + (k0 + i) * h (an integer count: no accumulated rounding) and t_n = the stop
 * time. A multi-rate system (cosim/schedule.py) gives each call and step its component's rate
 * multiple `every`: it is made only at the base steps k = k0 + i with k % every == 0, and a
 * step then covers h * every (the Python loop's product); the other components hold. The same calls with the same values in the same order: a run through the kernel and
 * one through the Python loop give the same records bit for bit.
 *
 * It returns to Python at the end of a chunk (a position the caller asks for: a checkpoint,
 * an input-file step, a progress report), at the first status other than fmi2OK (the caller
 * handles it as the Python loop does and resumes after the call, or retries a Discard, or
 * stops), when the stop flag is set, and at the end of the run. Where it stopped is in the
 * cursor of struct qt_run (step, phase, call), from which a later call resumes.
 *
 * The GIL: kernel.py calls qt_kernel_run through ctypes.CDLL, so with the GIL released, and
 * the tables hold the FMUs' own C entry points. A pythonfmu FMU takes the GIL itself for its
 * Python code (PyGILState_Ensure); a native FMU runs without it. Log messages reach the
 * master's logger callback, a ctypes callback that takes the GIL itself too.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include "fmi2FunctionTypes.h"

#if defined(__GNUC__)
#define QT_EXPORT __attribute__((visibility("default")))
#else
#define QT_EXPORT
#endif

/* The layout of the structs below: kernel.py refuses a library of another version. */
#define QT_KERNEL_ABI 2

#ifndef QT_KERNEL_SOURCE
#define QT_KERNEL_SOURCE "unknown"
#endif

/* one fmi2GetReal or fmi2SetReal (the same signature, up to const) */
typedef fmi2Status qt_real_fn(fmi2Component, const fmi2ValueReference[], size_t, fmi2Real[]);

typedef struct {
    qt_real_fn *fn;
    fmi2Component c;
    const fmi2ValueReference *vrs;
    size_t n;
    fmi2Real *buf;          /* a get writes here (into y); a set sends it */
    const int64_t *src;     /* a set gathers buf[m] = y[src[m]] first; NULL for a get */
    int64_t every;          /* made at the base steps k % every == 0 only (its rate) */
} qt_call;

typedef struct {
    fmi2DoStepTYPE *fn;
    fmi2Component c;
    int64_t every;          /* steps over h * every at the base steps k % every == 0 only */
} qt_step;

/* the phases of one step, in order; a position is step * QT_PHASES + phase */
enum { QT_READ = 0, QT_RECORD = 1, QT_CHECK = 2, QT_SET = 3, QT_STEP = 4, QT_PHASES = 5 };

/* what qt_kernel_run returns */
enum {
    QT_DONE = 0,    /* the last point is read and recorded */
    QT_PAUSE = 1,   /* the cursor reached the position asked for */
    QT_STATUS = 2,  /* the call at the cursor answered `status` (not fmi2OK) */
    QT_STOP = 3,    /* the stop flag was set (cursor at CHECK of the step where it stops) */
    QT_FULL = 4     /* a row would not fit in the record (a caller's bug) */
};

typedef struct {
    /* the tables */
    const qt_call *reads;
    int64_t n_reads;
    const qt_call *sets;
    int64_t n_sets;
    const qt_step *steps;
    int64_t n_steps_fmu;
    double *y;              /* the output vector (every output of the system) */
    int64_t n_y;
    /* the record: n_rows rows of n_cols doubles, time first, then y or y[rec] */
    double *rows;
    int64_t n_rows;
    int64_t n_cols;
    const int64_t *rec;     /* NULL: every output, in y order */
    /* the time grid */
    double t0;              /* the start time of the Cosimulation (s) */
    double h;               /* the communication step (s) */
    double stop_time;       /* the label of the last point (s) */
    int64_t k0;             /* the step count of this run's first point */
    int64_t n;              /* the steps of this run: points 0 .. n */
    int64_t every;          /* record each `every` steps (and the last point) */
    const volatile int *stop;  /* the stop flag (nonzero: stop); NULL: none */
    /* the cursor: where the next call starts, and the rows recorded */
    int64_t i;
    int64_t phase;
    int64_t j;
    int64_t r;
    /* the status of the call at the cursor after QT_STATUS */
    int64_t status;
} qt_run;

QT_EXPORT int qt_kernel_abi(void) { return QT_KERNEL_ABI; }

QT_EXPORT const char *qt_kernel_source(void) { return QT_KERNEL_SOURCE; }

QT_EXPORT size_t qt_kernel_run_size(void) { return sizeof(qt_run); }

static double point_time(const qt_run *run, int64_t i)
{
    /* as the Python loop: t0 + k * h with k an integer, the last point labelled stop_time */
    return i < run->n ? run->t0 + (double)(run->k0 + i) * run->h : run->stop_time;
}

static void record(qt_run *run, double t)
{
    double *row = run->rows + run->r * run->n_cols;
    int64_t m, width = run->n_cols - 1;
    row[0] = t;
    if (run->rec == NULL) {
        memcpy(row + 1, run->y, (size_t)width * sizeof(double));
    } else {
        for (m = 0; m < width; m++)
            row[1 + m] = run->y[run->rec[m]];
    }
    run->r++;
}

/* the calls of one table from call j on at base step k; the index of a call that did not
 * answer OK, or -1 */
static int64_t call_table(const qt_call *calls, int64_t count, int64_t j, const double *y,
                          int64_t k, fmi2Status *status)
{
    for (; j < count; j++) {
        const qt_call *call = &calls[j];
        if (call->every != 1 && k % call->every != 0)
            continue;  /* not this component's step: it holds */
        if (call->src != NULL) {
            size_t m;
            for (m = 0; m < call->n; m++)
                call->buf[m] = y[call->src[m]];
        }
        *status = call->fn(call->c, call->vrs, call->n, call->buf);
        if (*status != fmi2OK)
            return j;
    }
    return -1;
}

/* Run from the cursor until the position `until` (step * QT_PHASES + phase; -1: none) is
 * entered, a call answers other than fmi2OK, the stop flag is set, or the run ends. The
 * position the cursor starts at never pauses: a caller resumes from where it paused. */
QT_EXPORT int qt_kernel_run(qt_run *run, int64_t until)
{
    int64_t i = run->i, phase = run->phase, j = run->j;
    int first = 1;
    int result;
    for (;;) {
        double t = point_time(run, i);
        if (!first && j == 0 && i * QT_PHASES + phase == until) {
            result = QT_PAUSE;
            break;
        }
        first = 0;
        if (phase == QT_READ) {
            fmi2Status status;
            int64_t bad = call_table(run->reads, run->n_reads, j, run->y, run->k0 + i,
                                     &status);
            if (bad >= 0) {
                j = bad;
                run->status = status;
                result = QT_STATUS;
                break;
            }
            phase = QT_RECORD;
            j = 0;
        } else if (phase == QT_RECORD) {
            if (i % run->every == 0 || i == run->n) {
                if (run->r >= run->n_rows) {
                    result = QT_FULL;
                    break;
                }
                record(run, t);
            }
            phase = QT_CHECK;
        } else if (phase == QT_CHECK) {
            if (i == run->n) {
                result = QT_DONE;
                break;
            }
            if (run->stop != NULL && *run->stop) {
                result = QT_STOP;
                break;
            }
            phase = QT_SET;
        } else if (phase == QT_SET) {
            fmi2Status status;
            int64_t bad = call_table(run->sets, run->n_sets, j, run->y, run->k0 + i,
                                     &status);
            if (bad >= 0) {
                j = bad;
                run->status = status;
                result = QT_STATUS;
                break;
            }
            phase = QT_STEP;
            j = 0;
        } else { /* QT_STEP */
            fmi2Status status = fmi2OK;
            for (; j < run->n_steps_fmu; j++) {
                const qt_step *step = &run->steps[j];
                if (step->every == 1) {
                    status = step->fn(step->c, t, run->h, fmi2True);
                } else if ((run->k0 + i) % step->every == 0) {
                    status = step->fn(step->c, t, run->h * (double)step->every, fmi2True);
                } else {
                    continue;
                }
                if (status != fmi2OK)
                    break;
            }
            if (status != fmi2OK) {
                run->status = status;
                result = QT_STATUS;
                break;
            }
            i++;
            phase = QT_READ;
            j = 0;
        }
    }
    run->i = i;
    run->phase = phase;
    run->j = j;
    return result;
}
