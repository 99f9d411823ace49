/* One call per phase for a run of FMI 2.0 / 3.0 Co-Simulation blocks: the master's inner loop in C.
 *
 * A slot holds one block's bound FMI calls and buffers (the very pointers the Python path
 * passes through ctypes). fg_read gets each block's state outputs and checks all its outputs
 * for NaN/inf; fg_advance gathers each block's inputs from the signal buffer, sets them and
 * steps (Integer and Boolean outputs too: the value as a double). Both start at slot `from`,
 * stop at the first failure and return its index (n when all succeeded), with the FMI status
 * in g->code (-1: a non-finite output; OK or Warning from an FMI 3.0 doStep that set a flag). The caller raises the error with the block's name and
 * log, and goes on from the next slot when it may.
 *
 * A slot may instead hold a native block (nstep != NULL: a C function of the signature
 * fg_native_step with its context, cosim/README.md "Native blocks"): it is called in its phase,
 * fg_read (nphase 1: its state outputs) or fg_exchange (nphase 2: its feedthrough outputs), on
 * its inputs gathered from the signal buffer, and writes its outputs into y; a nonzero return is
 * g->code -2 with the block's own code in g->native_rc.  fg_advance passes it by.
 *
 * fg_steps runs whole macro steps of a group that is the whole system (every block, one rate):
 * read, exchange, the record row and the taps' rows, advance, for k = r->k .. r->k_end - 1,
 * and returns early after a step that filled a tap (or recorded a row, when asked), or at the
 * first failure with its phase, block and step, for the caller to raise or go on from. */

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <string.h>

typedef int (*fg_get_real)(void *, const unsigned int *, size_t, double *);
typedef int (*fg_get_int)(void *, const unsigned int *, size_t, int *);
typedef int (*fg_set_real)(void *, const unsigned int *, size_t, const double *);
typedef int (*fg_do_step)(void *, double, double, int);
typedef int (*fg_get_float64)(void *, const unsigned int *, size_t, double *, size_t);
typedef int (*fg_set_float64)(void *, const unsigned int *, size_t, const double *, size_t);
typedef int (*fg_get_int3)(void *, const unsigned int *, size_t, int *, size_t);
typedef int (*fg_do_step3)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef int (*fg_native_step)(void *ctx, double t, const double *in, double *out);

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
    fg_native_step nstep;       /* non-NULL: a native block (none of the FMI calls above) */
    void *nctx;
    int nphase;                 /* its phase: 1 read, 2 exchange */
} fg_slot;

typedef struct {
    fg_slot *slots;
    int n;
    const double *sig;          /* the master's signal buffer */
    int code;                   /* of the last failure: FMI status, -1 for a non-finite output */
    int in_step;                /* of the last failure in fg_advance: doStep (1) or set (0) */
    int native_rc;              /* of the last failure with code -2: the native block's return */
} fg_group;

static int fg_finite(const fg_slot *b)
{
    for (size_t j = 0; j < b->n_y; j++)
        if (!isfinite(b->y[j])) return 0;
    return 1;
}

/* A native block's call in its phase: gather, step, check; 0 or the failure's code. */
static int fg_native(fg_group *g, const fg_slot *b, double t, int check)
{
    for (long j = 0; j < b->n_gather; j++)
        b->u[b->dst[j]] = g->sig[b->src[j]];
    int rc = b->nstep(b->nctx, t, b->u, b->y);
    if (rc != 0) {
        g->native_rc = rc;
        return -2;
    }
    return check && !fg_finite(b) ? -1 : 0;
}

int fg_read_at(fg_group *g, int from, int check, double t)
{
    int *code = &g->code;
    for (int i = from; i < g->n; i++) {
        const fg_slot *b = &g->slots[i];
        if (b->nstep != NULL) {
            if (b->nphase == 1 && (*code = fg_native(g, b, t, check)) != 0) return i;
            continue;
        }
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
        if (check && !fg_finite(b)) {
            *code = -1;
            return i;
        }
    }
    return g->n;
}

/* fg_read_at without the time (a group of FMUs only: the time is for native blocks). */
int fg_read(fg_group *g, int from, int check)
{
    return fg_read_at(g, from, check, 0.0);
}

