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
 *
 * Lanes: a thread takes QT_LANES worlds at a time (a lane group) and steps them in lockstep,
 * each through the same per-block sequence as one alone (world_start, group_reads,
 * world_steps); only the plant's RK4 is made for the group at once, between the reads and the
 * steps, by plant_advance_lanes (fmus/native/plant.c: the scalar step's own arithmetic,
 * plant_rk4.h, on a vector of worlds). That is the same step as the one do_step would make:
 * the plant's advance reads its own state and inputs only, which nothing between the reads
 * and its do_step changes. A world whose plant cannot share lanes (the rotor model, its
 * inputs checked, another key of flags) is advanced alone; a world that stops (handed back,
 * stopped) leaves the group and the others go on.
 */
#define _POSIX_C_SOURCE 200809L
#define QT_PREFIX batch_unused /* qt_model.h declares the functions of one model per file */
#include <pthread.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qt_linked.h"

#ifndef QT_LANES
#error "build with -DQT_LANES=W (batch.py's flags(): the worlds of a lane group)"
#endif

DECLARE(plant)
DECLARE(target)
DECLARE(disturbance)
DECLARE(apfpc)
DECLARE(stsm)
DECLARE(smc2)
DECLARE(sensor)
DECLARE(estimator)
int plant_lane_key(const QtCtx *c);
void plant_advance_lanes(QtCtx *const *c, int n, double h, int *rc);
void stsm_outputs_lanes(QtCtx *const *c, int n, double *const *y);
void stsm_advance_lanes(QtCtx *const *c, int n, double h, int *rc);

static const Model MODELS[] = {MODEL(plant), MODEL(target), MODEL(disturbance), MODEL(apfpc),
                               MODEL(stsm), MODEL(smc2), MODEL(sensor), MODEL(estimator)};
#define NMODELS ((int64_t)(sizeof MODELS / sizeof MODELS[0]))

/* A model's functions over the lanes of a group (NULL: none; the model file's QT_LANES part):
 * outputs(c, n, y) makes the n worlds' outputs as outputs() does, each QT_OK; advance(c, n,
 * h, rc) advances them as advance() does, rc[i] its result. finite: a plant's outputs after
 * a lane advance that succeeded are finite when its inputs are (the model file says why), so
 * do_step does not test them. */
typedef struct {
    void (*outputs)(QtCtx *const *c, int n, double *const *y);
    void (*advance)(QtCtx *const *c, int n, double h, int *rc);
    int finite;
} LaneModel;

/* in MODELS' order */
static const LaneModel LANE_MODELS[] = {
    {NULL, plant_advance_lanes, 1}, {NULL, NULL, 0}, {NULL, NULL, 0}, {NULL, NULL, 0},
    {stsm_outputs_lanes, stsm_advance_lanes, 0}, {NULL, NULL, 0}, {NULL, NULL, 0},
    {NULL, NULL, 0}};
_Static_assert(sizeof LANE_MODELS / sizeof LANE_MODELS[0] == sizeof MODELS / sizeof MODELS[0],
               "a LANE_MODELS row for each model");
#define MAXOUT 64

/* What batch.py reads back per world. */
enum { QB_OK = 0, QB_HANDED = 1, QB_STOPPED = 2 };

/* The layout of batch.py's QbRun (QT_BATCH_ABI). */
#define QT_BATCH_ABI 2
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
    int64_t lanes;            /* 1: one world at a time, the plant stepped alone; else groups
                                 of QT_LANES worlds */
} QbRun;

/* n consecutive inputs of a block, from its input `dst` on, set from n consecutive values
 * from `src` on: another block's outputs in the world's values, or the output vector's. */
typedef struct {
    const double *src;
    int dst, n;
    int direct; /* src is in the world's values (else the output vector) */
} Run;

/* A block of one world. The model's static information is copied in (kind, layout), so
 * that the hot loop reads it from the block itself rather than through two pointers. */
