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

int ekf_propagate_state(int n, EkfProcess process, void *ctx, double *x, double t, double h,
                        int n_sub)
{
    Propagation c;
    if (n > EKF_MAX_N || n > SOLVER_MAX_STATES) return -1;
    c.n = n;
    c.process = process;
    c.ctx = ctx;
    c.Q_diag = NULL;
    return solver_rk4(state_rhs, &c, n, x, t, h, n_sub);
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

/* RK4 of dx = f(x) alone over [t, t + h] in n_sub substeps, the arithmetic of solver_rk4 (so
 * x is the same bit for bit), with k1 of the first substep given (f0 = f(x)). */
static int rk4_from(EkfProcess process, void *ctx, int n, double *x, const double *f0, double h,
                    int n_sub)
{
    double k1[EKF_MAX_N], k2[EKF_MAX_N], k3[EKF_MAX_N], k4[EKF_MAX_N], xt[EKF_MAX_N];
    const double hs = h / (double)n_sub;
    int rc, i, k;
    for (k = 0; k < n_sub; k++) {
        if (k == 0) memcpy(k1, f0, (size_t)n * sizeof(double));
        else if ((rc = process(ctx, x, k1, NULL)) != 0) return rc;
        for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * hs * k1[i];
        if ((rc = process(ctx, xt, k2, NULL)) != 0) return rc;
        for (i = 0; i < n; i++) xt[i] = x[i] + 0.5 * hs * k2[i];
        if ((rc = process(ctx, xt, k3, NULL)) != 0) return rc;
        for (i = 0; i < n; i++) xt[i] = x[i] + hs * k3[i];
        if ((rc = process(ctx, xt, k4, NULL)) != 0) return rc;
        for (i = 0; i < n; i++) {
            x[i] += hs / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    return 0;
}

/* c (one row of n) = a^T B over the rows k of B where a[k] != 0, in the order of k: matmul's
 * arithmetic for one row. */
static inline __attribute__((always_inline)) void row_times(int n, const double *a, const double *B, double *c)
{
    int j, k;
    for (j = 0; j < n; j++) c[j] = 0.0;
    for (k = 0; k < n; k++) {
        const double ak = a[k];
        const double *b = B + k * n;
        if (ak == 0.0) continue;
        for (j = 0; j < n; j++) c[j] += ak * b[j];
    }
}

/* P <- Phi P Phi^T + Qa + Qb + Q h (Qa, Qb: upper triangles), in the order of
 * ekf_propagate_discrete's sums; Phi's constant rows (>= nv) are the identity's. */
static inline __attribute__((always_inline)) void apply_transition(int n, int nv, const double *Phi, const double *Qa,
                             const double *Qb, const double *Q_diag, double h, double *P)
{
    double PhiP[EKF_MAX_N * EKF_MAX_N];
    int i, j, k;
    for (i = 0; i < nv; i++) row_times(n, Phi + i * n, P, PhiP + i * n);
    for (i = nv; i < n; i++) {
        for (j = 0; j < n; j++) PhiP[i * n + j] = 0.0 + P[i * n + j];
    }
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) {
            double s = 0.0;
            if (j < nv) {
                for (k = 0; k < n; k++) s += PhiP[i * n + k] * Phi[j * n + k];
            } else {
                s += PhiP[i * n + j];
            }
            s += Qa[i * n + j];
            s += Qb[i * n + j];
            if (i == j) s += Q_diag[i] * h;
            P[i * n + j] = P[j * n + i] = s;
        }
    }
}

/* apply_transition with the sizes of the estimator's EKFs as constants (the compiler unrolls and
 * vectorizes each copy; the arithmetic, and so the result, is the same). */
static void apply_sized(int n, int nv, const double *Phi, const double *Qa, const double *Qb,
                        const double *Q_diag, double h, double *P)
{
    if (n == 11 && nv == 10) apply_transition(11, 10, Phi, Qa, Qb, Q_diag, h, P);
    else if (n == 15 && nv == 14) apply_transition(15, 14, Phi, Qa, Qb, Q_diag, h, P);
    else apply_transition(n, nv, Phi, Qa, Qb, Q_diag, h, P);
}

/* The transition (Phi, Qa, Qb) from F (in A, scaled to A = F h in place); see
 * ekf_propagate_discrete_2nd. */
static inline __attribute__((always_inline)) void build_transition(int nq, int n, double *A,
                                                                 const double *Q_diag, double h,
                                                                 double *Phi, double *Qa,
                                                                 double *Qb)
{
    double A2[EKF_MAX_N * EKF_MAX_N], T[EKF_MAX_N * EKF_MAX_N], AQAt[EKF_MAX_N * EKF_MAX_N];
    const int nv = 2 * nq;
    int i, j, k;
    for (i = 0; i < n * n; i++) A[i] *= h;               /* A[i][nq + i] = h for i < nq */
    /* A2 = A A: rows < nq are h G; a rate row is G_q h (on the rate columns) + G_v G */
    memset(A2, 0, (size_t)(n * n) * sizeof(double));
    for (i = 0; i < nq; i++) {
        for (j = 0; j < n; j++) A2[i * n + j] = 0.0 + h * A[(nq + i) * n + j];
    }
    for (i = nq; i < nv; i++) {
        const double *g = A + i * n;
        double *c = A2 + i * n;
        for (k = 0; k < nq; k++) if (g[k] != 0.0) c[nq + k] += g[k] * h;
        for (k = nq; k < nv; k++) {
            const double gk = g[k], *b = A + k * n;
            if (gk == 0.0) continue;
            for (j = 0; j < n; j++) c[j] += gk * b[j];
        }
    }
    /* Phi = I + A (I + A/2 (I + A/3)) = I + A + A^2/2 + A^3/6 */
    for (i = 0; i < n * n; i++) T[i] = A2[i] / 6.0;
    for (i = 0; i < n; i++) {
        for (j = 0; j < n; j++) T[i * n + j] += 0.5 * A[i * n + j];
        T[i * n + i] += 1.0;
    }
    for (i = 0; i < nq; i++) {
        for (j = 0; j < n; j++) Phi[i * n + j] = 0.0 + h * T[(nq + i) * n + j];
    }
    for (i = nq; i < nv; i++) {                  /* T's constant rows are the identity's */
        const double *g = A + i * n;
        double *c = Phi + i * n;
        for (j = 0; j < n; j++) c[j] = 0.0;
        for (k = 0; k < nv; k++) {
            const double gk = g[k], *b = T + k * n;
            if (gk == 0.0) continue;
            for (j = 0; j < n; j++) c[j] += gk * b[j];
        }
        for (k = nv; k < n; k++) if (g[k] != 0.0) c[k] += g[k] * T[k * n + k];
    }
    for (i = nv; i < n; i++) {
        for (j = 0; j < n; j++) Phi[i * n + j] = 0.0;
    }
    for (i = 0; i < n; i++) Phi[i * n + i] += 1.0;
    /* A Q A^T with Q diagonal (upper triangle): A's rows < nq have one entry, h at nq + i */
    for (i = 0; i < nv; i++) {
        for (j = i; j < nv; j++) {
            double s = 0.0;
            if (i < nq && j < nq) {
                if (i == j) s += A[i * n + nq + i] * Q_diag[nq + i] * A[j * n + nq + i];
            } else if (i < nq) {
                s += A[i * n + nq + i] * Q_diag[nq + i] * A[j * n + nq + i];
            } else {
                for (k = 0; k < n; k++) s += A[i * n + k] * Q_diag[k] * A[j * n + k];
            }
            AQAt[i * n + j] = s;
        }
        for (j = nv; j < n; j++) AQAt[i * n + j] = 0.0;
    }
    for (i = nv; i < n; i++) {
        for (j = i; j < n; j++) AQAt[i * n + j] = 0.0;
    }
    /* Qd - Q h = (A Q + Q A^T) h/2 + (A^2 Q + 2 A Q A^T + Q A^2T) h/6, upper triangle */
    for (i = 0; i < n; i++) {
        for (j = i; j < n; j++) {
            Qa[i * n + j] = h / 2.0 * (A[i * n + j] * Q_diag[j] + Q_diag[i] * A[j * n + i]);
            Qb[i * n + j] = h / 6.0 * (A2[i * n + j] * Q_diag[j] + 2.0 * AQAt[i * n + j]
                                       + Q_diag[i] * A2[j * n + i]);
        }
    }
}

/* build_transition with the sizes of the estimator's EKFs as constants (as apply_sized). */
static void build_sized(int nq, int n, double *A, const double *Q_diag, double h, double *Phi,
                        double *Qa, double *Qb)
{
    if (n == 11 && nq == 5) build_transition(5, 11, A, Q_diag, h, Phi, Qa, Qb);
    else if (n == 15 && nq == 7) build_transition(7, 15, A, Q_diag, h, Phi, Qa, Qb);
    else build_transition(nq, n, A, Q_diag, h, Phi, Qa, Qb);
}

/* ekf_propagate_discrete for F = [[0, I, 0], [G], [0]] (see ekf.h). Every product below is
 * matmul's or ekf_propagate_discrete's sum, in the same order of k, without the terms that are
 * zero by that structure (a zero term added to a sum that starts at +0 changes nothing), so P
 * is the same bit for bit. Blocks: rows [0, nq) positions, [nq, nv) rates (G), [nv, n)
 * constants. */
int ekf_propagate_discrete_2nd(int nq, int n, EkfProcess process, void *ctx,
                               const double *Q_diag, double *x, double *P, double t, double h,
                               int n_sub, const EkfTransition *held, int refresh)
{
    double f[EKF_MAX_N], A[EKF_MAX_N * EKF_MAX_N];
    double Phi_own[EKF_MAX_N * EKF_MAX_N], Qa_own[EKF_MAX_N * EKF_MAX_N];
    double Qb_own[EKF_MAX_N * EKF_MAX_N];
    double *Phi = held != NULL ? held->Phi : Phi_own, *Qa = held != NULL ? held->Qa : Qa_own;
    double *Qb = held != NULL ? held->Qb : Qb_own;
    const int nv = 2 * nq;
    int rc;
    (void)t;
    if (n > EKF_MAX_N || nv > n || n_sub < 1) return -1;
    if (held != NULL && !refresh) {                      /* the held transition */
        if ((rc = process(ctx, x, f, NULL)) != 0) return rc;
        apply_sized(n, nv, Phi, Qa, Qb, Q_diag, h, P);
        return rk4_from(process, ctx, n, x, f, h, n_sub);
    }
    if ((rc = process(ctx, x, f, A)) != 0) return rc;    /* F(x(t)); f = k1 of the RK4 */
    build_sized(nq, n, A, Q_diag, h, Phi, Qa, Qb);
    apply_sized(n, nv, Phi, Qa, Qb, Q_diag, h, P);
    return rk4_from(process, ctx, n, x, f, h, n_sub);
}

int ekf_propagate_covariance(int nq, int n, const double *F, const double *Q_diag, double H,
                             double *P)
{
    double A[EKF_MAX_N * EKF_MAX_N], Phi[EKF_MAX_N * EKF_MAX_N], Qa[EKF_MAX_N * EKF_MAX_N];
    double Qb[EKF_MAX_N * EKF_MAX_N];
    if (n > EKF_MAX_N || 2 * nq > n || !(H > 0.0)) return -1;
    memcpy(A, F, (size_t)(n * n) * sizeof(double));
    build_sized(nq, n, A, Q_diag, H, Phi, Qa, Qb);
    apply_sized(n, 2 * nq, Phi, Qa, Qb, Q_diag, H, P);
    return 0;
}

double ekf_wrap_angle(double a)
{
    a = fmod(a + PI, 2.0 * PI);
    if (a <= 0.0) a += 2.0 * PI;
    return a - PI;
}

static inline __attribute__((always_inline)) int correct_n(
    int n, int m, double *x, double *P, const double *z, const double *hx, const double *H,
    const double *V, const int *wrap, const int *consider)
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

/* correct_n with the state sizes of the estimator's EKFs as constants (the compiler unrolls
 * each copy; the arithmetic, and so the result, is the same). */
int ekf_correct(int n, int m, double *x, double *P, const double *z, const double *hx,
                const double *H, const double *V, const int *wrap, const int *consider)
{
    if (n == 11) return correct_n(11, m, x, P, z, hx, H, V, wrap, consider);
    if (n == 15) return correct_n(15, m, x, P, z, hx, H, V, wrap, consider);
    return correct_n(n, m, x, P, z, hx, H, V, wrap, consider);
}
