/*
 * Benchmark driver for allocation.c -- compiled only by
 * benchmarks/bench_allocation.py, never part of the FMU.
 *
 * Times every alloc_solve() call individually with
 * clock_gettime(CLOCK_MONOTONIC) inside C (no ctypes overhead), repeating
 * the whole case list `reps` times.  The timer overhead (median of empty
 * timed regions) is measured and subtracted.
 */
#include "bench_timer.h"

#include "allocation.h"

double alloc_bench_timer_overhead_ns(void)
{
    return timer_overhead_ns();
}

/*
 * U: n_cases x n_wrench commands, OK: n_cases x n_motor masks.
 * t_ns: n_cases x reps individual call times (timer overhead subtracted).
 * Returns the number of calls that did not return ALLOC_OK.
 */
int alloc_bench_run(const AllocConfig *cfg, const double *U, const int *OK,
                    int n_cases, int reps, double *t_ns, double *checksum)
{
    double F[ALLOC_MAX_MOTOR], ur[ALLOC_MAX_WRENCH], sum = 0.0;
    double ovh = alloc_bench_timer_overhead_ns();
    int r, c, i, sat, bad = 0;
    for (r = 0; r < reps; ++r) {
        for (c = 0; c < n_cases; ++c) {
            double a, b;
            int rc;
            a = now_ns();
            rc = alloc_solve(cfg, U + (size_t)c * cfg->n_wrench,
                             OK + (size_t)c * cfg->n_motor, F, ur, &sat);
            b = now_ns();
            t_ns[(size_t)c * reps + r] = b - a - ovh;
            if (rc != ALLOC_OK)
                ++bad;
            for (i = 0; i < cfg->n_motor; ++i)
                sum += F[i];
        }
    }
    *checksum = sum;
    return bad;
}

/* whole-loop timing (mean per call, includes loop overhead only) */
double alloc_bench_loop_ns(const AllocConfig *cfg, const double *U,
                           const int *OK, int n_cases, int reps)
{
    double F[ALLOC_MAX_MOTOR], ur[ALLOC_MAX_WRENCH], a, b;
    int r, c, sat;
    a = now_ns();
    for (r = 0; r < reps; ++r)
        for (c = 0; c < n_cases; ++c)
            alloc_solve(cfg, U + (size_t)c * cfg->n_wrench,
                        OK + (size_t)c * cfg->n_motor, F, ur, &sat);
    b = now_ns();
    return (b - a) / ((double)reps * n_cases);
}

/*
 * alloc_solve_warm timed per call.  chained = 0: each input's guess is the
 * bound state of its own solution (untimed cold solve first): the saturated
 * set did not change since the last step, the FMU's common case.
 * chained = 1: the guess is what the previous input of the list left, i.e.
 * unrelated inputs in a row (the set changes at nearly every call: the
 * corrections and the cold fallback).  *n_warm: calls the warm start verified.
 */
int alloc_bench_run_warm(const AllocConfig *cfg, const double *U, const int *OK,
                         int n_cases, int reps, int chained, double *t_ns,
                         double *checksum, int *n_warm)
{
    double F[ALLOC_MAX_MOTOR], ur[ALLOC_MAX_WRENCH], sum = 0.0;
    double ovh = alloc_bench_timer_overhead_ns();
    int state[ALLOC_MAX_MOTOR], keep[ALLOC_MAX_MOTOR];
    int r, c, i, sat, warm, bad = 0, nw = 0;
    for (i = 0; i < cfg->n_motor; ++i)
        state[i] = ALLOC_STATE_UNKNOWN;
    for (r = 0; r < reps; ++r) {
        for (c = 0; c < n_cases; ++c) {
            const double *u = U + (size_t)c * cfg->n_wrench;
            const int *ok = OK + (size_t)c * cfg->n_motor;
            double a, b;
            int rc;
            if (!chained) {
                for (i = 0; i < cfg->n_motor; ++i)
                    state[i] = ALLOC_STATE_UNKNOWN;
                alloc_solve_warm(cfg, u, ok, state, F, ur, &sat, &warm);
            }
            for (i = 0; i < cfg->n_motor; ++i)
                keep[i] = state[i];
            a = now_ns();
            rc = alloc_solve_warm(cfg, u, ok, state, F, ur, &sat, &warm);
            b = now_ns();
            if (!chained && r + 1 < reps)
                for (i = 0; i < cfg->n_motor; ++i)
                    state[i] = keep[i];
            t_ns[(size_t)c * reps + r] = b - a - ovh;
            if (rc != ALLOC_OK)
                ++bad;
            nw += warm;
            for (i = 0; i < cfg->n_motor; ++i)
                sum += F[i];
        }
    }
    *checksum = sum;
    *n_warm = nw;
    return bad;
}
