#include <stdlib.h>
/* The strict test FMU's FMI 3.0 Co-Simulation API (no event mode): every function legal only in its states.
 *
 * Plain C types with the FMI 3.0 calling convention. The legal states of each function are data
 * (the MASK_ table), checked in one place; a call in another state logs "Illegal call sequence"
 * and returns fmi3Error. Without event mode, fmi3ExitInitializationMode leads straight to Step
 * Mode; fmi3EnterStepMode is legal only in Event Mode, which this FMU never enters.
 */
#include "strict.h"

enum { OK = 0, WARNING = 1, DISCARD = 2, ERROR = 3 };
enum { Instantiated = 1, InitializationMode = 2, StepMode = 4, EventMode = 8, Terminated = 16 };
#define MASK_EnterInitializationMode Instantiated
#define MASK_ExitInitializationMode InitializationMode
#define MASK_EnterEventMode StepMode
#define MASK_EnterStepMode EventMode
#define MASK_UpdateDiscreteStates EventMode
#define MASK_Terminate (StepMode | EventMode)
#define MASK_Get (InitializationMode | StepMode | EventMode | Terminated)
#define MASK_Set (Instantiated | InitializationMode | StepMode | EventMode)
#define MASK_DoStep StepMode

typedef void (*LogMessage)(void *env, int status, const char *category, const char *message);

typedef struct {
    Model m;
    LogMessage logger;
    void *env;
} Fmi3;

static const char *state_name(int s) {
    switch (s) {
    case Instantiated: return "Instantiated";
    case InitializationMode: return "Initialization Mode";
    case StepMode: return "Step Mode";
    case EventMode: return "Event Mode";
    case Terminated: return "Terminated";
    default: return "?";
    }
}

static void log_fmi3(void *model, int status, const char *message) {
    Fmi3 *f = model;
    if (f->logger) f->logger(f->env, status, "logAll", message);
}

static bool allowed(Fmi3 *f, int mask, const char *fname) {
    if (!(f->m.state & mask)) {
        say(&f->m, ERROR, "%s: Illegal call sequence (called in state %s)", fname, state_name(f->m.state));
        return false;
    }
    return true;
}

