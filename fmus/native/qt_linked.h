/* The model files linked directly, without the FMI glue: the benchmark's floor (floor.c) and
 * the batched runner (orchestration/cosim/batch.c). DECLARE(p) declares the functions of the
 * model file whose prefix is p (qt_model.h); MODEL(p) is its row in a table of Model. A file
 * that includes this defines QT_PREFIX first (qt_model.h declares one model per file). */
#ifndef QT_LINKED_H
#define QT_LINKED_H

#include "qt_model.h"

#define DECLARE(p)                                                                           \
    extern const QtInfo p##_info;                                                            \
    int p##_prepare(QtCtx *c);                                                               \
    void p##_reset(QtCtx *c);                                                                \
    int p##_outputs(QtCtx *c, double t, double *y);                                          \
    int p##_advance(QtCtx *c, double t, double h);

typedef struct {
    const char *prefix;
    const QtInfo *info;
    int (*prepare)(QtCtx *);
    void (*reset)(QtCtx *);
    int (*outputs)(QtCtx *, double, double *);
    int (*advance)(QtCtx *, double, double);
} Model;

#define MODEL(p) {#p, &p##_info, p##_prepare, p##_reset, p##_outputs, p##_advance}

#endif
