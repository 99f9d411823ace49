/* The Model Exchange test models (models.h) behind a strict FMI 3.0 Model Exchange API.
 *
 * The same checks as me2.c, with FMI 3.0's states: after fmi3ExitInitializationMode a Model
 * Exchange instance is in Event Mode; fmi3EnterEventMode is legal only from Continuous-Time
 * Mode; a call outside its states is fmi3Error with "Illegal call sequence"; Float64 calls count
 * array elements (nValues must be their total). Written with plain C
 * types so that the functions a Model Exchange FMU does not offer can be link-time stubs (fmpy
 * resolves every fmi3* symbol on load); those stubs return fmi3Error.
 */
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include "models.h"

enum { OK = 0, ERROR = 3 };

enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_EVENT = 1 << 2,
    S_CONT = 1 << 3,
    S_TERMINATED = 1 << 4,
    S_ERROR = 1 << 5,
};

typedef void (*LogFn)(void *env, int status, const char *category, const char *message);

typedef struct {
    Model m;
    int state;
    int first_update;
    int needs_update;
    LogFn log;
    void *env;
} Instance;

static const char *state_name(int s) {
    switch (s) {
    case S_INSTANTIATED: return "Instantiated";
    case S_INIT: return "InitializationMode";
    case S_EVENT: return "EventMode";
    case S_CONT: return "ContinuousTimeMode";
    case S_TERMINATED: return "Terminated";
    default: return "Error";
    }
}

static int fail(Instance *c, const char *msg) {
    if (c->log) c->log(c->env, ERROR, "logStatusError", msg);
    c->state = S_ERROR;
    return ERROR;
}

static int allowed(Instance *c, const char *fn, int mask) {
    char msg[200];
    if (c == NULL) return 0;
    if (c->state & mask) return 1;
    snprintf(msg, sizeof msg, "%s: Illegal call sequence (called in %s)", fn, state_name(c->state));
    fail(c, msg);
    return 0;
}

#define CHECK(fn, mask) do { if (!allowed((Instance *)c, fn, mask)) return ERROR; } while (0)
#define ANY (S_INSTANTIATED | S_INIT | S_EVENT | S_CONT | S_TERMINATED | S_ERROR)
#define GETTABLE (S_INSTANTIATED | S_INIT | S_EVENT | S_CONT | S_TERMINATED | S_ERROR)
#define STATE_QUERY (S_INIT | S_EVENT | S_CONT | S_TERMINATED)

static int phase(const Instance *c) {
    switch (c->state) {
    case S_INSTANTIATED: return 0;
    case S_INIT: return 1;
    case S_EVENT: return 2;
    default: return 3;
    }
}

const char *fmi3GetVersion(void) { return "3.0"; }

void *fmi3InstantiateModelExchange(const char *name, const char *token, const char *res, bool vis, bool log,
                                   void *env, LogFn logger) {
    (void)name; (void)res; (void)vis; (void)log;
    int kind = model_kind(token);
    if (kind < 0) return NULL;
    Instance *c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->log = logger;
    c->env = env;
    model_start(&c->m, kind);
    c->state = S_INSTANTIATED;
    return c;
}

void *fmi3InstantiateCoSimulation(void) { return NULL; }
void *fmi3InstantiateScheduledExecution(void) { return NULL; }

void fmi3FreeInstance(void *c) { free(c); }

int fmi3SetDebugLogging(void *c, bool on, size_t n, const char *const cat[]) {
    (void)on; (void)n; (void)cat;
    CHECK("fmi3SetDebugLogging", ANY);
    return OK;
}

int fmi3EnterInitializationMode(void *c, bool td, double tol, double t0, bool sd, double stop) {
    (void)td; (void)tol; (void)sd; (void)stop;
    CHECK("fmi3EnterInitializationMode", S_INSTANTIATED);
    Instance *in = c;
    in->m.time = t0;
    in->state = S_INIT;
    return OK;
}

int fmi3ExitInitializationMode(void *c) {
    CHECK("fmi3ExitInitializationMode", S_INIT);
    Instance *in = c;
    in->state = S_EVENT;
    in->first_update = 1;
    in->needs_update = 1;
    model_compute(&in->m);
    return OK;
}

int fmi3EnterEventMode(void *c) {
    CHECK("fmi3EnterEventMode", S_CONT);
    Instance *in = c;
    in->state = S_EVENT;
    in->needs_update = 1;
    model_entered_event_mode(&in->m);
    return OK;
}

int fmi3Terminate(void *c) {
    CHECK("fmi3Terminate", S_EVENT | S_CONT);
    ((Instance *)c)->state = S_TERMINATED;
    return OK;
}

int fmi3Reset(void *c) {
    CHECK("fmi3Reset", ANY);
    Instance *in = c;
    model_start(&in->m, in->m.kind);
    in->state = S_INSTANTIATED;
    return OK;
}

