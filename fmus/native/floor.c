/* The floor of the benchmark (orchestration/bench_twins.py): one C loop of the same equations,
 * linking the twins' model files directly (no FMI, no glue, no checks), in the master's
 * Gauss-Seidel scheme (orchestration/schedule.py): at t_k the controllers compute their
 * outputs in causal order from outputs already computed at t_k, then every block advances.
 *
 *   floor STOP STEP BLOCK... -- [Block.parameter=value ...]
 *
 * BLOCK is a model prefix (target, disturbance, plant, apfpc, stsm, smc2), sources and plant
 * first, then the controllers in causal order. Inputs are wired by name to the first block
 * that outputs that name (as orchestration/systems.py wires the system files). Prints one
 * JSON line: the loop's wall time and every output at the end (for the equality check).
 */
#define _POSIX_C_SOURCE 199309L
#define QT_PREFIX floor_unused /* qt_model.h declares the functions of one model per file */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "qt_linked.h"

DECLARE(plant)
DECLARE(target)
DECLARE(disturbance)
DECLARE(apfpc)
DECLARE(stsm)
DECLARE(smc2)

static const Model MODELS[] = {MODEL(plant), MODEL(target), MODEL(disturbance),
                               MODEL(apfpc), MODEL(stsm), MODEL(smc2)};
#define NMODELS (sizeof MODELS / sizeof MODELS[0])
#define MAXBLOCKS 8
#define MAXIN 32

typedef struct {
    const Model *m;
    double r[96], x[QT_MAXNX];
    char why[400];
    QtCtx c;
    int nin;
    double *in_dst[MAXIN]; /* input slot <- source output slot */
    const double *in_src[MAXIN];
} Block;

static void wire(Block *b, int nb)
{
    int i, j, k, o;
    for (i = 0; i < nb; i++) {
        const QtInfo *in = b[i].m->info;
        b[i].nin = 0;
        for (k = 0; k < in->ninputs; k++) {
            const char *name = in->name[in->input_first + k];
            for (j = 0; j < nb; j++) {
                const QtInfo *src = b[j].m->info;
                for (o = 0; o < src->noutputs; o++)
                    if (strcmp(src->name[src->output_first + o], name) == 0) goto found;
            }
            fprintf(stderr, "floor: nothing outputs %s (input of %s)\n", name, in->block);
            exit(2);
        found:
            b[i].in_dst[b[i].nin] = b[i].r + in->input_first + k;
            b[i].in_src[b[i].nin] = b[j].r + b[j].m->info->output_first + o;
            b[i].nin++;
        }
    }
}

static void set_parameter(Block *b, int nb, const char *arg)
{
    const char *dot = strchr(arg, '.'), *eq = strchr(arg, '=');
    int i, k;
    if (!dot || !eq || eq < dot) {
        fprintf(stderr, "floor: %s is not Block.parameter=value\n", arg);
        exit(2);
    }
    for (i = 0; i < nb; i++) {
        const QtInfo *in = b[i].m->info;
        if (strncmp(in->block, arg, (size_t)(dot - arg)) || in->block[dot - arg]) continue;
        for (k = 0; k < in->nvr; k++) {
            if (strncmp(in->name[k], dot + 1, (size_t)(eq - dot - 1)) == 0
                && in->name[k][eq - dot - 1] == '\0') {
                b[i].r[k] = strtod(eq + 1, NULL);
                return;
            }
        }
    }
    fprintf(stderr, "floor: no parameter %s\n", arg);
    exit(2);
}

static void outputs(Block *b, double t)
{
    double y[64];
    const QtInfo *in = b->m->info;
    int k;
    for (k = 0; k < b->nin; k++) *b->in_dst[k] = *b->in_src[k];
    if (b->m->outputs(&b->c, t, y) != QT_OK) {
        fprintf(stderr, "floor: %s at t=%g: %s\n", in->block, t, b->why);
        exit(1);
    }
    memcpy(b->r + in->output_first, y, (size_t)in->noutputs * sizeof *y);
}

int main(int argc, char **argv)
{
    Block b[MAXBLOCKS];
    int nb = 0, a, i;
    long k, n;
    double stop, h;
    struct timespec t0, t1;
    if (argc < 4) {
        fprintf(stderr, "usage: floor STOP STEP BLOCK... -- [Block.parameter=value ...]\n");
        return 2;
    }
    stop = strtod(argv[1], NULL);
    h = strtod(argv[2], NULL);
    for (a = 3; a < argc && strcmp(argv[a], "--"); a++) {
        size_t j;
        for (j = 0; j < NMODELS && strcmp(MODELS[j].prefix, argv[a]); j++) {}
        if (j == NMODELS || nb == MAXBLOCKS) {
            fprintf(stderr, "floor: unknown model %s\n", argv[a]);
            return 2;
        }
        memset(&b[nb], 0, sizeof b[nb]);
        b[nb].m = &MODELS[j];
        for (i = 0; i < MODELS[j].info->nvr; i++) b[nb].r[i] = MODELS[j].info->start[i];
        b[nb].c.r = b[nb].r;
        b[nb].c.x = b[nb].x;
        b[nb].c.why = b[nb].why;
        b[nb].c.nwhy = sizeof b[nb].why;
        nb++;
    }
    for (a++; a < argc; a++) set_parameter(b, nb, argv[a]);
    wire(b, nb);
    for (i = 0; i < nb; i++) {
        if (b[i].m->prepare(&b[i].c) != QT_OK) {
            fprintf(stderr, "floor: %s: %s\n", b[i].m->info->block, b[i].why);
            return 1;
        }
        b[i].m->reset(&b[i].c);
    }
    /* t0: the blocks without feedthrough report their outputs */
    for (i = 0; i < nb; i++)
        if (b[i].m->info->kind != QT_CONTROLLER) outputs(&b[i], 0.0);
    n = (long)(stop / h + 0.5);
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (k = 0; k < n; k++) {
        const double t = (double)k * h;
        for (i = 0; i < nb; i++) /* the controllers, in causal order */
            if (b[i].m->info->kind == QT_CONTROLLER) outputs(&b[i], t);
        for (i = 0; i < nb; i++) { /* the plant's inputs, held over the step */
            int j;
            if (b[i].m->info->kind != QT_PLANT) continue;
            for (j = 0; j < b[i].nin; j++) *b[i].in_dst[j] = *b[i].in_src[j];
        }
        for (i = 0; i < nb; i++) {
            const int kind = b[i].m->info->kind;
            if (kind == QT_SOURCE) {
                outputs(&b[i], t + h);
                continue;
            }
            if (b[i].m->advance(&b[i].c, t, h) != QT_OK) {
                fprintf(stderr, "floor: %s at t=%g: %s\n", b[i].m->info->block, t, b[i].why);
                return 1;
            }
            if (kind == QT_PLANT) outputs(&b[i], t + h);
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    for (i = 0; i < nb; i++) /* the controllers' outputs at the end, as the master records them */
        if (b[i].m->info->kind == QT_CONTROLLER) outputs(&b[i], (double)n * h);
    printf("{\"wall\": %.9f, \"steps\": %ld, \"last\": {",
           (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec), n);
    for (i = 0; i < nb; i++) {
        const QtInfo *in = b[i].m->info;
        int o;
        for (o = 0; o < in->noutputs; o++)
            printf("%s\"%s\": %.17g", i || o ? ", " : "", in->name[in->output_first + o],
                   b[i].r[in->output_first + o]);
    }
    printf("}}\n");
    return 0;
}
