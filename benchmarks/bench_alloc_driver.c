/*
 * Benchmark driver for allocation.c -- compiled only by
 * benchmarks/bench_allocation.py, never part of the FMU.
 *
 * Times every alloc_solve() call individually with
 * clock_gettime(CLOCK_MONOTONIC) inside C (no ctypes overhead), repeating
 * the whole case list `reps` times.  The timer overhead (median of empty
 * timed regions) is measured and subtracted.
 */
#include <time.h>

#include "allocation.h"

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* median of the empty-region timings (insertion sort on a small array) */
double alloc_bench_timer_overhead_ns(void)
{
    double t[201];
    int i, j, n = 201;
    for (i = 0; i < n; ++i) {
        double a = now_ns();
        double b = now_ns();
        t[i] = b - a;
    }
    for (i = 1; i < n; ++i) {
        double v = t[i];
        for (j = i - 1; j >= 0 && t[j] > v; --j)
            t[j + 1] = t[j];
        t[j + 1] = v;
    }
    return t[n / 2];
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
