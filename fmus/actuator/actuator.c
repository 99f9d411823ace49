/* Actuator-map model: thrust allocation (allocation.c) with rotor failures, the motor command
 * of eq 9, a first-order motor lag and the energy metric of eq 34. Physics only; the FMI side
 * is fmus/common/fmi2_cs.c.
 *
 * One source serves every actuator contract (fmus/actuator/contract.py): the number of motors
 * N, the wrench rows W of A and the rows commanded by u_cmd = [F_x F_y tau_z] are constants
 * of the generated model_variables.h. The rows of A that u_cmd does not command (omni8: F_z,
 * tau_x, tau_y) are held at zero.
 *
 * One communication step [t, t + h]:
 *   1. motor_ok changed since the last step: re-test the span (alloc_span_ok) and log the
 *      change once, with t and the failed motors;
 *   2. allocate from the inputs held at t (zero-order hold): F_setpoint = alloc_solve(u_cmd),
 *      with warm_start warm-started from the bound state of the previous step's allocation
 *      (alloc_solve_warm: the guess is verified by the KKT conditions, the cold solver is the
 *      fallback);
 *   3. motor lag, integrated exactly for the held set-point:
 *        F(t + h) = F_sp + (F(t) - F_sp) exp(-h / tau_motor)     (tau_motor = 0: F = F_sp);
 *      a failed motor's thrust is 0 at once (a hard failure, not a spin-down);
 *   4. outputs at t + h from the actual thrusts: u = A F, omega_i = eq 9 (clamped), and
 *      E_metric += h * sum_i F_i omega_i (eq 34 with the communication step as dt and the
 *      end-of-step values; exact for tau_motor = 0, where F is constant over the step). */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "allocation.h"
#include "fmu_model.h"

#define N ACT_N_MOTOR
#define W ACT_N_WRENCH

#if ACT_N_MOTOR > ALLOC_MAX_MOTOR || ACT_N_WRENCH > ALLOC_MAX_WRENCH || \
    ACT_N_WRENCH != 3 + ACT_N_HELD
#error "the actuator contract does not fit allocation.h (N <= 16, W <= 6, W = 3 + held rows)"
#endif

static const int CMD_ROWS[3] = ACT_CMD_ROWS;
static const char *const CMD_NAMES[3] = {"F_x", "F_y", "tau_z"};

/* When a message happened: "at initialization" or "t = ...", formatted only when a message
 * is written (formatting a double costs more than a whole allocation). */
typedef struct {
    int init;
    double t;
    char text[48];
} When;

static const char *when_text(When *w)
{
    if (w->init)
        snprintf(w->text, sizeof w->text, "at initialization");
    else
        snprintf(w->text, sizeof w->text, "t = %.16g", w->t);
    return w->text;
}

/* Cone test for the log's list of lost directions: a bound this large makes the box
 * constraint irrelevant for a unit wrench. */
#define PROBE_F_MAX 1e6

static int is_commanded(int row)
{
    int j;
    for (j = 0; j < 3; j++)
        if (CMD_ROWS[j] == row) return 1;
    return 0;
}

static void make_config(const ModelData *m, AllocConfig *cfg)
{
    int k, i, j;
    memset(cfg, 0, sizeof *cfg);
    cfg->n_wrench = W;
    cfg->n_motor = N;
    for (k = 0; k < W; k++)
        for (i = 0; i < N; i++) cfg->A[k * N + i] = m->A[k][i];
    cfg->F_max = m->F_max;
    cfg->mode = m->mode;
    for (j = 0; j < 3; j++) cfg->weight[CMD_ROWS[j]] = m->w_fallback[j];
#if ACT_N_HELD > 0
    for (k = 0, j = 0; k < W; k++) {
        if (is_commanded(k)) continue;
        cfg->weight[k] = m->w_held[j++];
        cfg->held_mask |= 1u << k;
    }
#else
    (void)is_commanded;
#endif
}

static unsigned ok_mask(const ModelData *m)
{
    unsigned mask = 0u;
    int i;
    for (i = 0; i < N; i++)
        if (m->motor_ok[i]) mask |= 1u << i;
    return mask;
}

/* "2, 6" (1-based motor numbers), or "none". */
static void failed_list(const ModelData *m, char *buf, size_t size)
{
    size_t len = 0;
    int i;
    buf[0] = '\0';
    for (i = 0; i < N; i++) {
        if (m->motor_ok[i]) continue;
        len += (size_t)snprintf(buf + len, len < size ? size - len : 0, "%s%d",
                                len ? ", " : "", i + 1);
    }
    if (len == 0) snprintf(buf, size, "none");
}

