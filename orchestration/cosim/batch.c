/* The batched runner (orchestration/cosim/batch.py): many worlds (parameter sets) of one system
 * stepped in C, linking the twins' model files directly (fmus/native/, as floor.c does), with
 * no FMI call: each block is stepped as its twin's core (fmus/native/qt_glue.h) answers the
 * master's calls, so a world's record equals the master's bit for bit.
 *
 * What of the glue a master-driven run goes through is mirrored here, call for call:
 *   - a controller's outputs are computed when read and its inputs changed (cache_valid),
 *     provisionally before its first step (the state put back after computing);
 *   - fmi2DoStep kind by kind: the plant's RK4 then its outputs at t + h; a controller computes
 *     its outputs at t first if its inputs changed since they were read, then advances; a
 *     source computes its outputs at t + h; each block's time is the end of its last step;
 *   - the master's schedule (orchestration/cosim/schedule.py): Gauss-Seidel sets a
 *     controller's inputs just before reading it, in causal order; Jacobi reads every block
 *     first; the other inputs are set after the record; then every block steps, in order;
 *   - its initialization (master._initialize, _propagate with everything).
 * A world whose run would leave the glue's OK/Warning path anywhere (a parameter set the model
 * refuses, a Discard, an Error, a non-finite output) is stopped at once and marked for the FMU
 * path (QB_HANDED): the master then runs it and gives its outcome, failure and message
 * included. Worlds are independent; `threads` POSIX threads share them (ctypes releases the
 * GIL for the whole call).
 */
#define _POSIX_C_SOURCE 200809L
#define QT_PREFIX batch_unused /* qt_model.h declares the functions of one model per file */
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qt_linked.h"

DECLARE(plant)
DECLARE(target)
DECLARE(disturbance)
DECLARE(apfpc)
DECLARE(stsm)
DECLARE(smc2)
DECLARE(sensor)
DECLARE(estimator)

static const Model MODELS[] = {MODEL(plant), MODEL(target), MODEL(disturbance), MODEL(apfpc),
                               MODEL(stsm), MODEL(smc2), MODEL(sensor), MODEL(estimator)};
#define NMODELS ((int64_t)(sizeof MODELS / sizeof MODELS[0]))
#define MAXOUT 64

/* What batch.py reads back per world. */
enum { QB_OK = 0, QB_HANDED = 1, QB_STOPPED = 2 };

/* The layout of batch.py's QbRun (QT_BATCH_ABI). */
#define QT_BATCH_ABI 1
typedef struct {
    int64_t nb;               /* blocks, in the system's causal order */
    const int64_t *model;     /* nb: index into MODELS */
    const int64_t *nx;        /* nb: doubles of each block's internal state */
    const int64_t *r_off;     /* nb + 1: where each block's values start in a world's r0 */
    const int64_t *in_off;    /* nb + 1: each block's connected inputs in in_dst/in_src */
    const int64_t *in_dst;    /* the input's index in the block's values */
    const int64_t *in_src;    /* the column of the output vector it is set from */
    const int64_t *out_off;   /* nb + 1: each block's outputs, consecutive in the output vector */
    const int64_t *out_r;     /* the output's index in the block's values */
    int64_t ny;               /* the output vector's length */
    int64_t jacobi;           /* 0: Gauss-Seidel, 1: Jacobi */
    const int64_t *rec;       /* nrec recorded columns of the output vector */
    int64_t nrec;
    double t0, h, stop_time;  /* s */
    int64_t n, every, n_rows; /* steps, a row each `every` steps and the last */
    int64_t nworlds;
    const double *r0;         /* nworlds x r_off[nb]: every block's values before the run */
    double *rows;             /* nworlds x n_rows x (1 + nrec) */
    int64_t *status;          /* nworlds: QB_* */
    int64_t *at_step;         /* nworlds: the step a handed-back world stopped at */
    int64_t *warnings;        /* nworlds: steps a controller made with a warning */
    int64_t threads;
    volatile int *stop;       /* nonzero: stop between two steps (StopRequest.flag) */
} QbRun;

/* A block of one world. The model's static information is copied in (kind, layout), so
 * that the hot loop reads it from the block itself rather than through two pointers. */
