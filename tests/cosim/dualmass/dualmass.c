/* The coupled dual-mass oscillator of the coupling tests: two FMI 2.0 FMUs (Model Exchange and
 * Co-Simulation in one binary), the instantiation token "{dualmass-mass1}" or "{dualmass-mass2}"
 * selecting the model. tests/cosim/dualmass/fmus.py describes the same value references.
 *
 *   mass1   m x'' = F - k x - c v          input F (the coupling force), outputs x, v
 *   mass2   m x'' = -k x - c v - F,  F = kc (x - x1) + cc (v - v1)
 *                                          inputs x1, v1 (the motion of mass 1), outputs x, v and F
 *                                          (F feeds through from x1, v1)
 *
 * Co-Simulation integrates by classical RK4 with substeps of at most h_int (default 1e-4 s), so
 * that the error left is the coupling's. Inputs are held over a step unless the master gives their
 * derivatives (fmi2SetRealInputDerivatives, canInterpolateInputs): then u(t + s) = u + du s +
 * ddu s^2 / 2 over the step; setting an input's value clears its derivatives. The FMU state (get,
 * set, free; not serialized) is one copy of the model struct.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

enum { MASS1, MASS2, N_MODELS };
static const char *const TOKENS[N_MODELS] = {"{dualmass-mass1}", "{dualmass-mass2}"};

#define NR 16
/* value references of mass1 */
enum { M1_X = 1, M1_V, M1_DX, M1_DV, M1_F, M1_M, M1_K, M1_C, M1_X0, M1_V0, M1_H };
/* value references of mass2 */
enum { M2_X = 1, M2_V, M2_DX, M2_DV, M2_X1, M2_V1, M2_F, M2_M, M2_K, M2_C, M2_KC, M2_CC, M2_X0, M2_V0, M2_H };

typedef struct {
    int kind;
    double time;
    double r[NR];
    double du[NR], ddu[NR]; /* input derivatives over the current step (Co-Simulation) */
} Model;

typedef struct {
    Model m;
    int cs;
    fmi2CallbackFunctions cb;
    char name[64];
} Instance;

static void start(Model *m, int kind) {
    double *r = m->r;
    memset(m, 0, sizeof *m);
    m->kind = kind;
    if (kind == MASS1) {
        r[M1_M] = 1.0, r[M1_K] = 10.0, r[M1_C] = 0.2, r[M1_X0] = 0.0, r[M1_V0] = 0.0, r[M1_H] = 1e-4;
    } else {
        r[M2_M] = 1.0, r[M2_K] = 20.0, r[M2_C] = 0.3, r[M2_KC] = 10.0, r[M2_CC] = 0.5;
        r[M2_X0] = 0.5, r[M2_V0] = 0.0, r[M2_H] = 1e-4;
    }
}

static double input(const Model *m, int vr, double s) { return m->r[vr] + m->du[vr] * s + 0.5 * m->ddu[vr] * s * s; }

static double coupling_force(const Model *m, const double x[2], double s) {
    const double *r = m->r;
    return r[M2_KC] * (x[0] - input(m, M2_X1, s)) + r[M2_CC] * (x[1] - input(m, M2_V1, s));
}

/* dx/dt at s seconds into the step (the states in x) */
static void rhs(const Model *m, double s, const double x[2], double dx[2]) {
    const double *r = m->r;
    dx[0] = x[1];
    if (m->kind == MASS1)
        dx[1] = (input(m, M1_F, s) - r[M1_K] * x[0] - r[M1_C] * x[1]) / r[M1_M];
    else
        dx[1] = (-r[M2_K] * x[0] - r[M2_C] * x[1] - coupling_force(m, x, s)) / r[M2_M];
}

/* the derivatives and (mass2) the coupling force from the states and the inputs now */
static void evaluate(Model *m) {
    double x[2] = {m->r[1], m->r[2]}, dx[2];
    rhs(m, 0.0, x, dx);
    m->r[3] = dx[0], m->r[4] = dx[1];
    if (m->kind == MASS2) m->r[M2_F] = coupling_force(m, x, 0.0);
}