#define BEGIN(NAME) \
    Fmi3 *f = (Fmi3 *)c; \
    if (!f) return ERROR; \
    Model *m = &f->m; \
    (void)m; \
    if (!allowed(f, MASK_##NAME, "fmi3" #NAME)) return ERROR;

const char *fmi3GetVersion(void) { return "3.0"; }

void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *resourcePath, bool visible,
                                  bool loggingOn, bool eventModeUsed, bool earlyReturnAllowed,
                                  const uint32_t required[], size_t nRequired, void *env, LogMessage logger,
                                  void *intermediateUpdate) {
    (void)visible; (void)loggingOn; (void)required; (void)nRequired; (void)intermediateUpdate;
    Fmi3 *f = calloc(1, sizeof(Fmi3));
    if (!f) return NULL;
    f->logger = logger;
    f->env = env;
    f->m.log = log_fmi3;
    snprintf(f->m.name, sizeof f->m.name, "%s", name ? name : "");
    if (!token || strcmp(token, MODEL_GUID) != 0) {
        say(&f->m, ERROR, "fmi3InstantiateCoSimulation: wrong instantiationToken %s, expected %s",
            token ? token : "(null)", MODEL_GUID);
        free(f);
        return NULL;
    }
    if (eventModeUsed || earlyReturnAllowed) {
        say(&f->m, ERROR, "fmi3InstantiateCoSimulation: hasEventMode and mightReturnEarlyFromDoStep are false");
        free(f);
        return NULL;
    }
    snprintf(f->m.resource, sizeof f->m.resource, "%s", resourcePath ? resourcePath : "");
    f->m.state = Instantiated;
    store_start_values(&f->m);
    return f;
}

void fmi3FreeInstance(void *c) { free(c); }

int fmi3EnterInitializationMode(void *c, bool td, double tol, double t0, bool sd, double stop) {
    BEGIN(EnterInitializationMode)
    (void)td; (void)tol;
    m->t0 = t0;
    m->time = t0;
    m->next_cp = t0;
    m->stop_defined = sd;
    m->stop_time = stop;
    m->state = InitializationMode;
    return OK;
}

int fmi3ExitInitializationMode(void *c) {
    BEGIN(ExitInitializationMode)
    if (model_init(m) > 1) return ERROR;
    m->state = StepMode;
    return OK;
}

int fmi3EnterEventMode(void *c) {
    BEGIN(EnterEventMode)
    say(m, ERROR, "fmi3EnterEventMode: Illegal call sequence (instantiated without eventModeUsed)");
    return ERROR;
}

int fmi3EnterStepMode(void *c) {
    BEGIN(EnterStepMode)
    m->state = StepMode;
    return OK;
}

int fmi3UpdateDiscreteStates(void *c, bool *a, bool *b, bool *d, bool *e, bool *g, double *t) {
    BEGIN(UpdateDiscreteStates)
    (void)a; (void)b; (void)d; (void)e; (void)g; (void)t;
    return ERROR;
}

int fmi3Terminate(void *c) {
    BEGIN(Terminate)
    m->state = Terminated;
    return OK;
}

int fmi3Reset(void *c) {
    Fmi3 *f = (Fmi3 *)c;
    if (!f) return ERROR;
    f->m.state = Instantiated;
    f->m.terminate_requested = false;
    store_start_values(&f->m);
    return OK;
}

int fmi3SetDebugLogging(void *c, bool on, size_t n, const char *const cat[]) {
    (void)c; (void)on; (void)n; (void)cat;
    return OK;
}

static bool settable(Model *m, const VarInfo *v, const char *fname) {
    if (v->causality == C_OUTPUT || v->causality == C_LOCAL || v->variability == V_CONSTANT) {
        say(m, ERROR, "%s: variable %s (vr %u) cannot be set", fname, v->name, v->vr);
        return false;
    }
    if (v->variability == V_FIXED && m->state != Instantiated && m->state != InitializationMode) {
        say(m, ERROR, "%s: fixed parameter %s can only be set before initialization ends", fname, v->name);
        return false;
    }
    return true;
}

/* The variables of vr[0..n) have type t or t2 and nValues elements in all; false on a mismatch
 * (what: the kind of variable expected, for the message). */
static bool check_typed(Model *m, const uint32_t vr[], size_t n, size_t nv, VType t, VType t2, const char *what,
                        const char *fname) {
    size_t total = 0;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *v = find_var(vr[i]);
        if (!v || (v->type != t && v->type != t2)) {
            say(m, ERROR, "%s: no %s with value reference %u", fname, what, vr[i]);
            return false;
        }
        total += (size_t)v->size;
    }
    if (total != nv) {
        say(m, ERROR, "%s: nValues is %zu but the variables have %zu elements", fname, nv, total);
        return false;
    }
    return true;
}

/* The variables of vr[0..n) have type t and nValues elements in all; false on a mismatch. */
static bool check_values(Model *m, const uint32_t vr[], size_t n, size_t nv, VType t, const char *fname) {
    return check_typed(m, vr, n, nv, t, t, "variable of this type", fname);
}

