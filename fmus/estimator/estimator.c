/* Estimator model glue: sensor stage, EKF correction and propagation, the load's filter.
 * Physics only; the FMI side is fmus/common/fmi2_cs.c.
 *
 * One communication step [t, t + h] with inputs u(t):
 *   1. sensors: each stream (fc: velocity + roll/pitch, mag: yaw, imu: load acc + gyro)
 *      whose next sample instant k / rate lies in [t, t + h) samples its inputs, adds noise
 *      and holds the result (sample-and-hold; at most one sample per step);
 *   2. EKF correction (eqs 31a-c, Joseph form) with the rows of the streams just sampled
 *      (lambda_k = 1), at time t.  The load IMU's specific force depends on qdd, hence on
 *      the wrench: it is predicted with u_last, the wrench held over [t - h, t] whose
 *      accelerations the plant's outputs at t report, not with the new input u(t);
 *   3. the load's complementary filter (eq 33) on the low-passed IMU sample;
 *   4. propagation of x and P to t + h (eq 28) with u(t) = [F_x, F_y, tau_z] (zero-order
 *      hold, as the plant applies it), then u_last = u(t); with P_propagation 2 the
 *      transition of P (from the Jacobian) is computed at the steps with a correction and
 *      held over the steps without one; with P_propagation 3, P is not propagated step by
 *      step: each correction first propagates P over the interval since the previous one
 *      (see close_interval), x by RK4 at every step as in the other modes;
 *   5. outputs: the estimate at t + h. */
#include <math.h>
#include <string.h>

#include "ekf.h"
#include "est_models.h"
#include "fmu_model.h"
#include "load_cf.h"
#include "sensors.h"

enum { STREAM_FC = 0, STREAM_MAG = 1, STREAM_IMU = 2, N_STREAMS = 3 };

static const char *STREAM_NAMES[N_STREAMS] = {"rate_fc", "rate_mag", "rate_imu"};

/* P_propagation 3: the longest interval of one transition (the third-order series needs |F| H
 * small): an interval without a correction is closed after IV_MAX_STEPS steps, or before a step
 * that would make it longer than IV_MAX_S seconds (at most one step when the step itself is
 * IV_MAX_S or longer: then it is P_propagation 1's transition over that step). */
#define IV_MAX_STEPS 10
#define IV_MAX_S 0.01

/* Full-order index of each platform-only state (for P0_diag). */
static const int PLATFORM_STATES[11] = {0, 1, 2, 3, 4, 7, 8, 9, 10, 11, 14};

/* Angles among the measurements: roll, pitch, yaw. */
static const int Z_IS_ANGLE[EST_NZ] = {0, 0, 0, 1, 1, 1, 0, 0, 0, 0, 0, 0};

static double stream_rate(const ModelData *m, int s)
{
    return s == STREAM_FC ? m->rate_fc : s == STREAM_MAG ? m->rate_mag : m->rate_imu;
}

/* em->u: the wrench of the propagation over the coming step (the current inputs). */
static void setup_model(const ModelData *m, EstModel *em)
{
    const double lumped = m->lump_load ? m->m_load + m->m_cable3 : 0.0;
    em->full = m->load_estimator == 1;
    em->p5[0] = m->L2;
    em->p5[1] = m->m_cable1;
    em->p5[2] = m->m_cable2;
    em->p5[3] = m->m_hook;
    em->p5[4] = m->m_platform + lumped;
    em->p5[5] = m->I_platform[0];
    em->p5[6] = m->I_platform[1];
    em->p5[7] = m->I_platform[2];
    em->p12[0] = m->L1_guess;
    em->p12[1] = m->L2;
    em->p12[2] = m->L3;
    em->p12[3] = m->m_cable1;
    em->p12[4] = m->m_cable2;
    em->p12[5] = m->m_cable3;
    em->p12[6] = m->m_hook;
    em->p12[7] = m->m_platform;
    em->p12[8] = m->I_platform[0];
    em->p12[9] = m->I_platform[1];
    em->p12[10] = m->I_platform[2];
    em->p12[11] = m->m_load;
    em->g = m->g;
    em->u[0] = m->F_x;
    em->u[1] = m->F_y;
    em->u[2] = m->tau_z;
}

/* Full-order index of state i of the current EKF. */
static int full_index(const EstModel *em, int i)
{
    return em->full ? i : PLATFORM_STATES[i];
}

