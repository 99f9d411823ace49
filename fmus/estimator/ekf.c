/* Continuous-discrete EKF (see ekf.h). */
#include <math.h>
#include <string.h>

#include "ekf.h"
#include "linalg.h"
#include "solver.h"

#define PI 3.14159265358979323846264338328

typedef struct {
    int n;
    EkfProcess process;
    void *ctx;
    const double *Q_diag;
} Propagation;

static void symmetrize(int n, double *P)
{
    int i, j;
    for (i = 0; i < n; i++) {
        for (j = i + 1; j < n; j++) {
            const double s = 0.5 * (P[i * n + j] + P[j * n + i]);
            P[i * n + j] = P[j * n + i] = s;
        }
    }
}

/* y = [x, P]: dx = f(x), dP = F P + (F P)^T + Q (P symmetric). */
static int riccati_rhs(void *vctx, double t, const double *y, double *dy)
{
    const Propagation *c = (const Propagation *)vctx;
    const int n = c->n;
    const double *P = y + n;
    double *dP = dy + n;
    double F[EKF_MAX_N * EKF_MAX_N], FP[EKF_MAX_N * EKF_MAX_N];
    int i, j, k, rc;
    (void)t;
    if ((rc = c->process(c->ctx, y, dy, F)) != 0) return rc;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += F[i * n + k] * P[k * n + j];
            FP[i * n + j] = s;
        }
    }
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) dP[i * n + j] = FP[i * n + j] + FP[j * n + i];
        dP[i * n + i] += c->Q_diag[i];
    }
    return 0;
}

int ekf_propagate(int n, EkfProcess process, void *ctx, const double *Q_diag, double *x,
                  double *P, double t, double h, int n_sub)
{
    double y[EKF_MAX_N + EKF_MAX_N * EKF_MAX_N];
    Propagation c;
    int rc;
    if (n > EKF_MAX_N || n + n * n > SOLVER_MAX_STATES) return -1;
    c.n = n;
    c.process = process;
    c.ctx = ctx;
    c.Q_diag = Q_diag;
    memcpy(y, x, (size_t)n * sizeof(double));
    memcpy(y + n, P, (size_t)(n * n) * sizeof(double));
    if ((rc = solver_rk4(riccati_rhs, &c, n + n * n, y, t, h, n_sub)) != 0) return rc;
    memcpy(x, y, (size_t)n * sizeof(double));
    memcpy(P, y + n, (size_t)(n * n) * sizeof(double));
    symmetrize(n, P);
    return 0;
}

/* dx = f(x) alone. */
static int state_rhs(void *vctx, double t, const double *y, double *dy)
{
    const Propagation *c = (const Propagation *)vctx;
    (void)t;
    return c->process(c->ctx, y, dy, NULL);
}

/* C = A B (n x n, row-major); C must not alias A or B. */
static void matmul(int n, const double *A, const double *B, double *C)
{
    int i, j, k;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) C[i * n + j] = 0.0;
        for (k = 0; k < n; k++) {
            const double a = A[i * n + k];
            if (a == 0.0) continue;
            for (j = 0; j < n; j++) C[i * n + j] += a * B[k * n + j];
        }
    }
}

int ekf_propagate_discrete(int n, EkfProcess process, void *ctx, const double *Q_diag,
                           double *x, double *P, double t, double h, int n_sub)
{
    double f[EKF_MAX_N], A[EKF_MAX_N * EKF_MAX_N], A2[EKF_MAX_N * EKF_MAX_N];
    double Phi[EKF_MAX_N * EKF_MAX_N], T[EKF_MAX_N * EKF_MAX_N];
    double AQAt[EKF_MAX_N * EKF_MAX_N], PhiP[EKF_MAX_N * EKF_MAX_N];
    Propagation c;
    int i, j, k, rc;
    if (n > EKF_MAX_N || n > SOLVER_MAX_STATES) return -1;
    c.n = n;
    c.process = process;
    c.ctx = ctx;
    c.Q_diag = Q_diag;
    if ((rc = process(ctx, x, f, A)) != 0) return rc;    /* F(x(t)) */
    for (i = 0; i < n * n; i++) A[i] *= h;
    matmul(n, A, A, A2);
    /* Phi = I + A (I + A/2 (I + A/3)) = I + A + A^2/2 + A^3/6 */
    for (i = 0; i < n * n; i++) T[i] = A2[i] / 6.0;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) T[i * n + j] += 0.5 * A[i * n + j];
        T[i * n + i] += 1.0;
    }
    matmul(n, A, T, Phi);
    for (i = 0; i < n; i++) Phi[i * n + i] += 1.0;
    /* A Q A^T with Q diagonal */
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += A[i * n + k] * Q_diag[k] * A[j * n + k];
            AQAt[i * n + j] = AQAt[j * n + i] = s;
        }
    }
    /* P <- Phi P Phi^T + Qd */
    matmul(n, Phi, P, PhiP);
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += PhiP[i * n + k] * Phi[j * n + k];
            s += h / 2.0 * (A[i * n + j] * Q_diag[j] + Q_diag[i] * A[j * n + i]);
            s += h / 6.0 * (A2[i * n + j] * Q_diag[j] + 2.0 * AQAt[i * n + j]
                            + Q_diag[i] * A2[j * n + i]);
            if (i == j) s += Q_diag[i] * h;
            P[i * n + j] = P[j * n + i] = s;
        }
    }
    return solver_rk4(state_rhs, &c, n, x, t, h, n_sub);
}

