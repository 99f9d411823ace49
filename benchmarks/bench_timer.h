/*
 * The timer of the C benchmark drivers (bench_alloc_driver.c,
 * bench_fmu_driver.c): CLOCK_MONOTONIC in ns and the median overhead of an
 * empty timed region, so that both drivers subtract the same figure.
 */
#ifndef BENCH_TIMER_H
#define BENCH_TIMER_H

#include <time.h>

static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

/* median of the empty-region timings (insertion sort on a small array) */
static double timer_overhead_ns(void)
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

#endif