typedef struct {
    const Model *m;
    const LaneModel *lm;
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
    /* its outputs are copied into the output vector when got: a Gauss-Seidel controller
     * earlier in the order (or itself) reads them from there before this block is got at a
     * step (world_alloc); no other block's are read from there */
    int keep_y;
    /* its read at a step does something: it is a controller (get() may compute its outputs)
     * or keeps the output vector; another block's get() at a step is nothing */
    int read;
    /* its inputs checked finite at each compute and step, as the glue checks them; 0 when
     * the world's inputs and outputs were all finite at its start (see run_world) */
    int check_inputs;
    /* its advance over the coming step, made for a lane group (the advance's result), or -1:
     * do_step makes it */
    int lane_rc;
    /* once built: worlds of one key >= 0 share lanes (the plant's plant_lane_key(), 0 for
     * another model with lanes); -1: it steps alone */
    int key;
    /* its connections (in_off..) as runs: set early (before the reads of the step are over,
     * runs_of()) and late (after them) */
    int nearly, nlate;
    Run *run_early, *run_late;
} Block;

/* all_finite(): 1 if no value of v[0..n) is inf or NaN (the glue's checks). */
static int all_finite(const double *v, int n)
{
    int k;
    for (k = 0; k < n; k++)
        if (!isfinite(v[k])) return 0;
    return 1;
}

/* the glue of the hot loop, inlined into it: a call each costs about as much as its body */
#define QB_HOT inline __attribute__((always_inline))

#define QT_EXP 0x7ff0000000000000ULL /* a double's exponent bits */
typedef uint64_t qb_u2 __attribute__((vector_size(16)));

/* copy(): n doubles from `from` to `to` (not overlapping), four at a time: the few values of a
 * run of a block's inputs or a block's outputs, without a call of memcpy (which costs more
 * for so few). */
static QB_HOT void copy(double *to, const double *from, int n)
{
    int k;
    for (k = 0; k + 4 <= n; k += 4) memcpy(to + k, from + k, 4 * sizeof *to);
    if (k + 2 <= n) {
        memcpy(to + k, from + k, 2 * sizeof *to);
        k += 2;
    }
    if (k < n) to[k] = from[k];
}

/* stored(): 0 if any of the outputs the model wrote into the block's values is not finite
 * (the glue's Error), and marks them fresh. The test is on the bits, two at a time and without
 * a branch per value: a value is inf or NaN when its exponent bits are all ones, i.e. when
 * adding 1 to the exponent carries into the sign bit. A world whose test fails is handed back
 * at once, so the values it wrote are never read. Measured: docs/native.md. */
static QB_HOT int stored(Block *b)
{
    const double *v = b->r + b->out_first;
    const int n = b->nout;
    qb_u2 two, carry2 = {0, 0};
    uint64_t bits, carry = 0;
    int k;
    for (k = 0; k + 2 <= n; k += 2) { /* two at a time: a vector of SSE2 */
        memcpy(&two, v + k, sizeof two);
        carry2 |= (two & QT_EXP) + (1ULL << 52);
    }
    for (; k < n; k++) {
        memcpy(&bits, v + k, sizeof bits);
        carry |= (bits & QT_EXP) + (1ULL << 52);
    }
    b->fresh = 1;
    return !((carry | carry2[0] | carry2[1]) >> 63);
}

/* out(): where the model writes the block's outputs: its values, directly (a failed call or
 * test hands the world back, so what it wrote is never read) */
static QB_HOT double *out(const Block *b) { return b->r + b->out_first; }

static int inputs_finite(const Block *b)
{
    return all_finite(b->r + b->in_first, b->nin);
}

/* compute(): a controller's inputs checked, then the model's outputs at t. */
static QB_HOT int compute(Block *b, double t, double *y)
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

/* refresh_outputs(provisional, quiet = 0): 0 where the glue would go to Error. A provisional
 * failure is silent and leaves the outputs as they were: they are made aside (y) first. */
static QB_HOT int refresh(Block *b, int provisional)
{
    double y[MAXOUT];
    int rc;
    if (!ensure_model(b)) return 0;
    if (!provisional) {
        rc = compute(b, b->time, out(b));
        if (rc != QT_OK) return 0;
        b->cache_valid = 1;
        return stored(b);
    }
    if (b->kind == QT_CONTROLLER) {
        memcpy(b->scratch, b->x, b->xbytes);
        rc = compute(b, b->time, y);
        memcpy(b->x, b->scratch, b->xbytes);
    } else {
        rc = compute(b, b->time, y);
        if (rc == QT_OK) b->cache_valid = 1;
    }
    if (rc != QT_OK) return 1;
    memcpy(out(b), y, (size_t)b->nout * sizeof *y);
    return stored(b);
}