#define ACCESS(NAME, CT, T, FIELD) \
int fmi3Get##NAME(void *c, const uint32_t vr[], size_t n, CT values[], size_t nv) { \
    BEGIN(Get) \
    if (!check_values(m, vr, n, nv, T, "fmi3Get" #NAME)) return ERROR; \
    refresh_outputs(m); \
    size_t k = 0; \
    for (size_t i = 0; i < n; i++) { \
        const VarInfo *v = find_var(vr[i]); \
        for (int j = 0; j < v->size; j++) values[k++] = m->v[v->offset + j].FIELD; \
    } \
    return OK; \
} \
int fmi3Set##NAME(void *c, const uint32_t vr[], size_t n, const CT values[], size_t nv) { \
    BEGIN(Set) \
    if (!check_values(m, vr, n, nv, T, "fmi3Set" #NAME)) return ERROR; \
    size_t k = 0; \
    for (size_t i = 0; i < n; i++) { \
        const VarInfo *v = find_var(vr[i]); \
        if (!settable(m, v, "fmi3Set" #NAME)) return ERROR; \
        for (int j = 0; j < v->size; j++) m->v[v->offset + j].FIELD = values[k++]; \
    } \
    return OK; \
}

ACCESS(Float64, double, T_F64, f64)
ACCESS(Float32, float, T_F32, f32)
ACCESS(Int8, int8_t, T_I8, i8)
ACCESS(UInt8, uint8_t, T_U8, u8)
ACCESS(Int16, int16_t, T_I16, i16)
ACCESS(UInt16, uint16_t, T_U16, u16)
ACCESS(Int32, int32_t, T_I32, i32)
ACCESS(UInt32, uint32_t, T_U32, u32)
ACCESS(UInt64, uint64_t, T_U64, u64)
ACCESS(Boolean, bool, T_BOOL, b)

/* Int64 serves both Int64 and Enumeration variables (FMI 3.0 enumerations travel as Int64). */
static bool check_int64(Model *m, const uint32_t vr[], size_t n, size_t nv, const char *fname) {
    return check_typed(m, vr, n, nv, T_I64, T_ENUM, "Int64 or Enumeration variable", fname);
}
int fmi3GetInt64(void *c, const uint32_t vr[], size_t n, int64_t values[], size_t nv) {
    BEGIN(Get)
    if (!check_int64(m, vr, n, nv, "fmi3GetInt64")) return ERROR;
    refresh_outputs(m);
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *v = find_var(vr[i]);
        for (int j = 0; j < v->size; j++) values[k++] = m->v[v->offset + j].i64;
    }
    return OK;
}
int fmi3SetInt64(void *c, const uint32_t vr[], size_t n, const int64_t values[], size_t nv) {
    BEGIN(Set)
    if (!check_int64(m, vr, n, nv, "fmi3SetInt64")) return ERROR;
    size_t k = 0;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *v = find_var(vr[i]);
        if (!settable(m, v, "fmi3SetInt64")) return ERROR;
        for (int j = 0; j < v->size; j++) m->v[v->offset + j].i64 = values[k++];
    }
    return OK;
}

int fmi3GetString(void *c, const uint32_t vr[], size_t n, const char *values[], size_t nv) {
    BEGIN(Get)
    if (!check_values(m, vr, n, nv, T_STR, "fmi3GetString")) return ERROR;
    refresh_outputs(m);
    for (size_t i = 0; i < n; i++) values[i] = m->str[find_var(vr[i])->offset];
    return OK;
}
int fmi3SetString(void *c, const uint32_t vr[], size_t n, const char *const values[], size_t nv) {
    BEGIN(Set)
    if (!check_values(m, vr, n, nv, T_STR, "fmi3SetString")) return ERROR;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *v = find_var(vr[i]);
        if (!settable(m, v, "fmi3SetString")) return ERROR;
        snprintf(m->str[v->offset], STR_LEN, "%s", values[i] ? values[i] : "");
    }
    return OK;
}
int fmi3GetBinary(void *c, const uint32_t vr[], size_t n, size_t sizes[], const uint8_t *values[], size_t nv) {
    BEGIN(Get)
    if (!check_values(m, vr, n, nv, T_BIN, "fmi3GetBinary")) return ERROR;
    refresh_outputs(m);
    for (size_t i = 0; i < n; i++) {
        int o = find_var(vr[i])->offset;
        sizes[i] = m->bin_len[o];
        values[i] = m->bin[o];
    }
    return OK;
}
int fmi3SetBinary(void *c, const uint32_t vr[], size_t n, const size_t sizes[], const uint8_t *const values[],
                  size_t nv) {
    BEGIN(Set)
    if (!check_values(m, vr, n, nv, T_BIN, "fmi3SetBinary")) return ERROR;
    for (size_t i = 0; i < n; i++) {
        const VarInfo *v = find_var(vr[i]);
        if (!settable(m, v, "fmi3SetBinary")) return ERROR;
        size_t len = sizes[i] < BIN_LEN ? sizes[i] : BIN_LEN;
        memcpy(m->bin[v->offset], values[i], len);
        m->bin_len[v->offset] = len;
    }
    return OK;
}

int fmi3DoStep(void *c, double t, double h, bool noSet, bool *eventHandlingNeeded, bool *terminateSimulation,
               bool *earlyReturn, double *lastSuccessfulTime) {
    BEGIN(DoStep)
    (void)noSet;
    if (m->terminate_requested) {
        say(m, ERROR, "fmi3DoStep: Illegal call sequence (terminateSimulation was requested; call fmi3Terminate)");
        return ERROR;
    }
    bool terminate = false;
    *eventHandlingNeeded = false;
    *earlyReturn = false;
    int st = store_step(m, t, h, &terminate, "fmi3DoStep");
    if (st > 1) return ERROR;
    *terminateSimulation = terminate;
    *lastSuccessfulTime = m->time;
    *eventHandlingNeeded = m->flag_event; /* only a case that misbehaves on purpose sets it */
    m->flag_event = false;
    if (terminate) {
        say(m, OK, "fmi3DoStep: the model asks to terminate at t = %.16g", m->time);
        m->terminate_requested = true;
        /* the standard allows OK, Warning or Discard with terminateSimulation; a test asks for
         * Discard through the environment */
        if (getenv("STRICT_FMI3_DISCARD_ON_TERMINATE") != NULL) return 2; /* fmi3Discard */
    }
    return OK;
}

/* Everything else fmpy resolves on load: refused with a message (never called by a conforming
 * master of a CS FMU without event mode, clocks or FMU state). */
#define STUB(F) int F(void *c) { Fmi3 *f = c; if (f) say(&f->m, ERROR, #F ": not implemented"); return ERROR; }
STUB(fmi3ActivateModelPartition) STUB(fmi3CompletedIntegratorStep) STUB(fmi3DeserializeFMUState)
STUB(fmi3EnterConfigurationMode) STUB(fmi3EnterContinuousTimeMode) STUB(fmi3EvaluateDiscreteStates)
STUB(fmi3ExitConfigurationMode) STUB(fmi3FreeFMUState) STUB(fmi3GetAdjointDerivative) STUB(fmi3GetClock)
STUB(fmi3GetContinuousStateDerivatives) STUB(fmi3GetContinuousStates) STUB(fmi3GetDirectionalDerivative)
STUB(fmi3GetEventIndicators) STUB(fmi3GetFMUState) STUB(fmi3GetIntervalDecimal) STUB(fmi3GetIntervalFraction)
STUB(fmi3GetNominalsOfContinuousStates) STUB(fmi3GetNumberOfContinuousStates) STUB(fmi3GetNumberOfEventIndicators)
STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetOutputDerivatives) STUB(fmi3GetShiftDecimal)
STUB(fmi3GetShiftFraction) STUB(fmi3GetVariableDependencies) STUB(fmi3SerializeFMUState)
STUB(fmi3SerializedFMUStateSize) STUB(fmi3SetClock) STUB(fmi3SetContinuousStates) STUB(fmi3SetFMUState)
STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction) STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction)
STUB(fmi3SetTime)
void *fmi3InstantiateModelExchange(void) { return NULL; }
void *fmi3InstantiateScheduledExecution(void) { return NULL; }
