/* Fixed-step explicit integration shared by every FMU (no FMI types). */
#ifndef FMU_SOLVER_H
#define FMU_SOLVER_H

/* dx/dt = f(t, x) for a state of size n; returns 0 on success, non-zero to abort. */
typedef int (*SolverRhs)(void *ctx, double t, const double *x, double *dxdt);

#define SOLVER_MAX_STATES 256

/* Classic fourth-order Runge-Kutta over [t0, t0 + h] in n_sub equal substeps; substep k
 * starts at t0 + k * h / n_sub (time is never accumulated). Returns the rhs's non-zero code,
 * or 0. n must not exceed SOLVER_MAX_STATES. */
int solver_rk4(SolverRhs f, void *ctx, int n, double *x, double t0, double h, int n_sub);

#endif /* FMU_SOLVER_H */
