/* The estimator's process and measurement models on top of the generated code (physics only).
 *
 * Platform-only (full = 0): x = [q1..q5, qd1..qd5, L1], from estimator_model_platform_*.
 * Full (full = 1): x = [q1..q7, qd1..qd7, L1], the plant's plant_model_dynamics with
 * p[0] = L1 and the generated full residual Jacobian.
 * In both, qdd = M^-1 (J^T u - h) and dqdd/dx = -M^-1 dr/dx with r = M qdd + h - J^T u
 * (see fmus/estimator/model.py), so F = df/dx is exact. */
#ifndef ESTIMATOR_EST_MODELS_H
#define ESTIMATOR_EST_MODELS_H

#define EST_NZ 12   /* [v_body (3), roll, pitch, yaw, load acc (3), load gyro (3)] */

typedef struct {
    int full;          /* 0: platform-only, 1: full */
    double p5[8];      /* estimator_model platform parameter vector */
    double p12[12];    /* plant_model parameter vector; p12[0] (L1) is taken from the state */
    double g;
    double u[3];       /* [F_x, F_y, tau_z] */
} EstModel;

/* Number of joints (5 or 7) and of states (11 or 15). */
int est_nq(const EstModel *em);
int est_nx(const EstModel *em);

/* qdd (nq) at x and, when dqdd_dx is not NULL, dqdd/dx (nq x nx). Returns 0, or the failed
 * Cholesky pivot of M. */
int est_accelerations(const EstModel *em, const double *x, double *qdd, double *dqdd_dx);

/* EkfProcess: f(x) = [qd, qdd, 0] and F = df/dx (F may be NULL: f alone); ctx is an EstModel. */
int est_process(void *ctx, const double *x, double *f, double *F);

/* Predicted measurements z (EST_NZ; the platform-only model fills the first 6) and their
 * Jacobian H (EST_NZ x nx, rows beyond the model's left untouched). For the full model,
 * Hacc (3 x 7, may be NULL) receives d(load specific force)/dqdd. Returns 0 or a pivot. */
int est_measure(const EstModel *em, const double *x, double *z, double *H, double *Hacc);

/* Platform attitude R2 (row-major) and body angular velocity from the platform part
 * [q1..q5, qd1..qd5] of either state. */
void est_platform_frame(const EstModel *em, const double *x, double R2[9], double w2[3]);

#endif /* ESTIMATOR_EST_MODELS_H */
