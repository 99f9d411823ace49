/* Forward dynamics of the plant from the generated terms (physics only; used by the plant FMU
 * and by the twin's shared library). */
#ifndef PLANT_DYNAMICS_H
#define PLANT_DYNAMICS_H

#define PLANT_NQ 7

/* qdd = M^-1 (J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - D qd - h(q, qd, g_eff)).
 * p: the generated parameter vector (12), u = [F_x, F_y, tau_z], damping: 7 joint values.
 * Returns 0, or the index of the failed Cholesky pivot when M is not positive definite. */
int plant_forward_dynamics(const double *q, const double *qd, const double *p,
                           const double *g_eff, const double *u, const double *F_wind_platform,
                           const double *F_wind_load, const double *damping, double *qdd);

#endif /* PLANT_DYNAMICS_H */