static void write_outputs(ModelData *m, const EstModel *em)
{
    const int nq = est_nq(em);
    double R2[9], w2[3];
    int i;
    est_platform_frame(em, m->x, R2, w2);
    if (m->imu_seen) {
        cf_relative(m->cf_tilt, m->imu_filtered + 3, R2, w2, m->q_load_cf, m->qd_load_cf);
    } else {
        m->q_load_cf[0] = m->q_hat_start[5];
        m->q_load_cf[1] = m->q_hat_start[6];
        m->qd_load_cf[0] = m->qd_hat_start[5];
        m->qd_load_cf[1] = m->qd_hat_start[6];
    }
    for (i = 0; i < nq; i++) {
        m->q_hat[i] = m->x[i];
        m->qd_hat[i] = m->x[nq + i];
    }
    if (!em->full) {
        m->q_hat[5] = m->q_load_cf[0];
        m->q_hat[6] = m->q_load_cf[1];
        m->qd_hat[5] = m->qd_load_cf[0];
        m->qd_hat[6] = m->qd_load_cf[1];
    }
    m->L1_hat = m->x[2 * nq];
}

static void start_state(ModelData *m)
{
    EstModel em;
    int n, nq, i;
    setup_model(m, &em);
    n = est_nx(&em);
    nq = est_nq(&em);
    m->n_x = n;
    memset(m->x, 0, sizeof m->x);
    memset(m->P, 0, sizeof m->P);
    for (i = 0; i < nq; i++) {
        m->x[i] = m->q_hat_start[i];
        m->x[nq + i] = m->qd_hat_start[i];
    }
    m->x[2 * nq] = m->L1_guess;
    for (i = 0; i < n; i++) {
        m->P[i * n + i] = m->P0_diag[full_index(&em, i)];
    }
    for (i = 0; i < N_STREAMS; i++) {
        rng_seed(m->rng + 4 * i, (unsigned long long)m->seed, (unsigned long long)i);
        m->next_sample[i] = 0.0;
        m->warned[i] = 0;
    }
    m->started = 0;
    m->imu_seen = 0;
    m->held = 0;
    m->iv_open = 0;
    m->u_last[0] = m->F_x;            /* the plant's initial outputs use its initial inputs */
    m->u_last[1] = m->F_y;
    m->u_last[2] = m->tau_z;
    memset(m->z_held, 0, sizeof m->z_held);
    memset(m->cf_tilt, 0, sizeof m->cf_tilt);
    memset(m->lpf_state, 0, sizeof m->lpf_state);
    memset(m->imu_filtered, 0, sizeof m->imu_filtered);
    lpf_design(m->f_lpf, m->rate_imu, m->lpf_coef);
    write_outputs(m, &em);
}

void model_outputs(ModelData *m)
{
    /* Initialization mode: the outputs are those of the start estimate. */
    start_state(m);
}

ModelStatus model_check(const ModelData *m, const ModelLogger *logger)
{
    if (!(m->f_lpf < 0.5 * m->rate_imu)) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "f_lpf = %.17g must be below half the IMU sample rate rate_imu = %.17g",
                  m->f_lpf, m->rate_imu);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

ModelStatus model_initialize(ModelData *m, const ModelLogger *logger)
{
    (void)logger;
    start_state(m);
    return MODEL_OK;
}

/* Is a sample of stream s due in [t, t + h)? Advances the stream's schedule. */
static int sample_due(ModelData *m, int s, double t, double h, const ModelLogger *logger)
{
    const double rate = stream_rate(m, s), tol = 1e-6 * h;
    double k = m->next_sample[s], k_next;
    if (!(k / rate < t + h - tol)) return 0;
    k_next = ceil((t + h - tol) * rate);
    if (k_next - k > 1.0 && !m->warned[s]) {
        m->warned[s] = 1;
        model_log(logger, MODEL_WARNING, "logStatusWarning",
                  "%s = %g is above the communication rate 1/%g: one sample per step is taken",
                  STREAM_NAMES[s], rate, h);
    }
    m->next_sample[s] = k_next > k + 1.0 ? k_next : k + 1.0;
    return 1;
}

static double noisy(ModelData *m, int s, double value, double sigma)
{
    return m->noise_on ? value + sigma * rng_normal(m->rng + 4 * s) : value;
}

static void sample(ModelData *m, const int due[N_STREAMS])
{
    int i;
    if (due[STREAM_FC]) {
        for (i = 0; i < 3; i++) m->z_held[i] = noisy(m, STREAM_FC, m->v_platform_body[i], m->sigma_v);
        for (i = 0; i < 2; i++) {
            m->z_held[3 + i] = noisy(m, STREAM_FC, m->euler_platform[i], m->sigma_att);
        }
    }
    if (due[STREAM_MAG]) {
        m->z_held[5] = ekf_wrap_angle(noisy(m, STREAM_MAG, m->euler_platform[2], m->sigma_yaw));
    }
    if (due[STREAM_IMU]) {
        for (i = 0; i < 3; i++) {
            m->z_held[6 + i] = noisy(m, STREAM_IMU, m->imu_load_acc[i], m->sigma_acc);
            m->z_held[9 + i] = noisy(m, STREAM_IMU, m->imu_load_gyro[i], m->sigma_gyro);
        }
    }
}