/* The commanded directions +-e_k that no nonnegative thrust of the working motors produces. */
static void lost_directions(const ModelData *m, const AllocConfig *cfg, char *buf, size_t size)
{
    AllocConfig probe = *cfg;
    AllocInfo info;
    size_t len = 0;
    int j, s;
    probe.mode = ALLOC_MODE_DIRECTION;
    probe.F_max = PROBE_F_MAX;
    buf[0] = '\0';
    for (j = 0; j < 3; j++) {
        for (s = 1; s >= -1; s -= 2) {
            double u[ALLOC_MAX_WRENCH] = {0.0}, F[ALLOC_MAX_MOTOR];
            int sat;
            u[CMD_ROWS[j]] = (double)s;
            if (alloc_solve_ex(&probe, u, m->motor_ok, F, NULL, &sat, &info) != ALLOC_OK ||
                info.scale < 0.5) {
                len += (size_t)snprintf(buf + len, len < size ? size - len : 0, "%s%c%s",
                                        len ? ", " : "", s > 0 ? '+' : '-', CMD_NAMES[j]);
            }
        }
    }
    if (len == 0) snprintf(buf, size, "none found by probing");
}

/* Step 1: re-test the span when motor_ok changed; log the change once. */
static ModelStatus update_span(ModelData *m, const AllocConfig *cfg, When *at,
                               const ModelLogger *logger)
{
    char failed[4 * ALLOC_MAX_MOTOR + 8], lost[96];
    const unsigned mask = ok_mask(m);
    const char *when;
    int span;
    if (mask == m->ok_mask) return MODEL_OK;
    when = when_text(at);
    span = alloc_span_ok(cfg, m->motor_ok);
    if (span < 0) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "%s: the span test of the working motors failed (allocation error %d)", when,
                  span);
        return MODEL_ERROR;
    }
    failed_list(m, failed, sizeof failed);
    if (!span && !m->span_lost) {
        lost_directions(m, cfg, lost, sizeof lost);
        model_log(logger, MODEL_WARNING, "logStatusWarning",
                  "%s: span lost: with motor(s) %s failed, the working motors no longer span "
                  "the commanded wrench space (unattainable alone: %s); span_lost = true", when,
                  failed, lost);
    } else if (span && m->span_lost) {
        model_log(logger, MODEL_OK, "logEvents",
                  "%s: span regained: failed motor(s) %s; span_lost = false", when, failed);
    } else {
        model_log(logger, MODEL_OK, "logEvents",
                  "%s: motor_ok changed: failed motor(s) %s; the working motors %s", when,
                  failed, span ? "still span the commanded wrench space" : "still do not span");
    }
    m->ok_mask = mask;
    m->span_lost = !span;
    return MODEL_OK;
}

/* Step 2: F_setpoint and saturated from the held command. */
static ModelStatus allocate(ModelData *m, const AllocConfig *cfg, When *at,
                            const ModelLogger *logger)
{
    double u_full[ALLOC_MAX_WRENCH] = {0.0};
    int j, rc, sat = 1;
    for (j = 0; j < 3; j++) u_full[CMD_ROWS[j]] = m->u_cmd[j];
    rc = m->warm_start ? alloc_solve_warm(cfg, u_full, m->motor_ok, m->alloc_state,
                                          m->F_setpoint, NULL, &sat, NULL)
                       : alloc_solve(cfg, u_full, m->motor_ok, m->F_setpoint, NULL, &sat);
    m->saturated = sat;
    if (rc != ALLOC_OK) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "%s: the allocation of u_cmd = [%.17g, %.17g, %.17g] failed (error %d)",
                  when_text(at),
                  m->u_cmd[0], m->u_cmd[1], m->u_cmd[2], rc);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

