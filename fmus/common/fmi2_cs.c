/* FMI 2.0 Co-Simulation API shared by every slungload FMU.
 *
 * This file owns what FMI 2.0 defines: instantiation, the legal call order (one mask per
 * function, checked in one place), logging through fmi2CallbackFunctions, the typed getters
 * and setters, and FMU state save/restore/serialization (the model's state is the plain struct
 * ModelData, so a state is one copy). What FMI 2.0 and 3.0 do alike (the variable table, range
 * checks, communication time t = t_base + n * h) is in fmu_core.c. The physics is in the model's
 * file, behind fmu_model.h. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_core.h"

/* ------------------------------------------------------------------ states and call order */
typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INIT = 1 << 1,
    ST_STEP = 1 << 2,
    ST_STEP_FAILED = 1 << 3,
    ST_TERMINATED = 1 << 4,
    ST_ERROR = 1 << 5
} InstanceState;

#define ANY_STATE (ST_INSTANTIATED | ST_INIT | ST_STEP | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)
#define MASK_SETUP_EXPERIMENT (ST_INSTANTIATED)
#define MASK_ENTER_INIT (ST_INSTANTIATED)
#define MASK_EXIT_INIT (ST_INIT)
#define MASK_TERMINATE (ST_STEP | ST_STEP_FAILED)
#define MASK_RESET (ANY_STATE)
#define MASK_GET (ST_INSTANTIATED | ST_INIT | ST_STEP | ST_STEP_FAILED | ST_TERMINATED | ST_ERROR)
#define MASK_SET (ST_INSTANTIATED | ST_INIT | ST_STEP)
#define MASK_DO_STEP (ST_STEP)
#define MASK_FMU_STATE (ST_INSTANTIATED | ST_INIT | ST_STEP | ST_STEP_FAILED | ST_TERMINATED)
#define MASK_STATUS (ST_STEP | ST_STEP_FAILED)
#define MASK_DEBUG_LOGGING (ANY_STATE)

#define STATE_MAGIC 0x534c4731u /* "SLG1" */

typedef struct {
    unsigned int magic;
    char token[64];
    InstanceState state;
    CoreClock clock;    /* time = t_base + n_steps * h_step */
    int dirty;          /* outputs must be refreshed before a get (see refresh) */
    ModelData data;
} Snapshot;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    int log_on;
    int log_events, log_warning, log_error, log_all;
    Snapshot s;
    ModelLogger logger;
} Instance;

static const char *state_name(InstanceState st)
{
    switch (st) {
    case ST_INSTANTIATED: return "instantiated";
    case ST_INIT: return "initialization mode";
    case ST_STEP: return "step mode";
    case ST_STEP_FAILED: return "step failed";
    case ST_TERMINATED: return "terminated";
    default: return "error";
    }
}

/* ------------------------------------------------------------------ logging */
static int category_on(const Instance *c, fmi2Status status, const char *category)
{
    if (!c->log_on) return 0;
    if (c->log_all) return 1;
    if (status == fmi2Error || status == fmi2Fatal) return c->log_error;
    if (status == fmi2Warning) return c->log_warning;
    (void)category;
    return c->log_events;
}

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 4, 5)))
#endif
    ;

static void logf_(Instance *c, fmi2Status status, const char *category, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    /* Errors are always reported: an importer must be able to tell why a call failed. */
    if (!category_on(c, status, category) && status != fmi2Error && status != fmi2Fatal) return;
    if (c->cb.logger == NULL) return;
    char esc[2 * sizeof buf];
    size_t i, j;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    /* The message is passed as the format itself ('%' doubled), so importers that do not
     * expand variadic arguments still show it verbatim. */
    for (i = j = 0; buf[i] != '\0' && j + 2 < sizeof esc; i++) {
        if (buf[i] == '%') esc[j++] = '%';
        esc[j++] = buf[i];
    }
    esc[j] = '\0';
    c->cb.logger(c->cb.componentEnvironment, c->name, status, category, esc);
}

static void model_logger_cb(void *ctx, ModelStatus status, const char *category, const char *msg)
{
    fmi2Status st = status == MODEL_ERROR ? fmi2Error
                  : status == MODEL_WARNING ? fmi2Warning : fmi2OK;
    logf_((Instance *)ctx, st, category, "%s", msg);
}

