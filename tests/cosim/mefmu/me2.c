/* The Model Exchange test models (models.h) behind a strict FMI 2.0 Model Exchange API.
 *
 * The call sequence is checked as the standard draws it: each function has the mask of the
 * states it is legal in, and a call outside them is fmi2Error with "Illegal call sequence" (the
 * instance is then in the error state). Variables are settable only in the phases their
 * causality and variability allow (models.h), and the event iteration must run to its end:
 * entering continuous-time mode while newDiscreteStatesNeeded is still true is illegal too, and so
 * is (for Stair) fmi2SetTime beyond the nextEventTime the last event iteration announced (section
 * 3.2.2: integrate at most until nextEventTime).
 */
#include <stdio.h>
#include <stdlib.h>
#include "fmi2Functions.h"
#include "models.h"

enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT = 1 << 1,
    S_EVENT = 1 << 2,
    S_CONT = 1 << 3,
    S_TERMINATED = 1 << 4,
    S_ERROR = 1 << 5,
};

typedef struct {
    Model m;
    int state;
    int first_update;     /* the first newDiscreteStates after initialization */
    int needs_update;     /* the last newDiscreteStates said newDiscreteStatesNeeded */
    fmi2CallbackFunctions cb;
    char name[64];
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

static void say(Instance *c, fmi2Status st, const char *msg) {
    if (c->cb.logger) c->cb.logger(c->cb.componentEnvironment, c->name, st, "logStatusError", "%s", msg);
}

static fmi2Status fail(Instance *c, const char *msg) {
    say(c, fmi2Error, msg);
    c->state = S_ERROR;
    return fmi2Error;
}

static int allowed(Instance *c, const char *fn, int mask) {
    char msg[200];
    if (c == NULL) return 0;
    if (c->state & mask) return 1;
    snprintf(msg, sizeof msg, "%s: Illegal call sequence (called in %s)", fn, state_name(c->state));
    fail(c, msg);
    return 0;
}

#define CHECK(fn, mask) do { if (!allowed((Instance *)c, fn, mask)) return fmi2Error; } while (0)
#define ANY (S_INSTANTIATED | S_INIT | S_EVENT | S_CONT | S_TERMINATED | S_ERROR)
#define GETTABLE (S_INIT | S_EVENT | S_CONT | S_TERMINATED | S_ERROR)

static int phase(const Instance *c) {
    switch (c->state) {
    case S_INSTANTIATED: return 0;
    case S_INIT: return 1;
    case S_EVENT: return 2;
    default: return 3;
    }
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String loc,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    (void)loc; (void)vis; (void)log;
    int kind = model_kind(guid);
    if (cb == NULL || type != fmi2ModelExchange || kind < 0) return NULL;
    Instance *c = calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *cb;
    snprintf(c->name, sizeof c->name, "%s", name);
    model_start(&c->m, kind);
    c->state = S_INSTANTIATED;
    return c;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)on; (void)n; (void)cat;
    CHECK("fmi2SetDebugLogging", ANY);
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)stopDefined; (void)stop;
    CHECK("fmi2SetupExperiment", S_INSTANTIATED);
    ((Instance *)c)->m.time = t0;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    CHECK("fmi2EnterInitializationMode", S_INSTANTIATED);
    ((Instance *)c)->state = S_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    CHECK("fmi2ExitInitializationMode", S_INIT);
    Instance *in = c;
    in->state = S_EVENT;
    in->first_update = 1;
    in->needs_update = 1;
    model_compute(&in->m);
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    CHECK("fmi2Terminate", S_EVENT | S_CONT);
    ((Instance *)c)->state = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    CHECK("fmi2Reset", ANY);
    Instance *in = c;
    model_start(&in->m, in->m.kind);
    in->state = S_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    CHECK("fmi2GetReal", GETTABLE);
    Instance *in = c;
    model_compute(&in->m);
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= (unsigned)model_n_real()) return fail(in, "fmi2GetReal: unknown value reference");
        v[k] = in->m.r[vr[k]];
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    CHECK("fmi2GetInteger", GETTABLE);
    Instance *in = c;
    for (size_t k = 0; k < n; k++) {
        int j = model_int_index(vr[k]);
        if (j < 0) return fail(in, "fmi2GetInteger: unknown value reference");
        v[k] = in->m.i[j];
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    (void)vr; (void)v;
    CHECK("fmi2GetBoolean", GETTABLE);
    return n ? fail(c, "fmi2GetBoolean: the model has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    (void)vr; (void)v;
    CHECK("fmi2GetString", GETTABLE);
    return n ? fail(c, "fmi2GetString: the model has no String variables") : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    CHECK("fmi2SetReal", S_INSTANTIATED | S_INIT | S_EVENT | S_CONT);
    Instance *in = c;
    char msg[200];
    for (size_t k = 0; k < n; k++) {
        if (vr[k] >= (unsigned)model_n_real() || !model_settable_real(&in->m, vr[k], phase(in))) {
            snprintf(msg, sizeof msg, "fmi2SetReal: value reference %u cannot be set in %s", vr[k],
                     state_name(in->state));
            return fail(in, msg);
        }
        in->m.r[vr[k]] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    CHECK("fmi2SetInteger", S_INSTANTIATED | S_INIT | S_EVENT);
    Instance *in = c;
    for (size_t k = 0; k < n; k++) {
        if (model_int_index(vr[k]) < 0 || !model_settable_int(&in->m, vr[k], phase(in)))
            return fail(in, "fmi2SetInteger: this value reference cannot be set now");
        in->m.i[model_int_index(vr[k])] = v[k];
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    (void)vr; (void)v;
    CHECK("fmi2SetBoolean", S_INSTANTIATED | S_INIT | S_EVENT);
    return n ? fail(c, "fmi2SetBoolean: the model has no Boolean variables") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    (void)vr; (void)v;
    CHECK("fmi2SetString", S_INSTANTIATED | S_INIT | S_EVENT);
    return n ? fail(c, "fmi2SetString: the model has no String variables") : fmi2OK;
}

/* -- Model Exchange ----------------------------------------------------------------------- */
fmi2Status fmi2EnterEventMode(fmi2Component c) {
    CHECK("fmi2EnterEventMode", S_EVENT | S_CONT);
    Instance *in = c;
    in->state = S_EVENT;
    in->needs_update = 1;
    model_entered_event_mode(&in->m);
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    CHECK("fmi2NewDiscreteStates", S_EVENT);
    Instance *in = c;
    Model *m = &in->m;
    int ibefore[NI];
    memcpy(ibefore, m->i, sizeof ibefore);
    model_event_update(m, in->first_update);
    in->first_update = 0;
    /* a change of a state or a discrete variable asks for one more iteration (which changes nothing) */
    int changed = m->values_changed || memcmp(ibefore, m->i, sizeof ibefore) != 0;
    in->needs_update = changed && !m->terminate;
    info->newDiscreteStatesNeeded = in->needs_update;
    info->terminateSimulation = m->terminate;
    info->nominalsOfContinuousStatesChanged = m->nominals_changed;
    info->valuesOfContinuousStatesChanged = m->values_changed;
    info->nextEventTimeDefined = m->next_event_defined;
    info->nextEventTime = m->next_event_time;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    CHECK("fmi2EnterContinuousTimeMode", S_EVENT);
    Instance *in = c;
    if (in->needs_update)
        return fail(in, "fmi2EnterContinuousTimeMode: Illegal call sequence (newDiscreteStatesNeeded is true: "
                        "call fmi2NewDiscreteStates until it is false)");
    in->state = S_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enterEvent,
                                       fmi2Boolean *terminate) {
    (void)noSet;
    CHECK("fmi2CompletedIntegratorStep", S_CONT);
    Instance *in = c;
    *enterEvent = model_step_event(&in->m);
    *terminate = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) {
    CHECK("fmi2SetTime", S_EVENT | S_CONT);
    Instance *in = c;
    if (in->state == S_CONT && model_beyond_next_event(&in->m, t)) {
        char msg[200];
        snprintf(msg, sizeof msg, "fmi2SetTime: Illegal call sequence (t = %.17g is beyond nextEventTime = %.17g)", t,
                 in->m.next_event_time);
        return fail(in, msg);
    }
    in->m.time = t;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    CHECK("fmi2SetContinuousStates", S_CONT);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi2SetContinuousStates: wrong number of states");
    for (int k = 0; k < in->m.nx; k++) in->m.r[in->m.x_vr[k]] = x[k];
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    CHECK("fmi2GetDerivatives", S_EVENT | S_CONT | S_TERMINATED | S_ERROR);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi2GetDerivatives: wrong number of states");
    if (model_discard(&in->m)) {
        say(in, fmi2Discard, "fmi2GetDerivatives: x > x_discard on this trial step (Discard: retry a smaller step)");
        return fmi2Discard;
    }
    model_compute(&in->m);
    for (int k = 0; k < in->m.nx; k++) dx[k] = in->m.r[in->m.dx_vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    CHECK("fmi2GetEventIndicators", S_INIT | S_EVENT | S_CONT | S_TERMINATED | S_ERROR);
    Instance *in = c;
    if ((int)nz != in->m.nz) return fail(in, "fmi2GetEventIndicators: wrong number of event indicators");
    model_compute(&in->m);
    model_event_indicators(&in->m, z);
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK("fmi2GetContinuousStates", S_INIT | S_EVENT | S_CONT | S_TERMINATED | S_ERROR);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi2GetContinuousStates: wrong number of states");
    for (int k = 0; k < in->m.nx; k++) x[k] = in->m.r[in->m.x_vr[k]];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    CHECK("fmi2GetNominalsOfContinuousStates", S_INSTANTIATED | S_EVENT | S_CONT | S_TERMINATED | S_ERROR);
    Instance *in = c;
    if ((int)nx != in->m.nx) return fail(in, "fmi2GetNominalsOfContinuousStates: wrong number of states");
    for (int k = 0; k < in->m.nx; k++) x[k] = in->m.nominal[k];
    return fmi2OK;
}

/* -- not offered: FMU state, directional derivatives, Co-Simulation -------------------------- */
static fmi2Status refuse(fmi2Component c, const char *fn) {
    char msg[160];
    if (c == NULL) return fmi2Error;
    snprintf(msg, sizeof msg, "%s: not supported by this Model Exchange FMU", fn);
    return fail(c, msg);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return refuse(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; return refuse(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; return refuse(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) {
    (void)s; (void)n;
    return refuse(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    (void)s; (void)b; (void)n;
    return refuse(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    (void)s; (void)b; (void)n;
    return refuse(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dz[],
                                        fmi2Real dv[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dz; (void)dv;
    return refuse(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return refuse(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)vr; (void)n; (void)o; (void)v;
    return refuse(c, "fmi2GetRealOutputDerivatives");
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    (void)t; (void)h; (void)noSet;
    return refuse(c, "fmi2DoStep");
}
fmi2Status fmi2CancelStep(fmi2Component c) { return refuse(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) {
    (void)k; (void)v;
    return refuse(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)k; (void)v;
    return refuse(c, "fmi2GetRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) {
    (void)k; (void)v;
    return refuse(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    (void)k; (void)v;
    return refuse(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) {
    (void)k; (void)v;
    return refuse(c, "fmi2GetStringStatus");
}
