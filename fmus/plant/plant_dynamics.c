/* Forward dynamics of the plant (see plant_dynamics.h). */
#include <math.h>

#include "plant_dynamics.h"
#include "plant_model.h"

#define NQ PLANT_NQ

/* GCC unrolls the fixed-size loops below completely (a 7x7 factor is ~200 operations, the
 * loop bookkeeping otherwise costs as much as the arithmetic). */
#define UNROLL _Pragma("GCC unroll 7")

/* Cholesky factor of the 7x7 M in place (lower triangle); dinv gets the reciprocals of the
 * diagonal, and the column below each pivot is scaled by it (one division per column, not one
 * per entry). */
static int cholesky7(double *A, double *dinv)
{
    int i, j, k;
    UNROLL for (j = 0; j < NQ; j++) {
        double d = A[j * NQ + j];
        UNROLL for (k = 0; k < j; k++) d -= A[j * NQ + k] * A[j * NQ + k];
        if (!(d > 0.0)) return j + 1;
        d = sqrt(d);
        A[j * NQ + j] = d;
        dinv[j] = 1.0 / d;
        UNROLL for (i = j + 1; i < NQ; i++) {
            double s = A[i * NQ + j];
            UNROLL for (k = 0; k < j; k++) s -= A[i * NQ + k] * A[j * NQ + k];
            A[i * NQ + j] = s * dinv[j];
        }
    }
    return 0;
}

/* L L^T x = b, b overwritten (multiplications by the reciprocal diagonal: no division in the
 * dependent chain of the substitutions). */
static void backsolve7(const double *L, const double *dinv, double *b)
{
    int i, k;
    UNROLL for (i = 0; i < NQ; i++) {
        double s = b[i];
        UNROLL for (k = 0; k < i; k++) s -= L[i * NQ + k] * b[k];
        b[i] = s * dinv[i];
    }
    UNROLL for (i = NQ - 1; i >= 0; i--) {
        double s = b[i];
        UNROLL for (k = i + 1; k < NQ; k++) s -= L[k * NQ + i] * b[k];
        b[i] = s * dinv[i];
    }
}

int plant_terms(const double *q, const double *qd, const double *p, const double *g_eff,
                double *terms)
{
    plant_model_dynamics(q, qd, p, g_eff, terms + PLANT_TERMS_L, terms + PLANT_TERMS_H,
                         terms + PLANT_TERMS_J, terms + PLANT_TERMS_JP, terms + PLANT_TERMS_JL);
    return cholesky7(terms + PLANT_TERMS_L, terms + PLANT_TERMS_DINV);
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
    backsolve7(terms + PLANT_TERMS_L, terms + PLANT_TERMS_DINV, qdd);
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
