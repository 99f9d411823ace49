/* Forward dynamics of the plant from the generated terms (physics only; used by the plant FMU
 * and by the twin's shared library). */
#ifndef PLANT_DYNAMICS_H
#define PLANT_DYNAMICS_H

#define PLANT_NQ 7

/* The state-dependent terms of one evaluation, in one flat array of PLANT_TERMS_SIZE doubles:
 * the Cholesky factor L of M (lower triangle, row-major 7x7), the reciprocals of L's diagonal,
 * h, J, Jp, Jl (see plant_model_dynamics). They depend on (q, qd, p, g_eff) only, not on the
 * inputs. */
#define PLANT_TERMS_L 0
#define PLANT_TERMS_DINV (PLANT_TERMS_L + PLANT_NQ * PLANT_NQ)
#define PLANT_TERMS_H (PLANT_TERMS_DINV + PLANT_NQ)
#define PLANT_TERMS_J (PLANT_TERMS_H + PLANT_NQ)
#define PLANT_TERMS_JP (PLANT_TERMS_J + 3 * PLANT_NQ)
#define PLANT_TERMS_JL (PLANT_TERMS_JP + 3 * PLANT_NQ)
#define PLANT_TERMS_SIZE (PLANT_TERMS_JL + 3 * PLANT_NQ)

/* Evaluate and factor the terms at (q, qd). Returns 0, or the index of the failed Cholesky
 * pivot when M is not positive definite. */
int plant_terms(const double *q, const double *qd, const double *p, const double *g_eff,
                double *terms);

/* qdd from terms factored by plant_terms (inputs as in plant_forward_dynamics). */
void plant_terms_accelerations(const double *terms, const double *qd, const double *u,
                               const double *F_wind_platform, const double *F_wind_load,
                               const double *damping, double *qdd);

/* qdd = M^-1 (J^T u + Jp^T F_wind_platform + Jl^T F_wind_load - D qd - h(q, qd, g_eff)).
 * p: the generated parameter vector (12), u = [F_x, F_y, tau_z], damping: 7 joint values.
 * Returns 0, or the index of the failed Cholesky pivot when M is not positive definite.
 * The same numbers as plant_terms then plant_terms_accelerations, bit for bit (Cholesky with
 * the divisions by L's diagonal done once, as multiplications by its reciprocals). */
int plant_forward_dynamics(const double *q, const double *qd, const double *p,
                           const double *g_eff, const double *u, const double *F_wind_platform,
                           const double *F_wind_load, const double *damping, double *qdd);

#endif /* PLANT_DYNAMICS_H */