typedef struct {
    const Model *m;
    double *r, *x, *scratch;
    size_t xbytes;
    char why[400];
    QtCtx c;
    double time;
    int kind, out_first, nout, in_first, nin;
    int nin_connected; /* inputs set from the output vector */
    int early;     /* a Gauss-Seidel controller with connected inputs: set just before read */
    int built, stepped, cache_valid;
    int fresh;     /* its outputs changed since they were copied into the output vector */
    int out_contig; /* its outputs are its values out_first.. in order: copied by memcpy */
    /* its inputs checked finite at each compute and step, as the glue checks them; 0 when
     * the world's inputs and outputs were all finite at its start (see run_world) */
    int check_inputs;
} Block;

/* all_finite(): 1 if no value of v[0..n) is inf or NaN (the glue's checks). */
static int all_finite(const double *v, int n)
{
    int k;
    for (k = 0; k < n; k++)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* store(): finite outputs copied; 0 if any is not finite (the glue's Error). */
static int store(Block *b, const double *y)
{
    if (!all_finite(y, b->nout)) return 0;
    memcpy(b->r + b->out_first, y, (size_t)b->nout * sizeof *y);
    b->fresh = 1;
    return 1;
}

static int inputs_finite(const Block *b)
{
    return all_finite(b->r + b->in_first, b->nin);
}

/* compute(): a controller's inputs checked, then the model's outputs at t. */
static int compute(Block *b, double t, double *y)
{
    if (b->kind == QT_CONTROLLER && b->check_inputs && !inputs_finite(b)) return QT_FAIL;
    return b->m->outputs(&b->c, t, y);
}

/* ensure_model(): prepare and reset once; 0 if the parameters give no model. */
static int ensure_model(Block *b)
{
    if (b->built) return 1;
    if (b->m->prepare(&b->c) != QT_OK) return 0;
    b->m->reset(&b->c);
    b->built = 1;
    return 1;
}

/* refresh_outputs(provisional, quiet = 0): 0 where the glue would go to Error. */
static int refresh(Block *b, int provisional)
{
    double y[MAXOUT];
    int rc;
    if (!ensure_model(b)) return 0;
    if (provisional && b->kind == QT_CONTROLLER) {
        memcpy(b->scratch, b->x, b->xbytes);
        rc = compute(b, b->time, y);
        memcpy(b->x, b->scratch, b->xbytes);
    } else {
        rc = compute(b, b->time, y);
        if (rc == QT_OK) b->cache_valid = 1;
    }
    if (rc != QT_OK) return provisional; /* provisional failures are silent */
    return store(b, y);
}

/* get_values of the block's outputs into the output vector; 0 on the glue's Error. The
 * copy is skipped where the outputs are the ones copied last (the same values). */
static int get(Block *b, int outputs_stale, double *Y, const int64_t *out_r, int64_t o0,
               int64_t o1)
{
    int64_t o;
    if (outputs_stale || (!b->cache_valid && b->kind == QT_CONTROLLER))
        if (!refresh(b, !b->stepped)) return 0;
    if (!b->fresh) return 1;
    if (b->out_contig) memcpy(Y + o0, b->r + out_r[o0], (size_t)(o1 - o0) * sizeof *Y);
    else
        for (o = o0; o < o1; o++) Y[o] = b->r[out_r[o]];
    b->fresh = 0;
    return 1;
}

static void set(Block *b, const double *Y, const QbRun *p, int64_t i)
{
    int64_t k;
    for (k = p->in_off[i]; k < p->in_off[i + 1]; k++) b->r[p->in_dst[k]] = Y[p->in_src[k]];
    b->cache_valid = 0;
}

/* do_step(t, h): QT_OK, QT_NOTE (made, with a warning), or QT_FAIL (anything the master does
 * not pass: Discard or Error). */
static int do_step(Block *b, double t, double h)
{
    double y[MAXOUT];
    const int kind = b->kind;
    int rc, status = QT_OK;
    if (!ensure_model(b)) return QT_FAIL;
    if (kind == QT_PLANT) {
        if (b->check_inputs && !inputs_finite(b)) return QT_FAIL;
        if (b->m->advance(&b->c, t, h) == QT_DIVERGED) return QT_FAIL;
        b->m->outputs(&b->c, t + h, y);
    } else if (kind == QT_CONTROLLER) {
        if (!b->cache_valid) {
            if (compute(b, t, y) != QT_OK || !store(b, y)) return QT_FAIL;
        }
        rc = b->m->advance(&b->c, t, h);
        if (rc == QT_NOTE) status = QT_NOTE;
        else if (rc != QT_OK) return QT_FAIL;
    } else if (b->m->outputs(&b->c, t + h, y) != QT_OK) {
        return QT_FAIL;
    }
    b->stepped = 1;
    b->time = t + h;
    b->cache_valid = 0;
    if (kind != QT_CONTROLLER && !store(b, y)) return QT_FAIL;
    return status;
}

/* One world from its values r0 to the end, recording into rows; QB_*. */
static int run_world(const QbRun *p, Block *b, double *r, double *Y, const double *r0,
                     double *rows, int64_t *at_step, int64_t *warnings)
{
    const int64_t nb = p->nb, ncol = 1 + p->nrec;
    int64_t i, j, k, due, row = 0;
    int finite = 1;
    memcpy(r, r0, (size_t)p->r_off[nb] * sizeof *r);
    memset(Y, 0, (size_t)p->ny * sizeof *Y);
    *at_step = 0;
    *warnings = 0;
    for (i = 0; i < nb; i++) {
        memset(b[i].x, 0, b[i].xbytes);
        b[i].r = r + p->r_off[i];
        b[i].c.r = b[i].r;
        b[i].time = p->t0;
        b[i].built = b[i].stepped = b[i].cache_valid = 0;
        b[i].fresh = 1;
        finite = finite && inputs_finite(&b[i]) && all_finite(b[i].r + b[i].out_first, b[i].nout);
    }
    /* Every input is then finite at every step: an input is its start value or is set from
     * the output vector, whose values are start values of outputs or outputs store() found
     * finite; so the glue's checks of the inputs cannot fail and are skipped. */
    for (i = 0; i < nb; i++) b[i].check_inputs = !finite;
    /* initialization: one causal pass setting every input, then the other inputs again,
     * then fmi2ExitInitializationMode's refresh of every block (master._initialize) */
    for (i = 0; i < nb; i++) {
        if (p->in_off[i + 1] > p->in_off[i]) set(&b[i], Y, p, i);
        if (!get(&b[i], 1, Y, p->out_r, p->out_off[i], p->out_off[i + 1])) return QB_HANDED;
    }
    for (i = 0; i < nb; i++)
        if (b[i].kind != QT_CONTROLLER && p->in_off[i + 1] > p->in_off[i]) set(&b[i], Y, p, i);
    for (i = 0; i < nb; i++)
        if (!refresh(&b[i], 1)) return QB_HANDED;
    for (k = 0, due = 0; k <= p->n; k++, due--) {
        const double t = k < p->n ? p->t0 + (double)k * p->h : p->stop_time;
        *at_step = k;
        for (i = 0; i < nb; i++) { /* the reads at t, with Gauss-Seidel's early inputs */
            if (b[i].early) set(&b[i], Y, p, i);
            if (!get(&b[i], 0, Y, p->out_r, p->out_off[i], p->out_off[i + 1])) return QB_HANDED;
        }
        if (due == 0 || k == p->n) { /* a row each `every` steps (k % every == 0), and the last */
            double *out = rows + row * ncol;
            out[0] = t;
            for (j = 0; j < p->nrec; j++) out[1 + j] = Y[p->rec[j]];
            row++;
            if (due == 0) due = p->every;
        }
        if (k == p->n) break;
        if (p->stop && *p->stop) return QB_STOPPED;
        for (i = 0; i < nb; i++) /* the other inputs */
            if (!b[i].early && b[i].nin_connected) set(&b[i], Y, p, i);
        for (i = 0; i < nb; i++) {
            const int rc = do_step(&b[i], t, p->h);
            if (rc == QT_NOTE) ++*warnings;
            else if (rc != QT_OK) return QB_HANDED;
        }
    }
    return QB_OK;
}

typedef struct {
    const QbRun *p;
    int64_t *next;
    pthread_mutex_t *lock;
    int failed;
} Worker;

static void *work(void *arg)
{
    Worker *w = arg;
    const QbRun *p = w->p;
    const int64_t nb = p->nb;
    Block *b = calloc((size_t)nb, sizeof *b);
    double *r = malloc((size_t)p->r_off[nb] * sizeof *r + 1);
    double *Y = malloc((size_t)p->ny * sizeof *Y + 1);
    int64_t i, k, world;
    int ok = b && r && Y;
    for (i = 0; ok && i < nb; i++) {
        b[i].m = &MODELS[p->model[i]];
        b[i].kind = b[i].m->info->kind;
        b[i].out_first = b[i].m->info->output_first;
        b[i].nout = b[i].m->info->noutputs;
        b[i].in_first = b[i].m->info->input_first;
        b[i].nin = b[i].m->info->ninputs;
        b[i].nin_connected = p->in_off[i + 1] > p->in_off[i];
        b[i].early = !p->jacobi && b[i].kind == QT_CONTROLLER && b[i].nin_connected;
        b[i].out_contig = 1;
        for (k = p->out_off[i]; k < p->out_off[i + 1]; k++)
            b[i].out_contig &= p->out_r[k] == p->out_r[p->out_off[i]] + (k - p->out_off[i]);
        b[i].xbytes = (size_t)(p->nx[i] > QT_MAXNX ? p->nx[i] : QT_MAXNX) * sizeof(double);
        b[i].x = calloc(1, b[i].xbytes);
        b[i].scratch = malloc(b[i].xbytes);
        ok = b[i].x && b[i].scratch;
        b[i].c.x = b[i].x;
        b[i].c.why = b[i].why;
        b[i].c.nwhy = sizeof b[i].why;
    }
    while (ok) {
        pthread_mutex_lock(w->lock);
        world = (*w->next)++;
        pthread_mutex_unlock(w->lock);
        if (world >= p->nworlds) break;
        if (p->stop && *p->stop) {
            p->status[world] = QB_STOPPED;
            continue;
        }
        p->status[world] = run_world(p, b, r, Y, p->r0 + world * p->r_off[nb],
                                     p->rows + world * p->n_rows * (1 + p->nrec),
                                     p->at_step + world, p->warnings + world);
    }
    w->failed = !ok;
    for (i = 0; b && i < nb; i++) {
        free(b[i].x);
        free(b[i].scratch);
    }
    free(b);
    free(r);
    free(Y);
    return NULL;
}

__attribute__((visibility("default"))) int qt_batch_abi(void) { return QT_BATCH_ABI; }

__attribute__((visibility("default"))) const char *qt_batch_source(void)
{
    return QT_BATCH_SOURCE;
}

/* The model prefixes in MODELS order, comma-separated: batch.py's indices. */
__attribute__((visibility("default"))) const char *qt_batch_models(void)
{
    return "plant,target,disturbance,apfpc,stsm,smc2,sensor,estimator";
}

/* The number of doubles of each model's values (QtInfo.nvr), or -1 for a bad index. */
__attribute__((visibility("default"))) int qt_batch_nvr(int64_t model)
{
    return model >= 0 && model < NMODELS ? MODELS[model].info->nvr : -1;
}

/* Run every world of p; 0, or -1 without memory or a thread (nothing usable then). */
__attribute__((visibility("default"))) int qt_batch_run(const QbRun *p)
{
    int64_t next = 0, i, nt = p->threads < 1 ? 1 : p->threads;
    pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
    Worker *w;
    pthread_t *tid;
    int failed = 0;
    for (i = 0; i < p->nb; i++) {
        const QtInfo *in;
        if (p->model[i] < 0 || p->model[i] >= NMODELS) return -1;
        in = MODELS[p->model[i]].info;
        if (in->noutputs > MAXOUT) return -1;
    }
    if (nt > p->nworlds) nt = p->nworlds > 0 ? p->nworlds : 1;
    w = calloc((size_t)nt, sizeof *w);
    tid = calloc((size_t)nt, sizeof *tid);
    if (!w || !tid) {
        free(w);
        free(tid);
        return -1;
    }
    for (i = 0; i < nt; i++) {
        w[i].p = p;
        w[i].next = &next;
        w[i].lock = &lock;
    }
    if (nt == 1) {
        work(&w[0]);
        failed = w[0].failed;
    } else {
        int64_t started = 0;
        for (i = 0; i < nt; i++)
            if (pthread_create(&tid[i], NULL, work, &w[i]) == 0) started++;
            else break;
        if (started == 0) work(&w[0]);
        for (i = 0; i < started; i++) pthread_join(tid[i], NULL);
        for (i = 0; i < (started ? started : 1); i++) failed |= w[i].failed;
    }
    free(w);
    free(tid);
    return failed ? -1 : 0;
}