/* get_values of the block's outputs into the output vector; 0 on the glue's Error. Once got,
 * its outputs in its values are the ones the master's output vector holds until its next
 * step, so they are read from there (runs_of(), the record); the copy into the output vector
 * is made only for a block whose outputs are read before it is got (keep_y), and skipped
 * where they are the ones copied last (the same values). */
static QB_HOT int get(Block *b, int outputs_stale, double *Y, const int64_t *out_r, int64_t o0,
               int64_t o1)
{
    int64_t o;
    if (outputs_stale || (!b->cache_valid && b->kind == QT_CONTROLLER))
        if (!refresh(b, !b->stepped)) return 0;
    if (!b->fresh || !b->keep_y) return 1;
    if (b->out_contig) memcpy(Y + o0, b->r + out_r[o0], (size_t)(o1 - o0) * sizeof *Y);
    else
        for (o = o0; o < o1; o++) Y[o] = b->r[out_r[o]];
    b->fresh = 0;
    return 1;
}

/* set_values of the block's connected inputs from the output vector's values: its runs
 * (runs_of()), early (before every block was got at this step) or late (after). */
static QB_HOT void set(Block *b, int late)
{
    const Run *run = late ? b->run_late : b->run_early;
    const Run *const end = run + (late ? b->nlate : b->nearly);
    for (; run < end; run++) copy(b->r + run->dst, run->src, run->n);
    b->cache_valid = 0;
}

/* do_step(t, h): QT_OK, QT_NOTE (made, with a warning), or QT_FAIL (anything the master does
 * not pass: Discard or Error). */
static QB_HOT int do_step(Block *b, double t, double h)
{
    double *const y = out(b);
    const int kind = b->kind;
    int rc, status = QT_OK, finite = 0; /* finite: its outputs need no test */
    /* no ensure_model(): a running world's blocks were all built by world_start's first
     * pass (each get() refreshes, and a block without a model hands the world back) */
    if (kind == QT_PLANT) {
        if (b->lane_rc < 0) {
            if (b->check_inputs && !inputs_finite(b)) return QT_FAIL;
            if (b->m->advance(&b->c, t, h) == QT_DIVERGED) return QT_FAIL;
        } else { /* made for its group, its inputs finite (lanes_advance) */
            rc = b->lane_rc;
            b->lane_rc = -1;
            if (rc != QT_OK) return QT_FAIL;
            finite = b->lm->finite;
        }
        b->m->outputs(&b->c, t + h, y);
    } else if (kind == QT_CONTROLLER) {
        if (b->lane_rc >= 0) { /* made for its group: its outputs at t were valid */
            rc = b->lane_rc;
            b->lane_rc = -1;
        } else {
            if (!b->cache_valid) {
                if (compute(b, t, y) != QT_OK || !stored(b)) return QT_FAIL;
            }
            rc = b->m->advance(&b->c, t, h);
        }
        if (rc == QT_NOTE) status = QT_NOTE;
        else if (rc != QT_OK) return QT_FAIL;
    } else if (b->m->outputs(&b->c, t + h, y) != QT_OK) {
        return QT_FAIL;
    }
    b->stepped = 1;
    b->time = t + h;
    b->cache_valid = 0;
    if (finite) b->fresh = 1;
    else if (kind != QT_CONTROLLER && !stored(b)) return QT_FAIL;
    return status;
}

/* One world of a thread: its blocks, values and output vector, and where its results go. */
typedef struct {
    Block *b;
    double *r, *Y;
    double *rows;
    const double **rec; /* nrec: where the record reads each recorded column (runs_of()) */
    int nlate, *late;   /* the blocks whose inputs are set after the reads (not early) */
    int64_t world, *at_step, *warnings;
    int status; /* RUNNING or its QB_* */
} World;

enum { RUNNING = -1 };

/* world_start(): world `world`'s values from r0, then the master's initialization; RUNNING
 * or QB_HANDED. */