static fmi2Status to_fmi(ModelStatus st)
{
    return st == MODEL_OK ? fmi2OK : st == MODEL_WARNING ? fmi2Warning : fmi2Error;
}

/* The single call-order check. */
static int allowed(Instance *c, const char *fn, int mask)
{
    if (c == NULL) return 0;
    if (c->s.state & mask) return 1;
    logf_(c, fmi2Error, "logStatusError", "%s must not be called in state '%s'", fn,
          state_name(c->s.state));
    c->s.state = ST_ERROR;
    return 0;
}

static fmi2Status fail(Instance *c, const char *fn, const char *why)
{
    logf_(c, fmi2Error, "logStatusError", "%s: %s", fn, why);
    c->s.state = ST_ERROR;
    return fmi2Error;
}

/* ------------------------------------------------------------------ variable access */
static const VariableInfo *lookup(Instance *c, const char *fn, fmi2ValueReference vr,
                                  VariableType type)
{
    static const char *tn[] = {"Real", "Integer", "Boolean"};
    if (vr >= (fmi2ValueReference)MODEL_N_VARIABLES) {
        logf_(c, fmi2Error, "logStatusError", "%s: unknown value reference %u (the FMU has %d)",
              fn, (unsigned)vr, (int)MODEL_N_VARIABLES);
        return NULL;
    }
    if (MODEL_VARIABLES[vr].type != type) {
        logf_(c, fmi2Error, "logStatusError", "%s: variable %s (vr %u) is %s, not %s", fn,
              MODEL_VARIABLES[vr].name, (unsigned)vr, tn[MODEL_VARIABLES[vr].type], tn[type]);
        return NULL;
    }
    return &MODEL_VARIABLES[vr];
}

/* May this variable be set in the current state? */
static int settable(Instance *c, const char *fn, const VariableInfo *v)
{
    if (v->causality == CAUS_OUTPUT || v->causality == CAUS_LOCAL) {
        logf_(c, fmi2Error, "logStatusError", "%s: %s is an %s and cannot be set", fn, v->name,
              v->causality == CAUS_OUTPUT ? "output" : "internal variable");
        return 0;
    }
    if (c->s.state == ST_STEP && v->causality == CAUS_PARAMETER && !v->tunable) {
        logf_(c, fmi2Error, "logStatusError",
              "%s: %s is a fixed parameter and cannot be set after initialization", fn, v->name);
        return 0;
    }
    return 1;
}

/* ------------------------------------------------------------------ FMI functions */
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Instance *c;
    size_t len;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL) return NULL;
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "%s", "this FMU supports Co-Simulation only");
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, MODEL_TOKEN) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError",
                              "fmi2Instantiate: GUID %s does not match this binary's %s",
                              fmuGUID ? fmuGUID : "(null)", MODEL_TOKEN);
        return NULL;
    }
    c = functions->allocateMemory ? functions->allocateMemory(1, sizeof *c)
                                  : calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    memset(c, 0, sizeof *c);
    c->cb = *functions;
    len = strlen(instanceName ? instanceName : "") + 1;
    c->name = c->cb.allocateMemory ? c->cb.allocateMemory(len, 1) : calloc(len, 1);
    if (c->name == NULL) {
        if (c->cb.freeMemory) c->cb.freeMemory(c); else free(c);
        return NULL;
    }
    memcpy(c->name, instanceName ? instanceName : "", len);
    c->log_on = loggingOn ? 1 : 0;
    c->log_events = c->log_warning = c->log_error = 1;
    c->logger.log = model_logger_cb;
    c->logger.ctx = c;
    c->s.magic = STATE_MAGIC;
    strncpy(c->s.token, MODEL_TOKEN, sizeof c->s.token - 1);
    c->s.state = ST_INSTANTIATED;
    c->s.dirty = 1;
    core_reset_data(&c->s.data);
    logf_(c, fmi2OK, "logEvents", "fmi2Instantiate: %s instantiated", MODEL_IDENTIFIER);
    return c;
}

void fmi2FreeInstance(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    fmi2CallbackFreeMemory fr;
    if (c == NULL) return;
    fr = c->cb.freeMemory;
    if (fr) { fr(c->name); fr(c); } else { free(c->name); free(c); }
}

