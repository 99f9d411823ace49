/* Plant model glue: the generated equations of motion integrated by the shared RK4.
 * Physics only; the FMI side is fmus/common/fmi2_cs.c. */
#include <math.h>
#include <string.h>

#include "fmu_model.h"
#include "plant_dynamics.h"
#include "plant_model.h"
#include "solver.h"

#define NQ PLANT_NQ

/* The contract's internal "terms" holds exactly one PLANT_TERMS_SIZE array (compile-time check). */
typedef char terms_size_matches[sizeof(((ModelData *)0)->terms) == PLANT_TERMS_SIZE * sizeof(double)
                                ? 1 : -1];

static void pack_parameters(ModelData *m)
{
    double *p = m->pvec;
    p[0] = m->L1; p[1] = m->L2; p[2] = m->L3;
    p[3] = m->m_cable1; p[4] = m->m_cable2; p[5] = m->m_cable3;
    p[6] = m->m_hook; p[7] = m->m_platform;
    p[8] = m->I_platform[0]; p[9] = m->I_platform[1]; p[10] = m->I_platform[2];
    p[11] = m->m_load;
}

/* The suspension point's motion (suspension_input):
 *   0: its acceleration a_suspension comes in, held over the step (a_s is a copy of it);
 *   1: its velocity v_suspension comes in. The model keeps the suspension point's velocity v_s
 *      as state; over a step [t, t + h] the acceleration is a_s = (v_suspension - v_s(t)) / h,
 *      constant, so that v_s(t + h) = v_suspension: the velocity the importer gives is reached at
 *      the end of the step (v_s is set to it, not integrated: no drift). v_s starts at
 *      v_suspension's value at initialization, a_s at 0.
 * Either way a_s is the acceleration of the step just taken (in initialization mode: of the
 * start), and the outputs (F_suspension, imu_load_acc) are of it. */
static void set_suspension_start(ModelData *m)
{
    int i;
    for (i = 0; i < 3; i++) {
        if (m->suspension_input == 1) {
            m->v_s[i] = m->v_suspension[i];
            m->a_s[i] = 0.0;
        } else {
            m->v_s[i] = 0.0;
            m->a_s[i] = m->a_suspension[i];
        }
    }
}

static void set_suspension_step(ModelData *m, double h)
{
    int i;
    for (i = 0; i < 3; i++) {
        m->a_s[i] = m->suspension_input == 1 ? (m->v_suspension[i] - m->v_s[i]) / h
                                             : m->a_suspension[i];
    }
}

static void effective_gravity(const ModelData *m, double g_eff[3])
{
    g_eff[0] = -m->a_s[0];
    g_eff[1] = -m->a_s[1];
    g_eff[2] = -m->g - m->a_s[2];
}

/* The terms at the state m->x (start of a step or end of the last one), from the cache when it
 * holds that state: the end of one step is the start of the next, so each step evaluates M, h
 * and J four times, not five (the same function of the same numbers: the same result). */
static const double *end_terms(ModelData *m, const double g_eff[3], int *rc)
{
    double *key = m->terms_key;
    *rc = 0;
    if (m->terms_valid && memcmp(key, m->x, 2 * NQ * sizeof(double)) == 0
        && memcmp(key + 2 * NQ, m->pvec, 12 * sizeof(double)) == 0
        && memcmp(key + 2 * NQ + 12, g_eff, 3 * sizeof(double)) == 0) {
        return m->terms;
    }
    m->terms_valid = 0;
    *rc = plant_terms(m->x, m->x + NQ, m->pvec, g_eff, m->terms);
    if (*rc != 0) return NULL;
    memcpy(key, m->x, 2 * NQ * sizeof(double));
    memcpy(key + 2 * NQ, m->pvec, 12 * sizeof(double));
    memcpy(key + 2 * NQ + 12, g_eff, 3 * sizeof(double));
    m->terms_valid = 1;
    return m->terms;
}

static void terms_accelerations(const ModelData *m, const double *terms, const double *qd,
                                double *qdd)
{
    const double u[3] = {m->F_x, m->F_y, m->tau_z};
    plant_terms_accelerations(terms, qd, u, m->F_wind_platform, m->F_wind_load, m->d_joint, qdd);
}

/* qdd at m->x through the cache. */
static int end_accelerations(ModelData *m, double *qdd)
{
    double g_eff[3];
    const double *terms;
    int rc;
    effective_gravity(m, g_eff);
    terms = end_terms(m, g_eff, &rc);
    if (terms != NULL) terms_accelerations(m, terms, m->x + NQ, qdd);
    return rc;
}