/* The measurement model at t.
 * The specific force is predicted with the wrench u_last that produced the plant's
 * accelerations at t. It measures qdd, and the process model's qdd carries the white process
 * noise w of the rates (spectral density Q_qd): over one step h its mean has the covariance
 * diag(Q_qd) / h, which enters the specific force through Hacc = d(acc)/dqdd. Its noise
 * covariance is therefore V_acc + Hacc diag(Q_qd / h) Hacc^T, a full 3 x 3 block (its
 * correlation with the propagation's noise is neglected). With the sensor's variance alone
 * the EKF trusts the accelerometer as an exact reading of its own model's accelerations,
 * against its own process noise. L1 is held (Schmidt consider state) for L1_hold after the
 * start. */
static int correct(ModelData *m, const EstModel *em_step, const int due[N_STREAMS], double t,
                   double h)
{
    EstModel em_meas = *em_step;
    const EstModel *em = &em_meas;
    const int n = est_nx(em), nq = est_nq(em);
    double z_pred[EST_NZ], H_all[EST_NZ * 15], z[EST_NZ], hx[EST_NZ], H[EST_NZ * 15];
    double V[EST_NZ * EST_NZ], Hacc[3 * 7];
    int rows[EST_NZ], wrap[EST_NZ], consider[EKF_MAX_N] = {0}, nr = 0, i, j, k, rc;
    if (due[STREAM_FC]) for (i = 0; i < 5; i++) rows[nr++] = i;
    if (due[STREAM_MAG]) rows[nr++] = 5;
    if (due[STREAM_IMU] && em->full) for (i = 6; i < EST_NZ; i++) rows[nr++] = i;
    if (nr == 0) return 0;
    memcpy(em_meas.u, m->u_last, sizeof em_meas.u);
    if ((rc = est_measure(em, m->x, z_pred, H_all, Hacc)) != 0) return rc;
    memset(V, 0, (size_t)(nr * nr) * sizeof(double));
    for (i = 0; i < nr; i++) {
        const int r = rows[i];
        z[i] = m->z_held[r];
        hx[i] = z_pred[r];
        V[i * nr + i] = m->V_diag[r];
        wrap[i] = Z_IS_ANGLE[r];
        memcpy(H + i * n, H_all + r * n, (size_t)n * sizeof(double));
    }
    for (i = 0; i < nr; i++) {               /* + Hacc diag(Q_qd / h) Hacc^T on the acc rows */
        const int ri = rows[i] - 6;
        if (ri < 0 || ri > 2) continue;
        for (j = 0; j < nr; j++) {
            const int rj = rows[j] - 6;
            double s = 0.0;
            if (rj < 0 || rj > 2) continue;
            for (k = 0; k < nq; k++) s += Hacc[ri * 7 + k] * m->Q_full[nq + k] / h * Hacc[rj * 7 + k];
            V[i * nr + j] += s;
        }
    }
    consider[n - 1] = t < m->t_start + m->L1_hold - 1e-6 * h;   /* L1 is the last state */
    return ekf_correct(n, nr, m->x, m->P, z, hx, H, V, wrap, consider);
}

static void load_filter(ModelData *m)
{
    int i;
    if (!m->imu_seen) {
        for (i = 0; i < 6; i++) lpf_reset(m->lpf_coef, m->lpf_state + 2 * i, m->z_held[6 + i]);
    }
    for (i = 0; i < 6; i++) {
        m->imu_filtered[i] = lpf_step(m->lpf_coef, m->lpf_state + 2 * i, m->z_held[6 + i]);
    }
    cf_step(m->cf_tilt, m->imu_filtered, m->imu_filtered + 3, m->alpha_cf, 1.0 / m->rate_imu,
            !m->imu_seen);
    m->imu_seen = 1;
}

/* P_propagation 3: P over the interval [t0, t] since the last correction (or the first step,
 * or the last interval closed after IV_MAX_STEPS steps) in one transition, before the
 * correction at t. Over the interval the wrench u(s) is a
 * piecewise constant input and F(x, u) is affine in u at fixed x (qdd is), so its time average
 * at a fixed x is F(x, u_mean) with u_mean the time average of the wrench. The state's part is
 * averaged by the trapezoid rule: F = (F(x(t0), u_mean) + F(x(t), u_mean)) / 2 (x(t0) after
 * the correction at t0, x(t) before the one at t), and P <- Phi P Phi^T + Qd over H = t - t0
 * with the third-order series of P_propagation 1 (ekf_propagate_covariance). */
