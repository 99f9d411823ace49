/* Forward dynamics of the plant (see plant_dynamics.h). */
#include <math.h>

#include "plant_dynamics.h"
#include "plant_model.h"

#define NQ PLANT_NQ

/* Cholesky factor of the 7x7 M in place (lower triangle), the operations of
 * linalg_cholesky_factor in the same order (so the same numbers), with the size fixed so the
 * compiler unrolls it. */
static int cholesky7(double *A)
{
    int i, j, k;
    for (j = 0; j < NQ; j++) {
        double d = A[j * NQ + j];
        for (k = 0; k < j; k++) d -= A[j * NQ + k] * A[j * NQ + k];
        if (!(d > 0.0)) return j + 1;
        d = sqrt(d);
        A[j * NQ + j] = d;
        for (i = j + 1; i < NQ; i++) {
            double s = A[i * NQ + j];
            for (k = 0; k < j; k++) s -= A[i * NQ + k] * A[j * NQ + k];
            A[i * NQ + j] = s / d;
        }
    }
    return 0;
}

/* L L^T x = b, b overwritten (linalg_cholesky_backsolve's operations, size fixed). */
static void backsolve7(const double *L, double *b)
{
    int i, k;
    for (i = 0; i < NQ; i++) {
        double s = b[i];
        for (k = 0; k < i; k++) s -= L[i * NQ + k] * b[k];
        b[i] = s / L[i * NQ + i];
    }
    for (i = NQ - 1; i >= 0; i--) {
        double s = b[i];
        for (k = i + 1; k < NQ; k++) s -= L[k * NQ + i] * b[k];
        b[i] = s / L[i * NQ + i];
    }
}

int plant_terms(const double *q, const double *qd, const double *p, const double *g_eff,
                double *terms)
{
    plant_model_dynamics(q, qd, p, g_eff, terms + PLANT_TERMS_L, terms + PLANT_TERMS_H,
                         terms + PLANT_TERMS_J, terms + PLANT_TERMS_JP, terms + PLANT_TERMS_JL);
    return cholesky7(terms + PLANT_TERMS_L);
}

void plant_terms_accelerations(const double *terms, const double *qd, const double *u,
                               const double *F_wind_platform, const double *F_wind_load,
                               const double *damping, double *qdd)
{
    const double *h = terms + PLANT_TERMS_H, *J = terms + PLANT_TERMS_J;
    const double *Jp = terms + PLANT_TERMS_JP, *Jl = terms + PLANT_TERMS_JL;
    int i, k;
    for (i = 0; i < NQ; i++) {
        double tau = -damping[i] * qd[i] - h[i];
        for (k = 0; k < 3; k++) {
            tau += J[k * NQ + i] * u[k] + Jp[k * NQ + i] * F_wind_platform[k]
                 + Jl[k * NQ + i] * F_wind_load[k];
        }
        qdd[i] = tau;
    }
    backsolve7(terms + PLANT_TERMS_L, qdd);
}

int plant_forward_dynamics(const double *q, const double *qd, const double *p,
                           const double *g_eff, const double *u, const double *F_wind_platform,
                           const double *F_wind_load, const double *damping, double *qdd)
{
    double terms[PLANT_TERMS_SIZE];
    int rc = plant_terms(q, qd, p, g_eff, terms);
    if (rc != 0) return rc;
    plant_terms_accelerations(terms, qd, u, F_wind_platform, F_wind_load, damping, qdd);
    return 0;
}