static int world_start(const QbRun *p, World *w, int64_t world)
{
    const int64_t nb = p->nb;
    Block *b = w->b;
    double *r = w->r, *Y = w->Y;
    int64_t i;
    int finite = 1;
    w->world = world;
    w->rows = p->rows + world * p->n_rows * (1 + p->nrec);
    w->at_step = p->at_step + world;
    w->warnings = p->warnings + world;
    memcpy(r, p->r0 + world * p->r_off[nb], (size_t)p->r_off[nb] * sizeof *r);
    memset(Y, 0, (size_t)p->ny * sizeof *Y);
    *w->at_step = 0;
    *w->warnings = 0;
    for (i = 0; i < nb; i++) {
        memset(b[i].x, 0, b[i].xbytes);
        b[i].r = r + p->r_off[i];
        b[i].c.r = b[i].r;
        b[i].time = p->t0;
        b[i].built = b[i].stepped = b[i].cache_valid = 0;
        b[i].fresh = 1;
        b[i].lane_rc = -1;
        finite = finite && inputs_finite(&b[i]) && all_finite(b[i].r + b[i].out_first, b[i].nout);
    }
    /* Every input is then finite at every step: an input is its start value or is set from
     * the output vector, whose values are start values of outputs or outputs stored() found
     * finite; so the glue's checks of the inputs cannot fail and are skipped. */
    for (i = 0; i < nb; i++) b[i].check_inputs = !finite;
    /* initialization: one causal pass setting every input, then the other inputs again,
     * then fmi2ExitInitializationMode's refresh of every block (master._initialize) */
    for (i = 0; i < nb; i++) {
        if (p->in_off[i + 1] > p->in_off[i]) set(&b[i], 0);
        if (!get(&b[i], 1, Y, p->out_r, p->out_off[i], p->out_off[i + 1])) return QB_HANDED;
    }
    for (i = 0; i < nb; i++)
        if (b[i].kind != QT_CONTROLLER && p->in_off[i + 1] > p->in_off[i]) set(&b[i], 1);
    for (i = 0; i < nb; i++)
        if (!refresh(&b[i], 1)) return QB_HANDED;
    for (i = 0; i < nb; i++) /* the flags it is keyed on are parameters: fixed from here on */
        b[i].key = b[i].m->advance == plant_advance ? plant_lane_key(&b[i].c)
                   : b[i].lm->advance || b[i].lm->outputs ? 0
                                                            : -1;
    return RUNNING;
}

/* lanes_outputs(): block i's outputs at t for the running worlds of a group that would
 * compute them when read (stepped, inputs changed, not checked), in lanes where its model has
 * them, and tested as refresh() tests them; a world whose test fails is handed back, as its
 * get() would hand it back. The others are left to get(). */
static void lanes_outputs(World *w, int nw, int64_t i, int *running)
{
    QtCtx *c[QT_LANES];
    Block *member[QT_LANES];
    double *yp[QT_LANES];
    int a, n = 0, k, world[QT_LANES];
    if (!w[0].b[i].lm->outputs) return;
    for (a = 0; a < nw; a++) {
        Block *b = &w[a].b[i];
        if (w[a].status == RUNNING && b->key >= 0 && b->built && b->stepped && !b->cache_valid
            && !b->check_inputs) {
            member[n] = b;
            world[n] = a;
            yp[n] = out(b);
            c[n++] = &b->c;
        }
    }
    if (n < 2) return; /* one world: its own scalar call costs less than the lanes' */
    w[0].b[i].lm->outputs(c, n, yp);
    for (k = 0; k < n; k++) {
        member[k]->cache_valid = 1;
        if (!stored(member[k])) {
            w[world[k]].status = QB_HANDED;
            --*running;
        }
    }
}

/* world_reads(): blocks i0.. 's reads at t of one world (with Gauss-Seidel's early inputs);
 * from the first on, its step k (*at_step). With i0 past the first block, that is the
 * remainder of the reads: then its record into row `row` (none if negative), and, unless it
 * is the last (`last`), the other inputs. RUNNING or QB_HANDED. */
