/* Crane stand-in model glue: a slewing boom with a compliant tip, integrated by the shared RK4.
 * Physics only; the FMI side is fmus/common/fmi2_cs.c / fmi3_cs.c.
 *
 * State s = [x(3), v(3), psi, W_damper, W_drive]: the tip's position (relative to its start, the
 * origin) and velocity in world axes, the slew angle, and the two work integrals of the energy
 * balance. The rigid boom's tip point is b = centre + R_boom (cos psi, sin psi, 0), turning at
 * psi' = slew_rate (held over a step); the tip obeys
 *     m_tip v' = -k_tip (x - b) - c_tip (v - b') + p.e,
 * W_damper' = c_tip |v - b'|^2 (dissipated) and W_drive' = -(k_tip (x - b) + c_tip (v - b')) . b'
 * (the boom's power into the tip), so that E_tip(t) - E_tip(0) = int p.e . v dt - W_damper + W_drive. */
#include <math.h>
#include <string.h>

#include "fmu_model.h"
#include "solver.h"

#define NS 9

typedef struct {
    const ModelData *m;
} StepContext;

/* The rigid tip point b and its velocity bd at slew angle psi. */
static void boom_point(const ModelData *m, double psi, double b[3], double bd[3])
{
    const double c = cos(psi), s = sin(psi);
    b[0] = m->centre[0] + m->R_boom * c;
    b[1] = m->centre[1] + m->R_boom * s;
    b[2] = m->centre[2];
    bd[0] = -m->R_boom * m->slew_rate * s;
    bd[1] = m->R_boom * m->slew_rate * c;
    bd[2] = 0.0;
}

static int rhs(void *ctx, double t, const double *s, double *ds)
{
    const ModelData *m = ((const StepContext *)ctx)->m;
    double b[3], bd[3];
    int i;
    (void)t;
    boom_point(m, s[6], b, bd);
    ds[6] = m->slew_rate;
    ds[7] = 0.0;
    ds[8] = 0.0;
    for (i = 0; i < 3; i++) {
        const double d = s[i] - b[i], u = s[3 + i] - bd[i];
        const double f_boom = -m->k_tip * d - m->c_tip * u;   /* the boom's force on the tip */
        ds[i] = s[3 + i];
        ds[3 + i] = (f_boom + m->p_e[i]) / m->m_tip;
        ds[7] += m->c_tip * u * u;
        ds[8] += f_boom * bd[i];
    }
    return 0;
}

static void compute_outputs(ModelData *m)
{
    const double *s = m->x;
    double b[3], bd[3], kinetic = 0.0, spring = 0.0;
    int i;
    boom_point(m, s[6], b, bd);
    for (i = 0; i < 3; i++) {
        m->p_f[i] = s[3 + i];
        m->tip_position[i] = s[i];
        m->tip_deflection[i] = s[i] - b[i];
        kinetic += s[3 + i] * s[3 + i];
        spring += m->tip_deflection[i] * m->tip_deflection[i];
    }
    m->slew_angle = s[6];
    m->E_tip = 0.5 * m->m_tip * kinetic + 0.5 * m->k_tip * spring;
    m->W_damper = s[7];
    m->W_drive = s[8];
}

/* The start state: the tip at the origin, in equilibrium under F_static (the boom's tip point at
 * -F_static / k_tip), moving with the boom. */
static void start_state(ModelData *m)
{
    const double c0 = cos(m->slew_angle_start), s0 = sin(m->slew_angle_start);
    double b[3], bd[3];
    int i;
    m->centre[0] = -m->F_static[0] / m->k_tip - m->R_boom * c0;
    m->centre[1] = -m->F_static[1] / m->k_tip - m->R_boom * s0;
    m->centre[2] = -m->F_static[2] / m->k_tip;
    memset(m->x, 0, sizeof m->x);
    m->x[6] = m->slew_angle_start;
    boom_point(m, m->x[6], b, bd);
    for (i = 0; i < 3; i++) m->x[3 + i] = bd[i];
}

void model_outputs(ModelData *m)
{
    /* Initialization mode: the outputs are those of the start state. */
    start_state(m);
    compute_outputs(m);
}

ModelStatus model_check(const ModelData *m, const ModelLogger *logger)
{
    (void)m;
    (void)logger;
    /* Every rule is a range in the contract (R_boom, m_tip, k_tip positive, c_tip non-negative). */
    return MODEL_OK;
}

ModelStatus model_initialize(ModelData *m, const ModelLogger *logger)
{
    (void)logger;
    start_state(m);
    compute_outputs(m);
    return MODEL_OK;
}

ModelStatus model_step(ModelData *m, double t, double h, const ModelLogger *logger)
{
    static const char *names[NS] = {"x[1]", "x[2]", "x[3]", "v[1]", "v[2]", "v[3]", "psi",
                                    "W_damper", "W_drive"};
    StepContext ctx;
    int i;
    ctx.m = m;
    if (solver_rk4(rhs, &ctx, NS, m->x, t, h, m->n_substeps) != 0) {
        model_log(logger, MODEL_ERROR, "logStatusError", "model_step: the RK4 solver refused the step");
        return MODEL_ERROR;
    }
    for (i = 0; i < NS; i++) {
        if (!isfinite(m->x[i])) {
            model_log(logger, MODEL_ERROR, "logStatusError",
                      "model_step: %s became %g in the step from t = %.16g to %.16g",
                      names[i], m->x[i], t, t + h);
            return MODEL_ERROR;
        }
    }
    compute_outputs(m);
    return MODEL_OK;
}
