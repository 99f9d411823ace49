/* One call per phase for a run of FMI 2.0 / 3.0 Co-Simulation blocks: the master's inner loop in C.
 *
 * A slot holds one block's bound FMI calls and buffers (the very pointers the Python path
 * passes through ctypes). fg_read gets each block's state outputs and checks all its outputs
 * for NaN/inf; fg_advance gathers each block's inputs from the signal buffer, sets them and
 * steps (Integer and Boolean outputs too: the value as a double). Both start at slot `from`,
 * stop at the first failure and return its index (n when all succeeded), with the FMI status
 * in g->code (-1: a non-finite output; OK or Warning from an FMI 3.0 doStep that set a flag). The caller raises the error with the block's name and
 * log, and goes on from the next slot when it may. */

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

typedef int (*fg_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*fg_get_int)(void *, const unsigned int *, size_t, int *);
typedef int (*fg_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*fg_do_step)(void *, double, double, int);
typedef int (*fg_get_float64)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*fg_set_float64)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*fg_get_int3)(void *, const unsigned int *, size_t, int *, size_t);
typedef int (*fg_do_step3)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    void *comp;
    fg_get_real get;            /* NULL: no state outputs */
    const unsigned int *vr_get;
    size_t n_get;
    double *y_get;
    fg_get_int get_int;         /* NULL: no Integer or Boolean outputs (fmi2GetInteger/Boolean) */
    const unsigned int *vr_int;
    size_t n_int;
    int *buf_int;
    double *y_int;              /* where their values go, as doubles */
    double *y;                  /* every output of the block, checked for NaN/inf */
    size_t n_y;
    long n_gather;              /* u[dst[j]] = sig[src[j]] before the step */
    const long *dst;
    const long *src;
    double *u;
    fg_set_real set;            /* NULL: nothing to set */
    const unsigned int *vr_set;
    size_t n_set;
    const double *u_set;
    fg_do_step step;
    double h;
    /* FMI 3.0 (fmi3 != 0): these calls instead of get, get_int (Int32 only), set and step */
    int fmi3;
    fg_get_int3 get_int3;
    size_t nv_int;
    fg_get_float64 get3;
    size_t nv_get;
    fg_set_float64 set3;
    size_t nv_set;
    fg_do_step3 step3;
    bool *flags[3];             /* eventHandlingNeeded, terminateSimulation, earlyReturn */
    double *last_t;             /* lastSuccessfulTime */
} fg_slot;

typedef struct {
    fg_slot *slots;
    int n;
    const double *sig;          /* the master's signal buffer */
    int code;                   /* of the last failure: FMI status, -1 for a non-finite output */
    int in_step;                /* of the last failure in fg_advance: doStep (1) or set (0) */
} fg_group;

int fg_read(fg_group *g, int from, int check)
{
    int *code = &g->code;
    for (int i = from; i < g->n; i++) {
        const fg_slot *b = &g->slots[i];
        if (b->fmi3 ? b->get3 != NULL : b->get != NULL) {
            int st = b->fmi3 ? b->get3(b->comp, b->vr_get, b->n_get, b->y_get, b->nv_get)
                             : b->get(b->comp, b->vr_get, b->n_get, b->y_get);
            if (st > 1) {
                *code = st;
                return i;
            }
        }
        if (b->fmi3 ? b->get_int3 != NULL : b->get_int != NULL) {
            int st = b->fmi3 ? b->get_int3(b->comp, b->vr_int, b->n_int, b->buf_int, b->nv_int)
                             : b->get_int(b->comp, b->vr_int, b->n_int, b->buf_int);
            if (st > 1) {
                *code = st;
                return i;
            }
            for (size_t j = 0; j < (b->fmi3 ? b->nv_int : b->n_int); j++)
                b->y_int[j] = (double)b->buf_int[j];
        }
        if (check) {
            for (size_t j = 0; j < b->n_y; j++) {
                if (!isfinite(b->y[j])) {
                    *code = -1;
                    return i;
                }
            }
        }
    }
    return g->n;
}

int fg_advance(fg_group *g, int from, double t)
{
    int *code = &g->code, *in_step = &g->in_step;
    const double *sig = g->sig;
    for (int i = from; i < g->n; i++) {
        const fg_slot *b = &g->slots[i];
        for (long j = 0; j < b->n_gather; j++)
            b->u[b->dst[j]] = sig[b->src[j]];
        if (b->fmi3 ? b->set3 != NULL : b->set != NULL) {
            int st = b->fmi3 ? b->set3(b->comp, b->vr_set, b->n_set, b->u_set, b->nv_set)
                             : b->set(b->comp, b->vr_set, b->n_set, b->u_set);
            if (st > 1) {
                *code = st;
                *in_step = 0;
                return i;
            }
        }
        int st = b->fmi3 ? b->step3(b->comp, t, b->h, true, b->flags[0], b->flags[1], b->flags[2], b->last_t)
                         : b->step(b->comp, t, b->h, 1);
        if (st > 1 || (b->fmi3 && (*b->flags[0] || *b->flags[1] || *b->flags[2]))) {
            *code = st;                 /* <= Warning: an FMI 3.0 flag is set (termination, events, early return) */
            *in_step = 1;
            return i;
        }
    }
    return g->n;
}