static int close_interval(ModelData *m, const EstModel *em_step)
{
    EstModel em = *em_step;
    const int n = est_nx(&em), nq = est_nq(&em);
    double F0[EKF_MAX_N * EKF_MAX_N], F1[EKF_MAX_N * EKF_MAX_N], f[EKF_MAX_N];
    int i, rc;
    if (!m->iv_open) return 0;
    m->iv_open = 0;
    if (!(m->iv_time > 0.0)) return 0;
    for (i = 0; i < 3; i++) em.u[i] = m->iv_u[i] / m->iv_time;
    if ((rc = est_process(&em, m->iv_x0, f, F0)) != 0) return rc;
    if ((rc = est_process(&em, m->x, f, F1)) != 0) return rc;
    for (i = 0; i < n * n; i++) F0[i] = 0.5 * (F0[i] + F1[i]);
    return ekf_propagate_covariance(nq, n, F0, em.full ? m->Q_full : m->Q_platform, m->iv_time,
                                    m->P);
}

ModelStatus model_step(ModelData *m, double t, double h, const ModelLogger *logger)
{
    EstModel em;
    int due[N_STREAMS], corrects, mode, s, i, rc;
    setup_model(m, &em);
    /* 3 for the full EKF, corrected by its IMU at (by default) every step: as 1 */
    mode = m->P_propagation == 3 && em.full ? 1 : m->P_propagation;
    if (!m->started) {               /* anchor each schedule at the first step's time */
        for (s = 0; s < N_STREAMS; s++) {
            m->next_sample[s] = ceil(t * stream_rate(m, s) - 1e-6 * h * stream_rate(m, s));
        }
        m->t_start = t;
        m->started = 1;
    }
    for (s = 0; s < N_STREAMS; s++) due[s] = sample_due(m, s, t, h, logger);
    sample(m, due);
    corrects = due[STREAM_FC] || due[STREAM_MAG] || (due[STREAM_IMU] && em.full);
    if (mode == 3 && (corrects || m->iv_steps >= IV_MAX_STEPS || m->iv_time + h > IV_MAX_S * (1.0 + 1e-9))
        && (rc = close_interval(m, &em)) != 0) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "model_step: the EKF's mass matrix lost positive definiteness in the "
                  "covariance's interval ending at t = %.16g (L1_hat = %g)", t,
                  m->x[2 * est_nq(&em)]);
        return MODEL_ERROR;
    }
    if ((rc = correct(m, &em, due, t, h)) != 0) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "model_step: the innovation covariance is not positive definite at t = %.16g "
                  "(pivot %d)", t, rc);
        return MODEL_ERROR;
    }
    if (due[STREAM_IMU]) load_filter(m);
    if (mode == 3) {
        if (!m->iv_open) {                      /* a new interval starts at t */
            memcpy(m->iv_x0, m->x, (size_t)m->n_x * sizeof(double));
            memset(m->iv_u, 0, sizeof m->iv_u);
            m->iv_time = 0.0;
            m->iv_steps = 0;
            m->iv_open = 1;
        }
        for (i = 0; i < 3; i++) m->iv_u[i] += h * em.u[i];
        m->iv_time += h;
        m->iv_steps++;
        rc = ekf_propagate_state(m->n_x, est_process, &em, m->x, t, h, m->n_substeps);
    } else if (mode >= 1) {
        /* 2: the transition is held from the step of the last correction (same h) */
        const EkfTransition held = {m->Phi_held, m->Qa_held, m->Qb_held};
        const int refresh = !m->held || h != m->h_held || due[STREAM_FC] || due[STREAM_MAG]
                            || (due[STREAM_IMU] && em.full);
        rc = ekf_propagate_discrete_2nd(est_nq(&em), m->n_x, est_process, &em,
                                        em.full ? m->Q_full : m->Q_platform, m->x, m->P, t, h,
                                        m->n_substeps, m->P_propagation == 2 ? &held : NULL,
                                        refresh);
        m->held = m->P_propagation == 2 && rc == 0;
        m->h_held = h;
    } else {
        rc = ekf_propagate(m->n_x, est_process, &em, em.full ? m->Q_full : m->Q_platform, m->x,
                           m->P, t, h, m->n_substeps);
    }
    if (rc != 0) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "model_step: the EKF's mass matrix lost positive definiteness in "
                  "[%.16g, %.16g] (L1_hat = %g)", t, t + h, m->x[2 * est_nq(&em)]);
        return MODEL_ERROR;
    }
    for (i = 0; i < m->n_x; i++) {
        if (!isfinite(m->x[i])) {
            model_log(logger, MODEL_ERROR, "logStatusError",
                      "model_step: EKF state %d became %g in the step from t = %.16g to %.16g",
                      i + 1, m->x[i], t, t + h);
            return MODEL_ERROR;
        }
    }
    memcpy(m->u_last, em.u, sizeof m->u_last);
    write_outputs(m, &em);
    return MODEL_OK;
}