typedef struct {
    ModelData *m;
    double g_eff[3];
    int first;   /* the next rhs call is the step's first (at m->x itself) */
} StepContext;

static int rhs(void *ctx, double t, const double *x, double *dxdt)
{
    StepContext *c = (StepContext *)ctx;
    double terms[PLANT_TERMS_SIZE];
    const double *tp = terms;
    int rc = 0;
    (void)t;
    memcpy(dxdt, x + NQ, NQ * sizeof(double));
    if (c->first) {
        c->first = 0;
        tp = end_terms(c->m, c->g_eff, &rc);
    } else {
        rc = plant_terms(x, x + NQ, c->m->pvec, c->g_eff, terms);
    }
    if (rc == 0) terms_accelerations(c->m, tp, x + NQ, dxdt + NQ);
    return rc;
}

static void compute_outputs(ModelData *m)
{
    double g_eff[3];
    const double u[3] = {m->F_x, m->F_y, m->tau_z};
    const double *q = m->x, *qd = m->x + NQ;
    pack_parameters(m);
    memcpy(m->q, q, sizeof m->q);
    memcpy(m->qd, qd, sizeof m->qd);
    effective_gravity(m, g_eff);
    plant_model_step_outputs(q, qd, m->qdd, m->pvec, g_eff, &m->g, m->p_platform,
                             m->euler_platform, m->v_platform_body, m->imu_load_gyro,
                             m->imu_load_acc, &m->E_total);
    /* apart from step_outputs, whose numbers stay those of the model before the port */
    plant_model_suspension_force(q, qd, m->qdd, m->pvec, g_eff, u, m->F_wind_platform,
                                 m->F_wind_load, m->F_suspension);
}

void model_outputs(ModelData *m)
{
    /* Initialization mode: the outputs are those of the start state. */
    pack_parameters(m);
    set_suspension_start(m);
    memcpy(m->x, m->q_start, NQ * sizeof(double));
    memcpy(m->x + NQ, m->qd_start, NQ * sizeof(double));
    if (end_accelerations(m, m->qdd) != 0) {
        memset(m->qdd, 0, sizeof m->qdd);
    }
    compute_outputs(m);
}

ModelStatus model_check(const ModelData *m, const ModelLogger *logger)
{
    (void)m;
    (void)logger;
    /* Every rule of this model is a range in the contract (lengths, masses and inertias
     * positive, cable masses and damping non-negative); the shared layer checks those. */
    return MODEL_OK;
}

ModelStatus model_initialize(ModelData *m, const ModelLogger *logger)
{
    pack_parameters(m);
    set_suspension_start(m);
    memcpy(m->x, m->q_start, NQ * sizeof(double));
    memcpy(m->x + NQ, m->qd_start, NQ * sizeof(double));
    if (end_accelerations(m, m->qdd) != 0) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "model_initialize: the mass matrix is not positive definite at q_start");
        return MODEL_ERROR;
    }
    compute_outputs(m);
    return MODEL_OK;
}

ModelStatus model_step(ModelData *m, double t, double h, const ModelLogger *logger)
{
    static const char *names[2] = {"q", "qd"};
    StepContext ctx;
    int i, rc;
    pack_parameters(m);
    ctx.m = m;
    ctx.first = 1;
    set_suspension_step(m, h);
    effective_gravity(m, ctx.g_eff);
    rc = solver_rk4(rhs, &ctx, 2 * NQ, m->x, t, h, m->n_substeps);
    if (rc == 0) rc = end_accelerations(m, m->qdd);
    if (rc != 0) {
        model_log(logger, MODEL_ERROR, "logStatusError",
                  "model_step: the mass matrix lost positive definiteness in [%.16g, %.16g]",
                  t, t + h);
        return MODEL_ERROR;
    }
    for (i = 0; i < 2 * NQ; i++) {
        if (!isfinite(m->x[i])) {
            model_log(logger, MODEL_ERROR, "logStatusError",
                      "model_step: %s[%d] became %g in the step from t = %.16g to %.16g",
                      names[i / NQ], i % NQ + 1, m->x[i], t, t + h);
            return MODEL_ERROR;
        }
    }
    if (m->suspension_input == 1) memcpy(m->v_s, m->v_suspension, sizeof m->v_s);
    compute_outputs(m);
    return MODEL_OK;
}
