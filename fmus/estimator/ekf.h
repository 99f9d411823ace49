/* Continuous-discrete extended Kalman filter, model-agnostic (physics side, no FMI types).
 *
 * Between measurements the estimate and its covariance follow (eq 28)
 *     dx/dt = f(x),   dP/dt = F P + P F^T + Q,   F = df/dx,   Q diagonal,
 * integrated together by the shared RK4 (F is re-evaluated at every stage), or with P
 * discretized from one Jacobian per step (ekf_propagate_discrete). At a measurement
 * (eqs 31a-c) the correction uses the Joseph form
 *     P+ = (I - K H) P (I - K H)^T + K V K^T,
 * which keeps P symmetric positive semi-definite for any gain; P is re-symmetrized after each
 * operation so that rounding cannot make it drift. Matrices are dense and row-major. */
#ifndef ESTIMATOR_EKF_H
#define ESTIMATOR_EKF_H

#define EKF_MAX_N 15
#define EKF_MAX_M 12

/* f(x) (n values) and F = df/dx (n x n; F NULL: f alone); returns 0, non-zero to abort. */
typedef int (*EkfProcess)(void *ctx, const double *x, double *f, double *F);

/* Propagate x (n) and P (n x n) over [t, t + h] in n_sub RK4 substeps. Returns 0, or the
 * process model's (or the solver's) non-zero code. */
int ekf_propagate(int n, EkfProcess process, void *ctx, const double *Q_diag, double *x,
                  double *P, double t, double h, int n_sub);

/* The same step with the covariance discretized from one Jacobian per step: x by n_sub RK4
 * substeps of f alone (the same arithmetic as ekf_propagate's x, so x is bit-identical), and
 *     P <- Phi P Phi^T + Qd,   Phi = I + A + A^2/2 + A^3/6,   A = F(x(t)) h,
 *     Qd = Q h + (A Q + Q A^T) h/2 + (A^2 Q + 2 A Q A^T + Q A^2T) h/6,
 * the truncated series of expm(F h) and of Van Loan's integral of Phi(s) Q Phi(s)^T over the
 * step (local error O((|F| h)^4) in Phi, O(|F|^3 h^4 |Q|) in Qd), F held at its value at the
 * start of the step. One Jacobian instead of 4 n_sub, and two n x n products for P instead of
 * 4 n_sub. Returns as ekf_propagate. */
int ekf_propagate_discrete(int n, EkfProcess process, void *ctx, const double *Q_diag,
                           double *x, double *P, double t, double h, int n_sub);

/* The transition of P over one step, n x n row-major in the caller's storage: Phi, and
 * Qd - Q h = Qa + Qb (upper triangles): Qa = (A Q + Q A^T) h/2,
 * Qb = (A^2 Q + 2 A Q A^T + Q A^2T) h/6. */
typedef struct {
    double *Phi, *Qa, *Qb;
} EkfTransition;

/* ekf_propagate_discrete for a second-order system x = [q (nq), qd (nq), c (n - 2 nq)] with
 * dq/dt = qd and dc/dt = 0, so that F = [[0, I, 0], [G], [0]] (process must fill F so: zero
 * but for the identity block and the nq rows G): the same numbers bit for bit, with the products
 * restricted to that structure, and f(x) of the Jacobian's call reused as the first RK4 stage.
 * held NULL: as ekf_propagate_discrete. held not NULL: refresh != 0 computes the transition
 * from F(x(t)) into *held and applies it; refresh == 0 applies the transition in *held (from
 * an earlier step of the same h) without evaluating F, P <- Phi P Phi^T + Qd with the same
 * arithmetic. x is RK4 of f in every case. Returns as ekf_propagate. */
int ekf_propagate_discrete_2nd(int nq, int n, EkfProcess process, void *ctx,
                               const double *Q_diag, double *x, double *P, double t, double h,
                               int n_sub, const EkfTransition *held, int refresh);

/* x alone over [t, t + h]: the RK4 of ekf_propagate's x (the same arithmetic), P untouched.
 * Returns as ekf_propagate. */
int ekf_propagate_state(int n, EkfProcess process, void *ctx, double *x, double t, double h,
                        int n_sub);

/* P <- Phi P Phi^T + Qd over an interval of length H for a given F of the structure of
 * ekf_propagate_discrete_2nd ([[0, I, 0], [G], [0]]): Phi and Qd the third-order series of
 * ekf_propagate_discrete with A = F H. F is not modified. Returns 0, or -1 for bad sizes or
 * H <= 0. */
int ekf_propagate_covariance(int nq, int n, const double *F, const double *Q_diag, double H,
                             double *P);

/* Correct x, P with m measurements z, their predictions hx, H = dh/dx (m x n) and the noise
 * covariance V (m x m, symmetric); components flagged in wrap (may be NULL) are angles whose innovation is
 * wrapped to (-pi, pi]. States flagged in consider (may be NULL) are Schmidt "consider"
 * states: their rows of the gain are zero, so they are not corrected, while the Joseph form
 * (valid for any gain) keeps every covariance consistent with that choice (their own
 * variances are unchanged). Returns 0, or the failed pivot of H P H^T + V. */
int ekf_correct(int n, int m, double *x, double *P, const double *z, const double *hx,
                const double *H, const double *V, const int *wrap, const int *consider);

/* Wrap an angle to (-pi, pi]. */
double ekf_wrap_angle(double a);

#endif /* ESTIMATOR_EKF_H */