static void rk4(Model *m, double h) {
    double hmax = m->r[m->kind == MASS1 ? M1_H : M2_H];
    int n = (int)ceil(h / hmax - 1e-9);
    double dt, x[2] = {m->r[1], m->r[2]}, k1[2], k2[2], k3[2], k4[2], y[2];
    if (n < 1) n = 1;
    dt = h / n;
    for (int j = 0; j < n; j++) {
        double s = j * dt;
        rhs(m, s, x, k1);
        for (int i = 0; i < 2; i++) y[i] = x[i] + 0.5 * dt * k1[i];
        rhs(m, s + 0.5 * dt, y, k2);
        for (int i = 0; i < 2; i++) y[i] = x[i] + 0.5 * dt * k2[i];
        rhs(m, s + 0.5 * dt, y, k3);
        for (int i = 0; i < 2; i++) y[i] = x[i] + dt * k3[i];
        rhs(m, s + dt, y, k4);
        for (int i = 0; i < 2; i++) x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    m->r[1] = x[0], m->r[2] = x[1];
    /* the inputs at the end of the step, so that the outputs there see them */
    for (int vr = 0; vr < NR; vr++) {
        if (m->du[vr] != 0.0 || m->ddu[vr] != 0.0) m->r[vr] = input(m, vr, h);
        m->du[vr] = m->ddu[vr] = 0.0;
    }
}

static int is_input(const Model *m, fmi2ValueReference vr) {
    return m->kind == MASS1 ? vr == M1_F : (vr == M2_X1 || vr == M2_V1);
}

static fmi2Status fail(Instance *c, const char *msg) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s", msg);
    return fmi2Error;
}

/* -- common ------------------------------------------------------------------------------ */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c, (void)on, (void)n, (void)cat;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String resources,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    int kind = -1;
    Instance *c;
    (void)resources, (void)visible, (void)logging;
    for (int k = 0; k < N_MODELS; k++)
        if (guid && strcmp(guid, TOKENS[k]) == 0) kind = k;
    if (kind < 0) return NULL;
    c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    start(&c->m, kind);
    c->cs = type == fmi2CoSimulation;
    if (cb) c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stop_defined, fmi2Real stop) {
    (void)tol_defined, (void)tol, (void)stop_defined, (void)stop;
    ((Instance *)c)->m.time = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Model *m = &((Instance *)c)->m;
    int x0 = m->kind == MASS1 ? M1_X0 : M2_X0, v0 = m->kind == MASS1 ? M1_V0 : M2_V0;
    m->r[1] = m->r[x0], m->r[2] = m->r[v0];
    evaluate(m);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    (void)c;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *i = c;
    start(&i->m, i->m.kind);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real value[]) {
    Instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR) return fail(i, "fmi2GetReal: unknown value reference");
        value[k] = vr[k] == 0 ? i->m.time : i->m.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real value[]) {
    Instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] == 0 || vr[k] >= NR) return fail(i, "fmi2SetReal: unknown value reference");
        i->m.r[vr[k]] = value[k];
        i->m.du[vr[k]] = i->m.ddu[vr[k]] = 0.0;
    }
    evaluate(&i->m);
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    (void)vr, (void)v;
    return n ? fail(c, "fmi2GetInteger: no Integer variables") : fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr, (void)v;
    return n ? fail(c, "fmi2SetInteger: no Integer variables") : fmi2OK;
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr, (void)v;
    return n ? fail(c, "fmi2GetBoolean: no Boolean variables") : fmi2OK;
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr, (void)v;
    return n ? fail(c, "fmi2SetBoolean: no Boolean variables") : fmi2OK;
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr, (void)v;
    return n ? fail(c, "fmi2GetString: no String variables") : fmi2OK;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr, (void)v;
    return n ? fail(c, "fmi2SetString: no String variables") : fmi2OK;
}

