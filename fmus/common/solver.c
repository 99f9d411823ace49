/* Fixed-step RK4 (see solver.h). */
#include "solver.h"

int solver_rk4(SolverRhs f, void *ctx, int n, double *x, double t0, double h, int n_sub)
{
    double k1[SOLVER_MAX_STATES], k2[SOLVER_MAX_STATES], k3[SOLVER_MAX_STATES];
    double k4[SOLVER_MAX_STATES], xt[SOLVER_MAX_STATES];
    const double hs = h / (double)n_sub;
    int rc, i, k;

    if (n > SOLVER_MAX_STATES || n_sub < 1) {
        return -1;
    }
    for (k = 0; k < n_sub; k++) {
        const double t = t0 + (double)k * hs;
        if ((rc = f(ctx, t, x, k1)) != 0) return rc;
        for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * hs * k1[i];
        if ((rc = f(ctx, t + 0.5 * hs, xt, k2)) != 0) return rc;
        for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * hs * k2[i];
        if ((rc = f(ctx, t + 0.5 * hs, xt, k3)) != 0) return rc;
        for (i = 0; i < n; i++) xt[i] = x[i] + hs * k3[i];
        if ((rc = f(ctx, t + hs, xt, k4)) != 0) return rc;
        for (i = 0; i < n; i++) {
            x[i] += hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    return 0;
}
