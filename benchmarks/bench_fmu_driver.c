/*
 * Benchmark driver for the actuator FMUs -- compiled only by
 * benchmarks/bench_actuator_fmu.py, never part of an FMU.
 *
 * Replays a sequence of inputs into an instantiated FMI 2.0 Co-Simulation FMU
 * (fmpy instantiates it; the caller passes the FMU's functions and component),
 * timing every step -- fmi2SetReal of u_cmd, fmi2SetBoolean of motor_ok when
 * it changes, fmi2DoStep -- with clock_gettime(CLOCK_MONOTONIC) inside C, so
 * that no Python or ctypes overhead is counted.  The median timer overhead is
 * subtracted.
 */
#include <stddef.h>
#include "bench_timer.h"

typedef int (*DoStepFn)(void *, double, double, int);
typedef int (*SetRealFn)(void *, const unsigned int *, size_t, const double *);
typedef int (*SetBooleanFn)(void *, const unsigned int *, size_t, const int *);

double fmu_bench_timer_overhead_ns(void)
{
    return timer_overhead_ns();
}

/*
 * n steps of size h from t0: before step k, u_cmd = U[3k..3k+2] and, if
 * OK[k] differs from OK[k-1] (or k = 0), motor_ok = OK[n_ok k ..].  Step k's
 * time goes to t_ns[k] (overhead subtracted).  Returns the number of calls
 * that did not return fmi2OK (0).
 */
int fmu_bench_replay(DoStepFn step, SetRealFn sr, SetBooleanFn sb, void *comp,
                     const unsigned int *u_vr, const double *U, const unsigned int *ok_vr,
                     int n_ok, const int *OK, int n, double t0, double h, double *t_ns)
{
    double ovh = fmu_bench_timer_overhead_ns();
    int k, i, bad = 0;
    for (k = 0; k < n; ++k) {
        int changed = (k == 0);
        double a, b;
        for (i = 0; i < n_ok && !changed; ++i)
            changed = OK[(size_t)k * n_ok + i] != OK[(size_t)(k - 1) * n_ok + i];
        a = now_ns();
        bad += sr(comp, u_vr, 3, U + (size_t)3 * k) != 0;
        if (changed)
            bad += sb(comp, ok_vr, (size_t)n_ok, OK + (size_t)k * n_ok) != 0;
        bad += step(comp, t0 + k * h, h, 1) != 0;
        b = now_ns();
        t_ns[k] = b - a - ovh;
    }
    return bad;
}
