/* Process and measurement models of the estimator's EKFs (see est_models.h). */
#include <math.h>
#include <string.h>

#include "est_models.h"
#include "estimator_model.h"
#include "linalg.h"
#include "plant_model.h"

#define NQ_MAX 7
#define NX_MAX 15

int est_nq(const EstModel *em) { return em->full ? 7 : 5; }
int est_nx(const EstModel *em) { return em->full ? 15 : 11; }

/* B <- -L^-T L^-1 B for the nq x nx matrix B (row-major) and the Cholesky factor L of M: every
 * column the arithmetic of linalg_cholesky_backsolve on it, in the same order (so the result is
 * the same bit for bit), all columns in one pass over L. */
static void solve_columns(int nq, int nx, const double *L, double *B)
{
    int i, j, k;
    for (i = 0; i < nq * nx; i++) B[i] = -B[i];
    for (i = 0; i < nq; i++) {            /* L Y = B */
        double *bi = B + i * nx;
        for (k = 0; k < i; k++) {
            const double l = L[i * nq + k], *bk = B + k * nx;
            for (j = 0; j < nx; j++) bi[j] -= l * bk[j];
        }
        for (j = 0; j < nx; j++) bi[j] /= L[i * nq + i];
    }
    for (i = nq - 1; i >= 0; i--) {       /* L^T X = Y */
        double *bi = B + i * nx;
        for (k = i + 1; k < nq; k++) {
            const double l = L[k * nq + i], *bk = B + k * nx;
            for (j = 0; j < nx; j++) bi[j] -= l * bk[j];
        }
        for (j = 0; j < nx; j++) bi[j] /= L[i * nq + i];
    }
}

/* linalg_cholesky_factor and linalg_cholesky_backsolve, the same arithmetic in the same order
 * (so the same numbers bit for bit), inlined so that the compiler unrolls them for the
 * constant sizes of est_factor_solve. */
static inline __attribute__((always_inline)) int cholesky_factor(int n, double *A)
{
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (k = 0; k < j; k++) d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0.0)) return j + 1;
        d = sqrt(d);
        A[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s / d;
        }
    }
    return 0;
}

static inline __attribute__((always_inline)) void cholesky_backsolve(int n, const double *L,
                                                                     double *b)
{
    int i, k;
    for (i = 0; i < n; i++) {
        double s = b[i];
        for (k = 0; k < i; k++) s -= L[i * n + k] * b[k];
        b[i] = s / L[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (k = i + 1; k < n; k++) s -= L[k * n + i] * b[k];
        b[i] = s / L[i * n + i];
    }
}

/* M <- its Cholesky factor, b <- M^-1 b; returns 0 or the failed pivot. */
static int factor_solve(int nq, double *M, double *b)
{
    int rc;
    if (nq == 5) {
        if ((rc = cholesky_factor(5, M)) != 0) return rc;
        cholesky_backsolve(5, M, b);
    } else {
        if ((rc = cholesky_factor(nq, M)) != 0) return rc;
        cholesky_backsolve(nq, M, b);
    }
    return 0;
}

/* M, the generalized force J^T u - h, and (when wanted) dr/dx at qdd. */
int est_accelerations(const EstModel *em, const double *x, double *qdd, double *dqdd_dx)
{
    const int nq = est_nq(em), nx = est_nx(em);
    double M[NQ_MAX * NQ_MAX], h[NQ_MAX], J[3 * NQ_MAX];
    int i, k, rc;
    if (em->full) {
        double p[12], Jp[3 * NQ_MAX], Jl[3 * NQ_MAX];
        const double g_eff[3] = {0.0, 0.0, -em->g};
        memcpy(p, em->p12, sizeof p);
        p[0] = x[2 * nq];
        plant_model_dynamics(x, x + nq, p, g_eff, M, h, J, Jp, Jl);
    } else {
        estimator_model_platform_dynamics(x, em->p5, &em->g, M, h, J);
    }
    for (i = 0; i < nq; i++) {
        double tau = -h[i];
        for (k = 0; k < 3; k++) tau += J[k * nq + i] * em->u[k];
        qdd[i] = tau;
    }
    if ((rc = factor_solve(nq, M, qdd)) != 0) return rc;
    if (dqdd_dx == NULL) return 0;
    if (em->full) {
        estimator_model_full_residual_jacobian(x, qdd, em->u, em->p12 + 1, &em->g, dqdd_dx);
    } else {
        estimator_model_platform_residual_jacobian(x, qdd, em->u, em->p5, &em->g, dqdd_dx);
    }
    solve_columns(nq, nx, M, dqdd_dx);   /* dqdd/dx = -M^-1 dr/dx */
    return 0;
}

int est_process(void *ctx, const double *x, double *f, double *F)
{
    const EstModel *em = (const EstModel *)ctx;
    const int nq = est_nq(em), nx = est_nx(em);
    int i, rc;
    if (F != NULL) memset(F, 0, (size_t)(nx * nx) * sizeof(double));
    if ((rc = est_accelerations(em, x, f + nq, F != NULL ? F + nq * nx : NULL)) != 0) return rc;
    memcpy(f, x + nq, (size_t)nq * sizeof(double));
    f[2 * nq] = 0.0;                      /* dL1/dt = 0 (eq 27) */
    if (F != NULL) for (i = 0; i < nq; i++) F[i * nx + nq + i] = 1.0;
    return 0;
}

int est_measure(const EstModel *em, const double *x, double *z, double *H, double *Hacc_out)
{
    const int nx = est_nx(em);
    if (em->full) {
        double qdd[NQ_MAX], A[NQ_MAX * NX_MAX], Hacc[3 * NQ_MAX];
        int i, j, k, rc;
        if ((rc = est_accelerations(em, x, qdd, A)) != 0) return rc;
        estimator_model_full_measurement(x, qdd, em->p12 + 1, &em->g, z, H, Hacc);
        for (i = 0; i < 3; i++) {         /* the specific force depends on qdd(x) */
            for (j = 0; j < nx; j++) {
                double s = 0.0;
                for (k = 0; k < NQ_MAX; k++) s += Hacc[i * NQ_MAX + k] * A[k * nx + j];
                H[(6 + i) * nx + j] += s;
            }
        }
        if (Hacc_out != NULL) memcpy(Hacc_out, Hacc, sizeof Hacc);
    } else {
        double w2[3], R2[9];
        estimator_model_platform_measurement(x, em->p5, z, H, w2, R2);
    }
    return 0;
}

void est_platform_frame(const EstModel *em, const double *x, double R2[9], double w2[3])
{
    const int nq = est_nq(em);
    double x5[11];
    int i;
    for (i = 0; i < 5; i++) {
        x5[i] = x[i];
        x5[5 + i] = x[nq + i];
    }
    x5[10] = x[2 * nq];
    estimator_model_platform_frame(x5, w2, R2);
}