static int world_reads(const QbRun *p, World *w, int64_t i0, int64_t i1, int64_t k, double t,
                       int64_t row, int last)
{
    Block *b = w->b;
    double *Y = w->Y;
    int64_t i, j;
    if (i0 == 0) *w->at_step = k;
    for (i = i0; i < i1; i++) {
        if (!b[i].read) continue;
        if (b[i].early) set(&b[i], 0);
        if (!get(&b[i], 0, Y, p->out_r, p->out_off[i], p->out_off[i + 1])) return QB_HANDED;
    }
    if (i1 < p->nb) return RUNNING;
    if (row >= 0) {
        double *out = w->rows + row * (1 + p->nrec);
        out[0] = t;
        for (j = 0; j < p->nrec; j++) out[1 + j] = *w->rec[j]; /* every block got */
    }
    if (last) return RUNNING;
    for (j = 0; j < w->nlate; j++) set(&b[w->late[j]], 1); /* the other inputs */
    return RUNNING;
}

/* group_reads(): step k's reads at t of a group's running worlds (world_reads). Each world
 * reads its blocks in order as alone; at a block with lanes (lanes_outputs) every world's
 * reads up to it are made first, then its early inputs, then its outputs for the group (the
 * worlds are independent, so only each world's own order matters). A world handed back
 * (QB_HANDED) reads nothing more; *running counts down. */
static void group_reads(const QbRun *p, World *w, int nw, int64_t k, double t, int64_t row,
                        int last, int lanes, int *running)
{
    int64_t i, i0 = 0;
    int a;
    for (i = 0; i <= p->nb; i++) {
        if (i < p->nb && (lanes == 1 || !w[0].b[i].lm->outputs)) continue;
        for (a = 0; a < nw; a++) /* blocks i0..i, and block i's early inputs */
            if (w[a].status == RUNNING) {
                if ((w[a].status = world_reads(p, &w[a], i0, i, k, t, row, last)) != RUNNING)
                    --*running;
                else if (i < p->nb && w[a].b[i].early)
                    set(&w[a].b[i], 0);
            }
        if (i == p->nb) break;
        lanes_outputs(w, nw, i, running);
        for (a = 0; a < nw; a++) /* its outputs got: the lanes' or its own */
            if (w[a].status == RUNNING
                && !get(&w[a].b[i], 0, w[a].Y, p->out_r, p->out_off[i], p->out_off[i + 1])) {
                w[a].status = QB_HANDED;
                --*running;
            }
        i0 = i + 1;
    }
}

/* world_steps(): every block's do_step over [t, t + h], in order; RUNNING or QB_HANDED. */
static int world_steps(const QbRun *p, World *w, double t)
{
    int64_t i;
    for (i = 0; i < p->nb; i++) {
        const int rc = do_step(&w->b[i], t, p->h);
        if (rc == QT_NOTE) ++*w->warnings;
        else if (rc != QT_OK) return QB_HANDED;
    }
    return RUNNING;
}

/* The advance of the running worlds of a group, for each block whose model has lanes: those
 * of one lane key together, leaving the others (key -1; a plant whose inputs are checked; a
 * controller whose outputs at t are not valid, which do_step computes first) to do_step. */
static void lanes_advance(const QbRun *p, World *w, int nw, double h)
{
    QtCtx *c[QT_LANES];
    Block *member[QT_LANES];
    int rc[QT_LANES], key[QT_LANES], done[QT_LANES];
    int64_t i;
    int a, n, l, k;
    for (i = 0; i < p->nb; i++) {
        const LaneModel *lm = w[0].b[i].lm;
        if (!lm->advance) continue;
        int one_key = 1; /* every world of the group ready, with one key: one call */
        for (a = 0; a < nw; a++) {
            const Block *pb = &w[a].b[i];
            const int ready = pb->kind == QT_CONTROLLER ? pb->cache_valid : !pb->check_inputs;
            key[a] = w[a].status == RUNNING && ready ? pb->key : -1;
            done[a] = key[a] < 0;
            one_key &= !done[a] && key[a] == key[0];
        }
        if (one_key) {
            for (a = 0; a < nw; a++) c[a] = &w[a].b[i].c;
            lm->advance(c, nw, h, rc);
            for (a = 0; a < nw; a++) w[a].b[i].lane_rc = rc[a];
            continue;
        }
        for (a = 0; a < nw; a++) {
            if (done[a]) continue;
            for (n = 0, l = a; l < nw; l++)
                if (!done[l] && key[l] == key[a]) {
                    member[n] = &w[l].b[i];
                    c[n++] = &w[l].b[i].c;
                    done[l] = 1;
                }
            lm->advance(c, n, h, rc);
            for (k = 0; k < n; k++) member[k]->lane_rc = rc[k];
        }
    }
}