/* Step 4 (without the energy sum): outputs from the actual thrusts F_motor. */
static void compute_outputs(ModelData *m, When *at, const ModelLogger *logger)
{
    int i, j, first = -1, clamped;
    double sum;
    for (j = 0; j < 3; j++) {
        for (sum = 0.0, i = 0; i < N; i++) sum += m->A[CMD_ROWS[j]][i] * m->F_motor[i];
        m->u[j] = sum;
    }
#if ACT_N_HELD > 0
    {
        int k, h = 0;
        for (k = 0; k < W; k++) {
            if (is_commanded(k)) continue;
            for (sum = 0.0, i = 0; i < N; i++) sum += m->A[k][i] * m->F_motor[i];
            m->u_held[h++] = sum;
        }
    }
#endif
    m->omega_clamped = 0;
    for (i = 0; i < N; i++) {
        m->omega_motor[i] = motor_omega_peak(m->poly, m->F_peak, m->F_motor[i], &clamped);
        if (clamped && first < 0) first = i;
    }
    if (first >= 0) {
        m->omega_clamped = 1;
        if (!m->clamp_logged && logger != NULL) {
            model_log(logger, MODEL_WARNING, "logStatusWarning",
                      "%s: motor %d thrust %.6g N is above F_peak = %.6g N, the top of eq 9's "
                      "valid range [0, F_peak]: omega_motor is clamped to omega(F_peak) = %.6g "
                      "(omega_clamped flags every such step; logged once)", when_text(at),
                      first + 1,
                      m->F_motor[first], m->F_peak, motor_omega(m->poly, m->F_peak, NULL));
            m->clamp_logged = 1;
        }
    }
}

/* The state of initialization mode: motors settled on the allocation of the start inputs. */
static ModelStatus settle(ModelData *m, const ModelLogger *logger)
{
    When at = {1, 0.0, ""};
    AllocConfig cfg;
    ModelStatus st;
    int i;
    m->F_peak = motor_poly_peak(m->poly);
    for (i = 0; i < N; i++) m->alloc_state[i] = ALLOC_STATE_UNKNOWN; /* a cold start */
    m->ok_mask = (1u << N) - 1u;  /* as if all had worked before: failures get logged */
    m->span_lost = 0;
    m->clamp_logged = 0;
    m->E_metric = 0.0;
    make_config(m, &cfg);
    st = update_span(m, &cfg, &at, logger);
    if (st != MODEL_ERROR) st = allocate(m, &cfg, &at, logger);
    memcpy(m->F_motor, m->F_setpoint, sizeof m->F_motor);
    compute_outputs(m, &at, logger);
    return st;
}

void model_outputs(ModelData *m)
{
    (void)settle(m, NULL);
}

ModelStatus model_check(const ModelData *m, const ModelLogger *logger)
{
    AllocConfig cfg;
    /* Ranges are in the contract (F_max > 0, weights > 0, A finite, mode in {0, 1},
     * tau_motor >= 0) and checked by the shared layer; these are the rules beyond them. */
    if (!(m->poly[3] > 0.0)) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "poly[4] = %.17g: eq 9 must increase at F = 0 (d omega/dF = poly[4] > 0), "
                  "otherwise no thrust has a valid motor command", m->poly[3]);
        return MODEL_ERROR;
    }
    make_config(m, &cfg);
    if (alloc_config_check(&cfg) != ALLOC_OK) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "the allocator refused F_max = %g, mode = %d, A or the weights", m->F_max,
                  m->mode);
        return MODEL_ERROR;
    }
    return MODEL_OK;
}

ModelStatus model_initialize(ModelData *m, const ModelLogger *logger)
{
    ModelStatus st = settle(m, logger);
    if (st != MODEL_ERROR && m->F_max > m->F_peak) {
        model_log(logger, MODEL_WARNING, "logStatusWarning",
                  "F_max = %g N is above F_peak = %.6g N, the top of eq 9's valid range: "
                  "thrusts above F_peak get omega(F_peak) = %.6g and set omega_clamped",
                  m->F_max, m->F_peak, motor_omega(m->poly, m->F_peak, NULL));
    }
    return st == MODEL_ERROR ? MODEL_ERROR : MODEL_OK;
}

ModelStatus model_step(ModelData *m, double t, double h, const ModelLogger *logger)
{
    AllocConfig cfg;
    When at = {0, 0.0, ""}, at_end = {0, 0.0, ""};
    double sum = 0.0;
    int i;
    at.t = t;
    at_end.t = t + h;
    make_config(m, &cfg);
    if (update_span(m, &cfg, &at, logger) == MODEL_ERROR) return MODEL_ERROR;
    if (allocate(m, &cfg, &at, logger) == MODEL_ERROR) return MODEL_ERROR;
    if (m->tau_motor > 0.0) {
        const double decay = exp(-h / m->tau_motor);
        for (i = 0; i < N; i++) {
            m->F_motor[i] = m->motor_ok[i]
                ? m->F_setpoint[i] + (m->F_motor[i] - m->F_setpoint[i]) * decay : 0.0;
        }
    } else {
        memcpy(m->F_motor, m->F_setpoint, sizeof m->F_motor);
    }
    compute_outputs(m, &at_end, logger);
    for (i = 0; i < N; i++) sum += m->F_motor[i] * m->omega_motor[i];
    m->E_metric += h * sum;
    return MODEL_OK;
}