/* the total number of elements of the variables vr[0..n-1], or -1 for an unknown reference */
static long n_elements(const Model *m, const uint32_t vr[], size_t n) {
    long total = 0;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] + (unsigned)model_real_size(m, vr[k]) > (unsigned)model_n_real()) return -1;
        total += model_real_size(m, vr[k]);
    }
    return total;
}

int fmi3GetFloat64(void *c, const uint32_t vr[], size_t n, double v[], size_t nv) {
    CHECK("fmi3GetFloat64", GETTABLE);
    Instance *in = c;
    long total = n_elements(&in->m, vr, n);
    if (total < 0) return fail(in, "fmi3GetFloat64: unknown value reference");
    if ((size_t)total != nv) return fail(in, "fmi3GetFloat64: nValues differs from the number of array elements");
    model_compute(&in->m);
    size_t j = 0;
    for (size_t k = 0; k < n; k++)
        for (int e = 0; e < model_real_size(&in->m, vr[k]); e++) v[j++] = in->m.r[vr[k] + e];
    return OK;
}

int fmi3SetFloat64(void *c, const uint32_t vr[], size_t n, const double v[], size_t nv) {
    CHECK("fmi3SetFloat64", S_INSTANTIATED | S_INIT | S_EVENT | S_CONT);
    Instance *in = c;
    char msg[200];
    long total = n_elements(&in->m, vr, n);
    if (total < 0) return fail(in, "fmi3SetFloat64: unknown value reference");
    if ((size_t)total != nv) return fail(in, "fmi3SetFloat64: nValues differs from the number of array elements");
    for (size_t k = 0; k < n; k++) {
        if (!model_settable_real(&in->m, vr[k], phase(in))) {
            snprintf(msg, sizeof msg, "fmi3SetFloat64: value reference %u cannot be set in %s", vr[k],
                     state_name(in->state));
            return fail(in, msg);
        }
    }
    size_t j = 0;
    for (size_t k = 0; k < n; k++)
        for (int e = 0; e < model_real_size(&in->m, vr[k]); e++) in->m.r[vr[k] + e] = v[j++];
    return OK;
}

int fmi3GetInt32(void *c, const uint32_t vr[], size_t n, int32_t v[], size_t nv) {
    CHECK("fmi3GetInt32", GETTABLE);
    Instance *in = c;
    if (nv != n) return fail(in, "fmi3GetInt32: nValues differs from nValueReferences");
    for (size_t k = 0; k < n; k++) {
        int j = model_int_index(vr[k]);
        if (j < 0) return fail(in, "fmi3GetInt32: unknown value reference");
        v[k] = in->m.i[j];
    }
    return OK;
}

int fmi3SetInt32(void *c, const uint32_t vr[], size_t n, const int32_t v[], size_t nv) {
    CHECK("fmi3SetInt32", S_INSTANTIATED | S_INIT | S_EVENT);
    Instance *in = c;
    if (nv != n) return fail(in, "fmi3SetInt32: nValues differs from nValueReferences");
    for (size_t k = 0; k < n; k++) {
        if (model_int_index(vr[k]) < 0 || !model_settable_int(&in->m, vr[k], phase(in)))
            return fail(in, "fmi3SetInt32: this value reference cannot be set now");
        in->m.i[model_int_index(vr[k])] = v[k];
    }
    return OK;
}

int fmi3UpdateDiscreteStates(void *c, bool *needUpdate, bool *terminate, bool *nominalsChanged,
                             bool *valuesChanged, bool *nextDefined, double *next) {
    CHECK("fmi3UpdateDiscreteStates", S_EVENT);
    Instance *in = c;
    Model *m = &in->m;
    int ibefore[NI];
    memcpy(ibefore, m->i, sizeof ibefore);
    model_event_update(m, in->first_update);
    in->first_update = 0;
    int changed = m->values_changed || memcmp(ibefore, m->i, sizeof ibefore) != 0;
    in->needs_update = changed && !m->terminate;
    *needUpdate = in->needs_update;
    *terminate = m->terminate;
    *nominalsChanged = m->nominals_changed;
    *valuesChanged = m->values_changed;
    *nextDefined = m->next_event_defined;
    *next = m->next_event_time;
    return OK;
}

int fmi3EnterContinuousTimeMode(void *c) {
    CHECK("fmi3EnterContinuousTimeMode", S_EVENT);
    Instance *in = c;
    if (in->needs_update)
        return fail(in, "fmi3EnterContinuousTimeMode: Illegal call sequence (discreteStatesNeedUpdate is true: "
                        "call fmi3UpdateDiscreteStates until it is false)");
    in->state = S_CONT;
    return OK;
}

int fmi3CompletedIntegratorStep(void *c, bool noSet, bool *enterEvent, bool *terminate) {
    (void)noSet;
    CHECK("fmi3CompletedIntegratorStep", S_CONT);
    *enterEvent = model_step_event(&((Instance *)c)->m);
    *terminate = false;
    return OK;
}