/* A lane group of nw (1..QT_LANES) worlds from first on, in lockstep to the end; each world's
 * QB_* into p->status. With one world and lanes == 1 this is the plain scalar run. */
static void run_group(const QbRun *p, World *w, int nw, int64_t first, int lanes)
{
    int64_t k, due, row = 0;
    int a, running = 0;
    for (a = 0; a < nw; a++) {
        w[a].status = world_start(p, &w[a], first + a);
        running += w[a].status == RUNNING;
    }
    for (k = 0, due = 0; running && k <= p->n; k++, due--) {
        const double t = k < p->n ? p->t0 + (double)k * p->h : p->stop_time;
        const int last = k == p->n;
        /* a row each `every` steps (k % every == 0), and the last */
        const int64_t at = due == 0 || last ? row : -1;
        group_reads(p, w, nw, k, t, at, last, lanes, &running);
        if (at >= 0) row++;
        if (due == 0) due = p->every;
        if (last || (p->stop && *p->stop)) {
            for (a = 0; a < nw; a++)
                if (w[a].status == RUNNING) w[a].status = last ? QB_OK : QB_STOPPED;
            break;
        }
        if (lanes != 1) lanes_advance(p, w, nw, p->h);
        for (a = 0; a < nw; a++)
            if (w[a].status == RUNNING && (w[a].status = world_steps(p, &w[a], t)) != RUNNING)
                running--;
    }
    for (a = 0; a < nw; a++) p->status[first + a] = w[a].status;
}

typedef struct {
    const QbRun *p;
    int64_t *next;
    pthread_mutex_t *lock;
    int failed;
} Worker;

/* producer(): the block whose outputs column col of the output vector holds, or nb. */
static int64_t producer(const QbRun *p, int64_t col)
{
    int64_t j;
    for (j = 0; j < p->nb && col >= p->out_off[j + 1]; j++) {}
    return j;
}

/* column_at(): where column col of world w's output vector is read from once every block
 * was got at a step, or before block `before` is got (before < 0: after): the producer's
 * outputs in the world's values if it was got (its values are then the column's: get()),
 * else the output vector itself (its producer keeps it: keep_y). *direct: which. */
static const double *column_at(const QbRun *p, World *w, int64_t col, int64_t before,
                               int *direct)
{
    const int64_t j = producer(p, col);
    *direct = j < p->nb && (before < 0 || j < before);
    return *direct ? w->r + p->r_off[j] + p->out_r[col] : w->Y + col;
}

/* runs_of(): block i's connections as runs (Run) of consecutive inputs set from consecutive
 * values of one kind (the world's values, or the output vector), in order, into run (one a
 * connection at most); their number. Early: the sets before block i is got (a Gauss-Seidel
 * controller's, the initialization's causal pass); late: after every block was got. */
static int runs_of(const QbRun *p, int64_t i, World *w, int late, Run *run)
{
    int64_t k;
    int n = 0, direct;
    for (k = p->in_off[i]; k < p->in_off[i + 1]; k++) {
        const double *src = column_at(p, w, p->in_src[k], late ? -1 : i, &direct);
        if (n && direct == run[n - 1].direct && p->in_dst[k] == run[n - 1].dst + run[n - 1].n
            && src == run[n - 1].src + run[n - 1].n) {
            run[n - 1].n++;
            continue;
        }
        run[n].src = src;
        run[n].dst = (int)p->in_dst[k];
        run[n].n = 1;
        run[n].direct = direct;
        n++;
    }
    return n;
}

/* world_alloc(): a world's blocks and buffers; 0 without memory (what there is stays for
 * world_free). */