double ekf_wrap_angle(double a)
{
    a = fmod(a + PI, 2.0 * PI);
    if (a <= 0.0) a += 2.0 * PI;
    return a - PI;
}

int ekf_correct(int n, int m, double *x, double *P, const double *z, const double *hx,
                const double *H, const double *V, const int *wrap, const int *consider)
{
    double PHt[EKF_MAX_N * EKF_MAX_M], S[EKF_MAX_M * EKF_MAX_M], K[EKF_MAX_N * EKF_MAX_M];
    double A[EKF_MAX_N * EKF_MAX_N], AP[EKF_MAX_N * EKF_MAX_N], nu[EKF_MAX_M];
    double KV[EKF_MAX_N * EKF_MAX_M];
    int i, j, k, rc;
    if (n > EKF_MAX_N || m > EKF_MAX_M) return -1;
    for (i = 0; i < n; i++) {                      /* P H^T (n x m) */
        for (j = 0; j < m; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += P[i * n + k] * H[j * n + k];
            PHt[i * m + j] = s;
        }
    }
    for (i = 0; i < m; i++) {                      /* S = H P H^T + V (m x m) */
        for (j = 0; j < m; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += H[i * n + k] * PHt[k * m + j];
            S[i * m + j] = s;
        }
        for (j = 0; j < m; j++) S[i * m + j] += V[i * m + j];
    }
    for (i = 0; i < m; i++) {
        for (j = i + 1; j < m; j++) S[i * m + j] = S[j * m + i] = 0.5 * (S[i * m + j] + S[j * m + i]);
    }
    if ((rc = linalg_cholesky_factor(m, S)) != 0) return rc;
    for (i = 0; i < n; i++) {                      /* K = P H^T S^-1, row by row */
        memcpy(K + i * m, PHt + i * m, (size_t)m * sizeof(double));
        if (consider != NULL && consider[i]) memset(K + i * m, 0, (size_t)m * sizeof(double));
        else linalg_cholesky_backsolve(m, S, K + i * m);
    }
    for (j = 0; j < m; j++) {
        nu[j] = z[j] - hx[j];
        if (wrap != NULL && wrap[j]) nu[j] = ekf_wrap_angle(nu[j]);
    }
    for (i = 0; i < n; i++) {                      /* eq 31b */
        double s = 0.0;
        for (j = 0; j < m; j++) s += K[i * m + j] * nu[j];
        x[i] += s;
    }
    for (i = 0; i < n; i++) {                      /* A = I - K H */
        for (j = 0; j < n; j++) {
            double s = (i == j) ? 1.0 : 0.0;
            for (k = 0; k < m; k++) s -= K[i * m + k] * H[k * n + j];
            A[i * n + j] = s;
        }
    }
    for (i = 0; i < n; i++) {                      /* A P */
        for (j = 0; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += A[i * n + k] * P[k * n + j];
            AP[i * n + j] = s;
        }
    }
    for (i = 0; i < n; i++) {                      /* K V (n x m; V symmetric) */
        for (j = 0; j < m; j++) {
            double s = 0.0;
            for (k = 0; k < m; k++) s += K[i * m + k] * V[k * m + j];
            KV[i * m + j] = s;
        }
    }
    for (i = 0; i < n; i++) {                      /* P = A P A^T + K V K^T (Joseph) */
        for (j = i; j < n; j++) {
            double s = 0.0;
            for (k = 0; k < n; k++) s += AP[i * n + k] * A[j * n + k];
            for (k = 0; k < m; k++) s += K[i * m + k] * KV[j * m + k];
            P[i * n + j] = P[j * n + i] = s;
        }
    }
    return 0;
}