int fmi3SetTime(void *c, double t) {
    CHECK("fmi3SetTime", S_EVENT | S_CONT);
    Instance *in = c;
    if (in->state == S_CONT && model_beyond_next_event(&in->m, t)) {
        char msg[200];
        snprintf(msg, sizeof msg, "fmi3SetTime: Illegal call sequence (t = %.17g is beyond nextEventTime = %.17g)", t,
                 in->m.next_event_time);
        return fail(in, msg);
    }
    in->m.time = t;
    return OK;
}

int fmi3SetContinuousStates(void *c, const double x[], size_t nx) {
    CHECK("fmi3SetContinuousStates", S_CONT);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi3SetContinuousStates: wrong number of states");
    for (int k = 0; k < in->m.nx; k++) in->m.r[in->m.x_vr[k]] = x[k];
    return OK;
}

int fmi3GetContinuousStateDerivatives(void *c, double dx[], size_t nx) {
    CHECK("fmi3GetContinuousStateDerivatives", STATE_QUERY);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi3GetContinuousStateDerivatives: wrong number of states");
    if (model_discard(&in->m)) {
        if (in->log) in->log(in->env, 2, "logStatusDiscard", "fmi3GetContinuousStateDerivatives: x > x_discard on this "
                             "trial step (Discard: retry a smaller step)");
        return 2;
    }
    model_compute(&in->m);
    for (int k = 0; k < in->m.nx; k++) dx[k] = in->m.r[in->m.dx_vr[k]];
    return OK;
}

int fmi3GetEventIndicators(void *c, double z[], size_t nz) {
    CHECK("fmi3GetEventIndicators", STATE_QUERY);
    Instance *in = c;
    if ((int)nz != in->m.nz) return fail(in, "fmi3GetEventIndicators: wrong number of event indicators");
    model_compute(&in->m);
    model_event_indicators(&in->m, z);
    return OK;
}

int fmi3GetContinuousStates(void *c, double x[], size_t nx) {
    CHECK("fmi3GetContinuousStates", STATE_QUERY);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi3GetContinuousStates: wrong number of states");
    for (int k = 0; k < in->m.nx; k++) x[k] = in->m.r[in->m.x_vr[k]];
    return OK;
}

int fmi3GetNominalsOfContinuousStates(void *c, double x[], size_t nx) {
    CHECK("fmi3GetNominalsOfContinuousStates", STATE_QUERY);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi3GetNominalsOfContinuousStates: wrong number of states");
    for (int k = 0; k < in->m.nx; k++) x[k] = in->m.nominal[k];
    return OK;
}

int fmi3GetNumberOfEventIndicators(void *c, size_t *n) {
    CHECK("fmi3GetNumberOfEventIndicators", ANY);
    *n = (size_t)((Instance *)c)->m.nz;
    return OK;
}

int fmi3GetNumberOfContinuousStates(void *c, size_t *n) {
    CHECK("fmi3GetNumberOfContinuousStates", ANY);
    *n = (size_t)((Instance *)c)->m.nx;
    return OK;
}

/* Everything else fmpy resolves; a Model Exchange FMU without these capabilities refuses them. */
#define STUB(f) int f(void) { return ERROR; }
STUB(fmi3ActivateModelPartition) STUB(fmi3DeserializeFMUState) STUB(fmi3DoStep) STUB(fmi3EnterConfigurationMode)
STUB(fmi3EnterStepMode) STUB(fmi3EvaluateDiscreteStates) STUB(fmi3ExitConfigurationMode) STUB(fmi3FreeFMUState)
STUB(fmi3GetAdjointDerivative) STUB(fmi3GetBinary) STUB(fmi3GetBoolean) STUB(fmi3GetClock)
STUB(fmi3GetDirectionalDerivative) STUB(fmi3GetFMUState) STUB(fmi3GetFloat32) STUB(fmi3GetInt16)
STUB(fmi3GetInt64) STUB(fmi3GetInt8) STUB(fmi3GetIntervalDecimal) STUB(fmi3GetIntervalFraction)
STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetOutputDerivatives) STUB(fmi3GetShiftDecimal)
STUB(fmi3GetShiftFraction) STUB(fmi3GetString) STUB(fmi3GetUInt16) STUB(fmi3GetUInt32) STUB(fmi3GetUInt64)
STUB(fmi3GetUInt8) STUB(fmi3GetVariableDependencies) STUB(fmi3SerializeFMUState) STUB(fmi3SerializedFMUStateSize)
STUB(fmi3SetBinary) STUB(fmi3SetBoolean) STUB(fmi3SetClock) STUB(fmi3SetFMUState) STUB(fmi3SetFloat32)
STUB(fmi3SetInt16) STUB(fmi3SetInt64) STUB(fmi3SetInt8) STUB(fmi3SetIntervalDecimal) STUB(fmi3SetIntervalFraction)
STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction) STUB(fmi3SetString) STUB(fmi3SetUInt16) STUB(fmi3SetUInt32)
STUB(fmi3SetUInt64) STUB(fmi3SetUInt8)