/* -- FMU state: one copy of the model ---------------------------------------------------- */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    Instance *i = c;
    if (*s == NULL) *s = malloc(sizeof(Model));
    if (*s == NULL) return fail(i, "fmi2GetFMUstate: out of memory");
    memcpy(*s, &i->m, sizeof(Model));
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    Instance *i = c;
    if (s == NULL) return fail(i, "fmi2SetFMUstate: NULL state");
    memcpy(&i->m, s, sizeof(Model));
    return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    (void)c;
    if (s) {
        free(*s);
        *s = NULL;
    }
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    (void)s, (void)size;
    return fail(c, "fmi2SerializedFMUstateSize: not supported");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s, (void)b, (void)n;
    return fail(c, "fmi2SerializeFMUstate: not supported");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)b, (void)n, (void)s;
    return fail(c, "fmi2DeSerializeFMUstate: not supported");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[],
                                        fmi2Real dz[]) {
    (void)u, (void)nu, (void)z, (void)nz, (void)dv, (void)dz;
    return fail(c, "fmi2GetDirectionalDerivative: not supported");
}

/* -- Model Exchange ------------------------------------------------------------------------ */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    (void)c;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = fmi2False;
    info->nextEventTime = 0.0;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    (void)c;
    return fmi2OK;
}
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean no_set, fmi2Boolean *enter, fmi2Boolean *term) {
    (void)c, (void)no_set;
    *enter = fmi2False;
    *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    ((Instance *)c)->m.time = t;
    return fmi2OK;
}
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Model *m = &((Instance *)c)->m;
    if (nx != 2) return fail(c, "fmi2SetContinuousStates: the model has 2 states");
    m->r[1] = x[0], m->r[2] = x[1];
    evaluate(m);
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Model *m = &((Instance *)c)->m;
    if (nx != 2) return fail(c, "fmi2GetDerivatives: the model has 2 states");
    dx[0] = m->r[3], dx[1] = m->r[4];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    (void)z;
    return nz ? fail(c, "fmi2GetEventIndicators: the model has no event indicators") : fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Model *m = &((Instance *)c)->m;
    if (nx != 2) return fail(c, "fmi2GetContinuousStates: the model has 2 states");
    x[0] = m->r[1], x[1] = m->r[2];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)c;
    for (size_t k = 0; k < nx; k++) x[k] = 1.0;
    return fmi2OK;
}

/* -- Co-Simulation ------------------------------------------------------------------------- */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    Instance *i = c;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= NR || !is_input(&i->m, vr[k])) return fail(i, "fmi2SetRealInputDerivatives: not an input");
        if (order[k] == 1)
            i->m.du[vr[k]] = value[k];
        else if (order[k] == 2)
            i->m.ddu[vr[k]] = value[k];
        else
            return fail(i, "fmi2SetRealInputDerivatives: order must be 1 or 2");
    }
    return fmi2OK;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr, (void)order, (void)value;
    return n ? fail(c, "fmi2GetRealOutputDerivatives: not supported") : fmi2OK;
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior) {
    Instance *i = c;
    char msg[160];
    (void)no_prior;
    if (fabs(t - i->m.time) > 1e-9 * fmax(1.0, fabs(t))) {
        snprintf(msg, sizeof msg, "fmi2DoStep: expected communication point %.16f but was %.16f", i->m.time, t);
        return fail(i, msg);
    }
    rk4(&i->m, h);
    i->m.time = t + h;
    evaluate(&i->m);
    return fmi2OK;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return fail(c, "fmi2CancelStep: not supported"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    (void)s, (void)v;
    return fail(c, "fmi2GetStatus: not supported");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    if (s != fmi2LastSuccessfulTime) return fail(c, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *v = ((Instance *)c)->m.time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)s, (void)v;
    return fail(c, "fmi2GetIntegerStatus: not supported");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)c;
    if (s != fmi2Terminated) return fmi2Discard;
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)s, (void)v;
    return fail(c, "fmi2GetStringStatus: not supported");
}