/* The exchange phase: the native blocks of nphase 2 from slot `from`, in order. */
int fg_exchange(fg_group *g, int from, double t, int check)
{
    for (int i = from; i < g->n; i++) {
        const fg_slot *b = &g->slots[i];
        if (b->nstep != NULL && b->nphase == 2 && (g->code = fg_native(g, b, t, check)) != 0) return i;
    }
    return g->n;
}

int fg_advance(fg_group *g, int from, double t)
{
    int *code = &g->code, *in_step = &g->in_step;
    const double *sig = g->sig;
    for (int i = from; i < g->n; i++) {
        const fg_slot *b = &g->slots[i];
        if (b->nstep != NULL) continue;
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

/* A consumer of chosen signals at every macro step (cosim.master's taps): row n of buf
 * (chunk x width, row-major) and t[n] take signals[idx] and the time; n grows. */
typedef struct {
    const long *idx;
    long width;
    double *buf;
    double *t;
    long chunk;
    long n;
} fg_tap;

typedef struct {
    fg_group *g;
    double t0, h;
    long k, k_end;              /* in: the first step and the end (exclusive); out: the step it stopped at */
    long log_every;
    double *rec_t, *rec_v;      /* the record: its time column, its rows of n_sig signals */
    long n_sig, n_rec;          /* n_rec in and out: rows written into the record's block */
    long rec_cap;               /* rows the block holds: the call returns when it is full */
    int check;
    int stop_on_record;         /* return after a step that recorded a row (listeners are due) */
    fg_tap *taps;
    int n_taps;
    int phase, pos;             /* in: where step k resumes (phase 0 or 1: the whole step); out: a failure's */
} fg_run;

/* Macro steps r->k .. r->k_end - 1 of the whole system (see the top of this file), the first
 * from phase r->phase (2 exchange, 3 advance; else the whole step) at slot r->pos, as the
 * master goes on after an observer it dropped or a termination request.
 * Returns 0 when it stopped after a whole step (r->k the next step; a tap may be full), or the
 * phase of a failure at step r->k: 1 read, 2 exchange, 3 advance (the record row of that step
 * written), with its slot in r->pos and g->code, g->in_step, g->native_rc as the phases set them;
 * or 4 when tap r->pos has no free row (its count n is not in 0 .. chunk - 1: a flush that did not
 * reset it) at step r->k, before that step's record row: nothing is written past a tap's buffer. */
int fg_steps(fg_run *r)
{
    fg_group *g = r->g;
    const double *sig = g->sig;
    int start = r->phase > 1 ? r->phase : 1, from = r->pos;
    for (long k = r->k; k < r->k_end; k++, start = 1, from = 0) {
        double t = r->t0 + (double)k * r->h;
        int pos, recorded = 0, full = 0;
        r->k = k;
        if (start == 1 && (pos = fg_read_at(g, from, r->check, t)) != g->n) {
            r->phase = 1;
            r->pos = pos;
            return 1;
        }
        if (start <= 2 && (pos = fg_exchange(g, start == 2 ? from : 0, t, r->check)) != g->n) {
            r->phase = 2;
            r->pos = pos;
            return 2;
        }
        if (start <= 2) {
            for (int j = 0; j < r->n_taps; j++)
                if (r->taps[j].n < 0 || r->taps[j].n >= r->taps[j].chunk) {   /* a flush that kept n */
                    r->phase = 4;
                    r->pos = j;
                    return 4;
                }
            if (r->log_every > 0 && k % r->log_every == 0) {
                r->rec_t[r->n_rec] = t;
                memcpy(r->rec_v + r->n_rec * r->n_sig, sig, (size_t)r->n_sig * sizeof(double));
                if (++r->n_rec == r->rec_cap) full = 1;
                recorded = 1;
            }
            for (int j = 0; j < r->n_taps; j++) {
                fg_tap *tp = &r->taps[j];
                double *row = tp->buf + tp->n * tp->width;
                for (long c = 0; c < tp->width; c++)
                    row[c] = sig[tp->idx[c]];
                tp->t[tp->n] = t;
                if (++tp->n == tp->chunk) full = 1;
            }
        }
        if ((pos = fg_advance(g, start == 3 ? from : 0, t)) != g->n) {
            r->phase = 3;
            r->pos = pos;
            return 3;
        }
        if (full || (recorded && r->stop_on_record)) {
            r->k = k + 1;
            r->phase = 0;
            return 0;
        }
    }
    r->k = r->k_end;
    r->phase = 0;
    return 0;
}
