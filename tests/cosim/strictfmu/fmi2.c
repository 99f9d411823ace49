/* The strict test FMU's FMI 2.0 Co-Simulation API: every function legal only in its states.
 *
 * The legal states of each function are data (the MASK_ table), checked in one place; a call in
 * another state logs "Illegal call sequence" and returns fmi2Error.
 */
#include "fmi2Functions.h"
#include "strict.h"

enum { Instantiated = 1, InitializationMode = 2, StepComplete = 4, StepFailed = 8, Terminated = 16 };
#define ANY (Instantiated | InitializationMode | StepComplete | StepFailed | Terminated)
#define MASK_SetupExperiment Instantiated
#define MASK_EnterInitializationMode Instantiated
#define MASK_ExitInitializationMode InitializationMode
#define MASK_Terminate (StepComplete | StepFailed)
#define MASK_Get (InitializationMode | StepComplete | StepFailed | Terminated)
#define MASK_Set (Instantiated | InitializationMode | StepComplete)
#define MASK_DoStep StepComplete
#define MASK_Status (StepComplete | StepFailed)

typedef struct {
    Model m;
    fmi2CallbackFunctions cb;
    bool setup_done;
    bool discarded_terminated;
} Fmi2;

static const char *state_name(int s) {
    switch (s) {
    case Instantiated: return "Instantiated";
    case InitializationMode: return "Initialization Mode";
    case StepComplete: return "Step Complete";
    case StepFailed: return "Step Failed";
    case Terminated: return "Terminated";
    default: return "?";
    }
}

static void log_fmi2(void *model, int status, const char *message) {
    Fmi2 *f = model;
    if (f->cb.logger) f->cb.logger(f->cb.componentEnvironment, f->m.name, (fmi2Status)status, "logAll", "%s", message);
}

static bool allowed(Fmi2 *f, int mask, const char *fname) {
    if (!(f->m.state & mask)) {
        say(&f->m, fmi2Error, "%s: Illegal call sequence (called in state %s)", fname, state_name(f->m.state));
        return false;
    }
    return true;
}

#define BEGIN(NAME) \
    Fmi2 *f = (Fmi2 *)c; \
    if (!f) return fmi2Error; \
    Model *m = &f->m; \
    (void)m; \
    if (!allowed(f, MASK_##NAME, "fmi2" #NAME)) return fmi2Error;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String location,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)visible; (void)loggingOn;
    if (!cb || !cb->logger) return NULL;
    Fmi2 *f = calloc(1, sizeof(Fmi2));
    if (!f) return NULL;
    f->cb = *cb;
    f->m.log = log_fmi2;
    snprintf(f->m.name, sizeof f->m.name, "%s", name ? name : "");
    if (type != fmi2CoSimulation) {
        say(&f->m, fmi2Error, "fmi2Instantiate: only Co-Simulation is implemented");
        free(f);
        return NULL;
    }
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        say(&f->m, fmi2Error, "fmi2Instantiate: wrong GUID %s, expected %s", guid ? guid : "(null)", MODEL_GUID);
        free(f);
        return NULL;
    }
    const char *loc = location ? location : "";
    if (strncmp(loc, "file://", 7) == 0) {
        loc += 7;
        if (strncmp(loc, "localhost/", 10) == 0) loc += 9;
    }
    snprintf(f->m.resource, sizeof f->m.resource, "%s/", loc);
    f->m.state = Instantiated;
    store_start_values(&f->m);
    return f;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0, fmi2Boolean sd,
                               fmi2Real stop) {
    BEGIN(SetupExperiment)
    (void)td; (void)tol;
    m->t0 = t0;
    m->time = t0;
    m->next_cp = t0;
    m->stop_defined = sd;
    m->stop_time = stop;
    f->setup_done = true;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    BEGIN(EnterInitializationMode)
    if (!f->setup_done) {
        say(m, fmi2Error, "fmi2EnterInitializationMode: Illegal call sequence (fmi2SetupExperiment was not called)");
        return fmi2Error;
    }
    m->state = InitializationMode;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    BEGIN(ExitInitializationMode)
    if (model_init(m) > 1) return fmi2Error;
    m->state = StepComplete;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    BEGIN(Terminate)
    m->state = Terminated;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Fmi2 *f = (Fmi2 *)c;
    if (!f) return fmi2Error;
    f->m.state = Instantiated;
    f->setup_done = false;
    f->discarded_terminated = false;
    store_start_values(&f->m);
    return fmi2OK;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return fmi2OK;
}