fmi2Status fmi2SetDebugLogging(fmi2Component comp, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2SetDebugLogging", MASK_DEBUG_LOGGING)) return fmi2Error;
    c->log_on = loggingOn ? 1 : 0;
    if (n == 0) {
        c->log_events = c->log_warning = c->log_error = 1;
        return fmi2OK;
    }
    c->log_events = c->log_warning = c->log_error = c->log_all = 0;
    for (i = 0; i < n; i++) {
        if (strcmp(categories[i], "logEvents") == 0) c->log_events = 1;
        else if (strcmp(categories[i], "logStatusWarning") == 0) c->log_warning = 1;
        else if (strcmp(categories[i], "logStatusError") == 0) c->log_error = 1;
        else if (strcmp(categories[i], "logAll") == 0) c->log_all = 1;
        else {
            logf_(c, fmi2Warning, "logStatusWarning",
                  "fmi2SetDebugLogging: unknown log category '%s'", categories[i]);
            return fmi2Warning;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetupExperiment(fmi2Component comp, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *c = (Instance *)comp;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (!allowed(c, "fmi2SetupExperiment", MASK_SETUP_EXPERIMENT)) return fmi2Error;
    core_clock_start(&c->s.clock, startTime);
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2EnterInitializationMode", MASK_ENTER_INIT)) return fmi2Error;
    c->s.state = ST_INIT;
    c->s.dirty = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    ModelStatus st;
    if (!allowed(c, "fmi2ExitInitializationMode", MASK_EXIT_INIT)) return fmi2Error;
    st = core_check_all(&c->s.data, &c->logger, "fmi2ExitInitializationMode");
    if (st == MODEL_ERROR) {
        c->s.state = ST_ERROR;
        return fmi2Error;
    }
    st = model_initialize(&c->s.data, &c->logger);
    if (st == MODEL_ERROR) {
        c->s.state = ST_ERROR;
        return fmi2Error;
    }
    c->s.dirty = 0;
    c->s.state = ST_STEP;
    logf_(c, fmi2OK, "logEvents", "fmi2ExitInitializationMode: initialized at t = %.16g",
          c->s.clock.time);
    return to_fmi(st);
}

fmi2Status fmi2Terminate(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2Terminate", MASK_TERMINATE)) return fmi2Error;
    c->s.state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2Reset", MASK_RESET)) return fmi2Error;
    core_reset_data(&c->s.data);
    c->s.state = ST_INSTANTIATED;
    core_clock_start(&c->s.clock, 0.0);
    c->s.dirty = 1;
    return fmi2OK;
}

/* Outputs are refreshed before initialization, and in step mode after an input changed for a
 * model with direct feedthrough (core_refresh). */
static void refresh(Instance *c)
{
    core_refresh(&c->s.data, &c->s.dirty, (c->s.state & (ST_INSTANTIATED | ST_INIT)) != 0,
                 c->s.state == ST_STEP);
}

fmi2Status fmi2GetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2GetReal", MASK_GET)) return fmi2Error;
    refresh(c);
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(c, "fmi2GetReal", vr[i], VAR_REAL);
        if (v == NULL) return fmi2Error;
        value[i] = *(const double *)core_value(&c->s.data, v);
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2GetInteger", MASK_GET)) return fmi2Error;
    refresh(c);
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(c, "fmi2GetInteger", vr[i], VAR_INTEGER);
        if (v == NULL) return fmi2Error;
        value[i] = *(const int *)core_value(&c->s.data, v);
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2GetBoolean", MASK_GET)) return fmi2Error;
    refresh(c);
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(c, "fmi2GetBoolean", vr[i], VAR_BOOLEAN);
        if (v == NULL) return fmi2Error;
        value[i] = *(const int *)core_value(&c->s.data, v) ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (!allowed(c, "fmi2GetString", MASK_GET)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError", "fmi2GetString: this FMU has no String variables");
    return fmi2Error;
}

/* After a value was set: a tunable parameter changed in step mode is re-checked, and restored
 * on failure (core_retune). */
static int commit_tunable(Instance *c, const char *fn, const VariableInfo *v, const void *old,
                          size_t size)
{
    return core_retune(&c->s.data, &c->logger, fn, v, old, size, c->s.state == ST_STEP,
                       c->s.clock.time, &c->s.dirty);
}

fmi2Status fmi2SetReal(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2SetReal", MASK_SET)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(c, "fmi2SetReal", vr[i], VAR_REAL);
        double old;
        if (v == NULL || !settable(c, "fmi2SetReal", v)
            || !core_check_real(&c->logger, "fmi2SetReal", v, value[i]))
            return fmi2Error;
        old = *(double *)core_value(&c->s.data, v);
        *(double *)core_value(&c->s.data, v) = value[i];
        if (!commit_tunable(c, "fmi2SetReal", v, &old, sizeof old)) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2SetInteger", MASK_SET)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(c, "fmi2SetInteger", vr[i], VAR_INTEGER);
        int old;
        if (v == NULL || !settable(c, "fmi2SetInteger", v)) return fmi2Error;
        if (!core_check_int(&c->logger, "fmi2SetInteger", v, (long)value[i])) return fmi2Error;
        old = *(int *)core_value(&c->s.data, v);
        *(int *)core_value(&c->s.data, v) = value[i];
        if (!commit_tunable(c, "fmi2SetInteger", v, &old, sizeof old)) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    Instance *c = (Instance *)comp;
    size_t i;
    if (!allowed(c, "fmi2SetBoolean", MASK_SET)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        const VariableInfo *v = lookup(c, "fmi2SetBoolean", vr[i], VAR_BOOLEAN);
        int old;
        if (v == NULL || !settable(c, "fmi2SetBoolean", v)) return fmi2Error;
        old = *(int *)core_value(&c->s.data, v);
        *(int *)core_value(&c->s.data, v) = value[i] ? 1 : 0;
        if (!commit_tunable(c, "fmi2SetBoolean", v, &old, sizeof old)) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component comp, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    Instance *c = (Instance *)comp;
    (void)vr;
    (void)value;
    if (!allowed(c, "fmi2SetString", MASK_SET)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError", "fmi2SetString: this FMU has no String variables");
    return fmi2Error;
}

/* ------------------------------------------------------------------ FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    Instance *c = (Instance *)comp;
    Snapshot *snap;
    if (!allowed(c, "fmi2GetFMUstate", MASK_FMU_STATE)) return fmi2Error;
    snap = (Snapshot *)*state;
    if (snap == NULL) {
        snap = c->cb.allocateMemory ? c->cb.allocateMemory(1, sizeof *snap)
                                    : calloc(1, sizeof *snap);
        if (snap == NULL) return fail(c, "fmi2GetFMUstate", "out of memory");
    }
    *snap = c->s;
    *state = snap;
    return fmi2OK;
}

static fmi2Status restore(Instance *c, const char *fn, const Snapshot *snap)
{
    if (snap->magic != STATE_MAGIC || !core_token_is_ours(snap->token, sizeof snap->token)) {
        logf_(c, fmi2Error, "logStatusError",
              "%s: the state was not saved by this FMU (token %.40s, expected %s)", fn,
              snap->token, MODEL_TOKEN);
        return fmi2Error;
    }
    c->s = *snap;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component comp, fmi2FMUstate state)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SetFMUstate", MASK_FMU_STATE)) return fmi2Error;
    if (state == NULL) return fail(c, "fmi2SetFMUstate", "state is NULL");
    return restore(c, "fmi2SetFMUstate", (const Snapshot *)state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component comp, fmi2FMUstate *state)
{
    Instance *c = (Instance *)comp;
    if (c == NULL || state == NULL || *state == NULL) return fmi2OK;
    if (c->cb.freeMemory) c->cb.freeMemory(*state); else free(*state);
    *state = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component comp, fmi2FMUstate state, size_t *size)
{
    Instance *c = (Instance *)comp;
    (void)state;
    if (!allowed(c, "fmi2SerializedFMUstateSize", MASK_FMU_STATE)) return fmi2Error;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component comp, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2SerializeFMUstate", MASK_FMU_STATE)) return fmi2Error;
    if (state == NULL || size < sizeof(Snapshot))
        return fail(c, "fmi2SerializeFMUstate", "state is NULL or the buffer is too small");
    memcpy(bytes, state, sizeof(Snapshot));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component comp, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state)
{
    Instance *c = (Instance *)comp;
    Snapshot *snap;
    if (!allowed(c, "fmi2DeSerializeFMUstate", MASK_FMU_STATE)) return fmi2Error;
    if (size != sizeof(Snapshot)) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DeSerializeFMUstate: expected %lu bytes but got %lu",
              (unsigned long)sizeof(Snapshot), (unsigned long)size);
        return fmi2Error;
    }
    snap = (Snapshot *)*state;
    if (snap == NULL) {
        snap = c->cb.allocateMemory ? c->cb.allocateMemory(1, sizeof *snap)
                                    : calloc(1, sizeof *snap);
        if (snap == NULL) return fail(c, "fmi2DeSerializeFMUstate", "out of memory");
    }
    memcpy(snap, bytes, sizeof *snap);
    if (snap->magic != STATE_MAGIC || !core_token_is_ours(snap->token, sizeof snap->token)) {
        if (*state == NULL) { if (c->cb.freeMemory) c->cb.freeMemory(snap); else free(snap); }
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DeSerializeFMUstate: the bytes are not a state of this FMU");
        return fmi2Error;
    }
    *state = snap;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component comp, const fmi2ValueReference vU[],
                                        size_t nU, const fmi2ValueReference vK[], size_t nK,
                                        const fmi2Real dvK[], fmi2Real dvU[])
{
    Instance *c = (Instance *)comp;
    (void)vU; (void)nU; (void)vK; (void)nK; (void)dvK; (void)dvU;
    if (c == NULL) return fmi2Error;
    logf_(c, fmi2Error, "logStatusError",
          "fmi2GetDirectionalDerivative: not provided (providesDirectionalDerivative=false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------ Co-Simulation */
fmi2Status fmi2SetRealInputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    (void)vr; (void)order; (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError",
          "fmi2SetRealInputDerivatives: inputs are held constant over a step (canInterpolateInputs=false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component comp, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    Instance *c = (Instance *)comp;
    (void)vr; (void)order; (void)value;
    if (c == NULL) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    logf_(c, fmi2Error, "logStatusError",
          "fmi2GetRealOutputDerivatives: not provided (maxOutputDerivativeOrder=0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component comp, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *c = (Instance *)comp;
    ModelStatus st;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(c, "fmi2DoStep", MASK_DO_STEP)) return fmi2Error;
    if (!(communicationStepSize > 0.0)) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DoStep: communication step size must be > 0 but was %.16g",
              communicationStepSize);
        return fmi2Error;
    }
    if (fabs(currentCommunicationPoint - c->s.clock.time) > core_clock_tolerance(&c->s.clock)) {
        logf_(c, fmi2Error, "logStatusError",
              "fmi2DoStep: expected communication point %.16f but was %.16f", c->s.clock.time,
              currentCommunicationPoint);
        return fmi2Error;
    }
    st = model_step(&c->s.data, currentCommunicationPoint, communicationStepSize, &c->logger);
    c->s.dirty = 0;    /* model_step computed the outputs from the inputs as they are */
    if (st == MODEL_ERROR) {
        c->s.state = ST_ERROR;
        return fmi2Error;
    }
    core_clock_advance(&c->s.clock, currentCommunicationPoint, communicationStepSize);
    return to_fmi(st);
}

fmi2Status fmi2CancelStep(fmi2Component comp)
{
    Instance *c = (Instance *)comp;
    if (c == NULL) return fmi2Error;
    logf_(c, fmi2Error, "logStatusError", "fmi2CancelStep: steps are synchronous");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Status *value)
{
    Instance *c = (Instance *)comp;
    (void)s;
    if (!allowed(c, "fmi2GetStatus", MASK_STATUS)) return fmi2Error;
    *value = fmi2OK;
    return fmi2OK;
}

fmi2Status fmi2GetRealStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2GetRealStatus", MASK_STATUS)) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = c->s.clock.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)comp; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component comp, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *c = (Instance *)comp;
    if (!allowed(c, "fmi2GetBooleanStatus", MASK_STATUS)) return fmi2Error;
    if (s == fmi2Terminated) {
        *value = fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component comp, const fmi2StatusKind s, fmi2String *value)
{
    (void)comp; (void)s; (void)value;
    return fmi2Discard;
}