static int world_alloc(const QbRun *p, World *w, QtMemo *memo)
{
    const int64_t nb = p->nb;
    Block *b = w->b = calloc((size_t)nb, sizeof *b);
    int64_t i, k;
    w->r = malloc((size_t)p->r_off[nb] * sizeof *w->r + 1);
    w->Y = malloc((size_t)p->ny * sizeof *w->Y + 1);
    w->rec = malloc((size_t)p->nrec * sizeof *w->rec + 1);
    w->late = malloc((size_t)nb * sizeof *w->late + 1);
    if (!b || !w->r || !w->Y || !w->rec || !w->late) return 0;
    for (i = 0; i < nb; i++) {
        b[i].m = &MODELS[p->model[i]];
        b[i].lm = &LANE_MODELS[p->model[i]];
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
        b[i].run_early = malloc(sizeof(Run) * (size_t)(p->in_off[i + 1] - p->in_off[i]) + 1);
        b[i].run_late = malloc(sizeof(Run) * (size_t)(p->in_off[i + 1] - p->in_off[i]) + 1);
        if (!b[i].x || !b[i].scratch || !b[i].run_early || !b[i].run_late) return 0;
        b[i].c.x = b[i].x;
        b[i].c.why = b[i].why;
        b[i].c.nwhy = sizeof b[i].why;
        b[i].c.memo = memo;
        b[i].lane_rc = -1;
    }
    for (i = 0, w->nlate = 0; i < nb; i++) {
        if (!b[i].early && b[i].nin_connected) w->late[w->nlate++] = (int)i;
        b[i].nearly = runs_of(p, i, w, 0, b[i].run_early);
        b[i].nlate = runs_of(p, i, w, 1, b[i].run_late);
        /* a Gauss-Seidel controller reads a later block's (or its own) columns from the
         * output vector: as they were got at the step before. The initialization's causal
         * pass reads such columns too, before anything was got: the zeros of world_start. */
        for (k = p->in_off[i]; b[i].early && k < p->in_off[i + 1]; k++) {
            const int64_t j = producer(p, p->in_src[k]);
            if (j >= i && j < nb) b[j].keep_y = 1;
        }
    }
    for (i = 0; i < nb; i++) b[i].read = b[i].kind == QT_CONTROLLER || b[i].keep_y;
    for (k = 0; k < p->nrec; k++) { /* the record: after every block was got */
        int direct;
        w->rec[k] = column_at(p, w, p->rec[k], -1, &direct);
    }
    return 1;
}

static void world_free(const QbRun *p, World *w)
{
    int64_t i;
    for (i = 0; w->b && i < p->nb; i++) {
        free(w->b[i].x);
        free(w->b[i].scratch);
        free(w->b[i].run_early);
        free(w->b[i].run_late);
    }
    free(w->b);
    free(w->rec);
    free(w->late);
    free(w->r);
    free(w->Y);
}

static void *work(void *arg)
{
    Worker *wk = arg;
    const QbRun *p = wk->p;
    const int lanes = p->lanes == 1 ? 1 : QT_LANES;
    World w[QT_LANES];
    QtMemo memo; /* the thread's memo of cos and sin (qt_model.h), shared by its worlds */
    int64_t first, a, nw;
    int ok = 1;
    memset(w, 0, sizeof w);
    qt_memo_init(&memo);
    for (a = 0; a < lanes; a++) ok = world_alloc(p, &w[a], &memo) && ok;
    while (ok) {
        pthread_mutex_lock(wk->lock);
        first = *wk->next;
        nw = p->nworlds - first < lanes ? p->nworlds - first : lanes;
        if (nw > 0) *wk->next += nw;
        pthread_mutex_unlock(wk->lock);
        if (nw <= 0) break;
        if (p->stop && *p->stop) {
            for (a = 0; a < nw; a++) p->status[first + a] = QB_STOPPED;
            continue;
        }
        run_group(p, w, (int)nw, first, lanes);
    }
    wk->failed = !ok;
    for (a = 0; a < lanes; a++) world_free(p, &w[a]);
    return NULL;
}

__attribute__((visibility("default"))) int qt_batch_abi(void) { return QT_BATCH_ABI; }

__attribute__((visibility("default"))) const char *qt_batch_source(void)
{
    return QT_BATCH_SOURCE;
}

/* Worlds per lane group (-DQT_LANES, batch.py's LANES). */
__attribute__((visibility("default"))) int qt_batch_lanes(void) { return QT_LANES; }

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