/* A set of variable vr of our type: causality and variability legal in this state? */
static bool settable(Model *m, const VarInfo *v, const char *fname) {
    if (v->causality == C_OUTPUT || v->causality == C_LOCAL || v->variability == V_CONSTANT) {
        say(m, fmi2Error, "%s: variable %s (vr %u) cannot be set", fname, v->name, v->vr);
        return false;
    }
    if (v->variability == V_FIXED && m->state != Instantiated && m->state != InitializationMode) {
        say(m, fmi2Error, "%s: fixed parameter %s can only be set before initialization ends", fname, v->name);
        return false;
    }
    return true;
}

static const VarInfo *typed(Model *m, unsigned vr, VType t1, VType t2, const char *fname) {
    const VarInfo *v = find_var(vr);
    if (!v || (v->type != t1 && v->type != t2)) {
        say(m, fmi2Error, "%s: no variable of this type with value reference %u", fname, vr);
        return NULL;
    }
    return v;
}

#define GETTER(NAME, CT, T1, T2, EXPR) \
fmi2Status fmi2Get##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, CT value[]) { \
    BEGIN(Get) \
    refresh_outputs(m); \
    for (size_t i = 0; i < n; i++) { \
        const VarInfo *v = typed(m, vr[i], T1, T2, "fmi2Get" #NAME); \
        if (!v) return fmi2Error; \
        const Value *x = &m->v[v->offset]; \
        (void)x; \
        value[i] = EXPR; \
    } \
    return fmi2OK; \
}
#define SETTER(NAME, CT, T1, T2, STMT) \
fmi2Status fmi2Set##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, const CT value[]) { \
    BEGIN(Set) \
    for (size_t i = 0; i < n; i++) { \
        const VarInfo *v = typed(m, vr[i], T1, T2, "fmi2Set" #NAME); \
        if (!v || !settable(m, v, "fmi2Set" #NAME)) return fmi2Error; \
        Value *x = &m->v[v->offset]; \
        (void)x; \
        STMT; \
    } \
    return fmi2OK; \
}

GETTER(Real, fmi2Real, T_F64, T_F64, x->f64)
GETTER(Integer, fmi2Integer, T_I32, T_ENUM, x->i32)
GETTER(Boolean, fmi2Boolean, T_BOOL, T_BOOL, x->b ? fmi2True : fmi2False)
GETTER(String, fmi2String, T_STR, T_STR, m->str[v->offset])
SETTER(Real, fmi2Real, T_F64, T_F64, x->f64 = value[i])
SETTER(Integer, fmi2Integer, T_I32, T_ENUM, x->i32 = value[i])
SETTER(Boolean, fmi2Boolean, T_BOOL, T_BOOL, x->b = value[i] != fmi2False)
SETTER(String, fmi2String, T_STR, T_STR, snprintf(m->str[v->offset], STR_LEN, "%s", value[i] ? value[i] : ""))

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    BEGIN(DoStep)
    (void)noSet;
    bool terminate = false;
    int st = store_step(m, t, h, &terminate, "fmi2DoStep");
    if (st > 1) return fmi2Error;
    if (terminate) {
        say(m, fmi2OK, "fmi2DoStep: the model asks to terminate at t = %.16g", m->time);
        f->discarded_terminated = true;
        m->state = StepFailed;
        return fmi2Discard;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *value) {
    BEGIN(Status)
    if (k != fmi2Terminated) {
        say(m, fmi2Error, "fmi2GetBooleanStatus: only fmi2Terminated is available");
        return fmi2Error;
    }
    *value = f->discarded_terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *value) {
    BEGIN(Status)
    if (k != fmi2LastSuccessfulTime) {
        say(m, fmi2Error, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
        return fmi2Error;
    }
    *value = m->time;
    return fmi2OK;
}

#define REFUSE(msg) do { Fmi2 *f_ = (Fmi2 *)c; if (f_) say(&f_->m, fmi2Error, "%s", msg); return fmi2Error; } while (0)
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { (void)k; (void)v; REFUSE("fmi2GetStatus: not implemented"); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { (void)k; (void)v; REFUSE("fmi2GetIntegerStatus: not implemented"); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { (void)k; (void)v; REFUSE("fmi2GetStringStatus: not implemented"); }
fmi2Status fmi2CancelStep(fmi2Component c) { REFUSE("fmi2CancelStep: not implemented"); }
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; REFUSE("fmi2GetFMUstate: not implemented"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; REFUSE("fmi2SetFMUstate: not implemented"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; REFUSE("fmi2FreeFMUstate: not implemented"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { (void)s; (void)n; REFUSE("not implemented"); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) { (void)s; (void)b; (void)n; REFUSE("not implemented"); }
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) { (void)b; (void)n; (void)s; REFUSE("not implemented"); }
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz; REFUSE("fmi2GetDirectionalDerivative: not implemented");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value; REFUSE("fmi2SetRealInputDerivatives: not implemented");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    (void)vr; (void)n; (void)order; (void)value; REFUSE("fmi2GetRealOutputDerivatives: not implemented");
}
