/* The batched runner's call without the interpreter, for callgrind (bench/instructions.py,
 * route "batch"): batch_drive LIBRARY TABLES [THREADS [LANES]] loads the library, reads one call's
 * tables (written by instructions.py: batch.c's QbRun, every array as its length and its
 * values), calls qt_batch_run (LANES 1: one world at a time; default: lane groups) and prints a digest of the records (FNV-1a of their bytes), so
 * that two libraries can be compared bit for bit as well as counted. */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct { /* batch.c's QbRun (QT_BATCH_ABI 2) */
    int64_t nb;
    const int64_t *model, *nx, *r_off, *in_off, *in_dst, *in_src, *out_off, *out_r;
    int64_t ny, jacobi;
    const int64_t *rec;
    int64_t nrec;
    double t0, h, stop_time;
    int64_t n, every, n_rows, nworlds;
    const double *r0;
    double *rows;
    int64_t *status, *at_step, *warnings;
    int64_t threads;
    volatile int *stop;
    int64_t lanes;
} QbRun;

static void *array(FILE *f, int64_t *n)
{
    void *p;
    if (fread(n, 8, 1, f) != 1) exit(2);
    p = malloc((size_t)*n * 8 + 8);
    if (!p || fread(p, 8, (size_t)*n, f) != (size_t)*n) exit(2);
    return p;
}

int main(int argc, char **argv)
{
    QbRun p;
    int64_t head[5], k, nrec, nr0;
    double d[3];
    volatile int stop = 0;
    uint64_t digest = 1469598103934665603ULL;
    FILE *f = argc > 2 ? fopen(argv[2], "rb") : NULL;
    void *lib = argc > 2 ? dlopen(argv[1], RTLD_NOW) : NULL;
    int (*run)(const QbRun *);
    int (*abi)(void);
    size_t i, bytes;
    if (!lib || !f) {
        fprintf(stderr, "usage: batch_drive LIBRARY TABLES [THREADS [LANES]] (%s)\n", dlerror());
        return 2;
    }
    *(void **)&run = dlsym(lib, "qt_batch_run");
    *(void **)&abi = dlsym(lib, "qt_batch_abi");
    if (!abi || abi() != 2) { /* this file's QbRun is that layout's */
        fprintf(stderr, "batch_drive: %s is not a batched runner of QT_BATCH_ABI 2\n", argv[1]);
        return 2;
    }
    memset(&p, 0, sizeof p);
    if (!run || fread(head, 8, 5, f) != 5 || fread(d, 8, 3, f) != 3) return 2;
    p.nb = head[0], p.ny = head[1], p.n = head[2], p.every = head[3], p.n_rows = head[4];
    p.t0 = d[0], p.h = d[1], p.stop_time = d[2];
    p.model = array(f, &k), p.nx = array(f, &k), p.r_off = array(f, &k);
    p.in_off = array(f, &k), p.in_dst = array(f, &k), p.in_src = array(f, &k);
    p.out_off = array(f, &k), p.out_r = array(f, &k);
    p.rec = array(f, &nrec), p.nrec = nrec, p.r0 = array(f, &nr0);
    p.nworlds = nr0 / p.r_off[p.nb];
    bytes = (size_t)(p.nworlds * p.n_rows * (1 + nrec)) * 8;
    p.rows = malloc(bytes);
    p.status = calloc((size_t)p.nworlds, 8);
    p.at_step = calloc((size_t)p.nworlds, 8);
    p.warnings = calloc((size_t)p.nworlds, 8);
    p.threads = argc > 3 ? atoi(argv[3]) : 1;
    p.stop = &stop;
    p.lanes = argc > 4 ? atoi(argv[4]) : 0;
    if (!p.rows || !p.status || !p.at_step || !p.warnings || run(&p) != 0) return 1;
    for (i = 0; i < bytes; i++) {
        digest ^= ((const unsigned char *)p.rows)[i];
        digest *= 1099511628211ULL;
    }
    for (k = 0; k < p.nworlds; k++)
        if (p.status[k]) printf("world %ld: status %ld\n", (long)k, (long)p.status[k]);
    printf("%ld worlds, %ld steps, digest %016llx\n", (long)p.nworlds, (long)p.n,
           (unsigned long long)digest);
    return 0;
}
