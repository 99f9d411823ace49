/* Forward dynamics of the plant (see plant_dynamics.h). */
#include "plant_dynamics.h"

#include "linalg.h"
#include "plant_model.h"

int plant_forward_dynamics(const double *q, const double *qd, const double *p,
                           const double *g_eff, const double *u, const double *F_wind_platform,
                           const double *F_wind_load, const double *damping, double *qdd)
{
    double M[PLANT_NQ * PLANT_NQ], h[PLANT_NQ], J[3 * PLANT_NQ], Jp[3 * PLANT_NQ],
        Jl[3 * PLANT_NQ];
    int i, k;
    plant_model_dynamics(q, qd, p, g_eff, M, h, J, Jp, Jl);
    for (i = 0; i < PLANT_NQ; i++) {
        double tau = -damping[i] * qd[i] - h[i];
        for (k = 0; k < 3; k++) {
            tau += J[k * PLANT_NQ + i] * u[k] + Jp[k * PLANT_NQ + i] * F_wind_platform[k]
                 + Jl[k * PLANT_NQ + i] * F_wind_load[k];
        }
        qdd[i] = tau;
    }
    return linalg_cholesky_solve(PLANT_NQ, M, qdd);
}
