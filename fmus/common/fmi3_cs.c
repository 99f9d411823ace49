/* FMI 3.0 Co-Simulation API shared by every slungload FMU (the FMI 2.0 twin is fmi2_cs.c).
 *
 * This file owns what FMI 3.0 defines: instantiation, the state machine of the standard (one
 * mask of legal states per function, checked in one place; every fmi3Error return moves the
 * instance to Terminated, as the standard's FMU State Settable super state says), logging
 * through fmi3LogMessageCallback, the typed getters and setters (every variable a scalar), the
 * independent variable `time` (the value reference after the table's last), stopTime and FMU
 * state save/restore/serialization (the model's state is the plain struct ModelData). What FMI
 * 2.0 and 3.0 do alike (the variable table, range checks, communication time t = t_base + n * h)
 * is in fmu_core.c.
 *
 * The FMU declares hasEventMode = false, so Event Mode is never entered: an instantiation with
 * eventModeUsed = true is refused, fmi3ExitInitializationMode goes straight to Step Mode, and
 * fmi3EnterStepMode (legal only in Event Mode) and fmi3EnterEventMode always return fmi3Error.
 * The physics is in the model's file, behind fmu_model.h, shared with the FMI 2.0 build; the
 * functions of interfaces and capabilities the FMU does not offer are in fmi3_refused.c. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3_cs.h"
#include "fmu_core.h"

/* ------------------------------------------------------------------ states and call order */
typedef enum {
    ST_INSTANTIATED = 1 << 0,
    ST_INIT = 1 << 1,       /* Initialization Mode */
    ST_EVENT = 1 << 2,      /* Event Mode: unreachable (eventModeUsed is always false) */
    ST_STEP = 1 << 3,       /* Step Mode */
    ST_TERMINATED = 1 << 4
} InstanceState;

/* FMU State Settable: every state of an instance. Configuration, Reconfiguration and
 * Intermediate Update Mode do not exist for this FMU (no structural parameters, no intermediate
 * update), so no function can lead there. */
#define ANY_STATE (ST_INSTANTIATED | ST_INIT | ST_EVENT | ST_STEP | ST_TERMINATED)
#define INITIALIZED (ST_EVENT | ST_STEP)
#define MASK_DEBUG_LOGGING ANY_STATE
#define MASK_ENTER_INIT ST_INSTANTIATED
#define MASK_EXIT_INIT ST_INIT
#define MASK_ENTER_EVENT ST_STEP            /* and only when eventModeUsed: never here */
#define MASK_TERMINATE INITIALIZED
#define MASK_RESET ANY_STATE
#define MASK_GET (ST_INSTANTIATED | ST_INIT | ST_EVENT | ST_STEP | ST_TERMINATED)
#define MASK_SET (ST_INSTANTIATED | ST_INIT | ST_EVENT | ST_STEP)
#define MASK_FMU_STATE ANY_STATE
#define MASK_UPDATE_DISCRETE ST_EVENT
#define MASK_ENTER_STEP ST_EVENT
#define MASK_DO_STEP ST_STEP
#define MASK_OUTPUT_DERIVATIVES (ST_STEP | ST_TERMINATED)

#define STATE_MAGIC 0x534c4733u /* "SLG3" */
#define VR_TIME ((fmi3ValueReference)MODEL_N_VARIABLES)

typedef struct {
    unsigned int magic;
    char token[64];
    InstanceState state;
    int after_error;    /* Terminated because a call returned fmi3Error */
    CoreClock clock;    /* time = t_base + n_steps * h_step */
    int stop_defined;
    double stop_time;
    int dirty;          /* outputs must be refreshed before a get (see refresh) */
    ModelData data;
} Snapshot;

typedef struct {
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log_message;
    char *name;
    int log_events, log_warning, log_error, log_all;
    Snapshot s;
    ModelLogger logger;
} Instance;

static const char *state_name(const Instance *c)
{
    switch (c->s.state) {
    case ST_INSTANTIATED: return "Instantiated";
    case ST_INIT: return "Initialization Mode";
    case ST_EVENT: return "Event Mode";
    case ST_STEP: return "Step Mode";
    default: return c->s.after_error ? "Terminated (after an error)" : "Terminated";
    }
}

/* ------------------------------------------------------------------ logging */
static int category_on(const Instance *c, const char *category)
{
    if (c->log_all) return 1;
    if (strcmp(category, "logEvents") == 0) return c->log_events;
    if (strcmp(category, "logStatusWarning") == 0) return c->log_warning;
    if (strcmp(category, "logStatusError") == 0) return c->log_error;
    return 0;
}

static void emit(Instance *c, fmi3Status status, const char *category, const char *msg)
{
    char esc[2048];
    size_t i, j;
    /* Errors are always reported: an importer must be able to tell why a call failed. */
    if (c->log_message == NULL) return;
    if (status != fmi3Error && status != fmi3Fatal && !category_on(c, category)) return;
    /* '#' is FMI 3.0's escape character in messages (#<vr># names a variable): double it. */
    for (i = j = 0; msg[i] != '\0' && j + 2 < sizeof esc; i++) {
        if (msg[i] == '#') esc[j++] = '#';
        esc[j++] = msg[i];
    }
    esc[j] = '\0';
    c->log_message(c->env, status, category, esc);
}

static void logf_(Instance *c, fmi3Status status, const char *category, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 4, 5)))
#endif
    ;

static void logf_(Instance *c, fmi3Status status, const char *category, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(c, status, category, buf);
}

/* Log an error and enter Terminated (the standard: a function that returns fmi3Error leaves
 * the instance in Terminated; fmi3SetFMUState or fmi3Reset bring it back). */
static fmi3Status errorf(Instance *c, const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static fmi3Status errorf(Instance *c, const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    emit(c, fmi3Error, "logStatusError", buf);
    c->s.state = ST_TERMINATED;
    c->s.after_error = 1;
    return fmi3Error;
}

static fmi3Status model_failed(Instance *c)
{
    /* the model has logged the reason, naming the variable */
    c->s.state = ST_TERMINATED;
    c->s.after_error = 1;
    return fmi3Error;
}

static void model_logger_cb(void *ctx, ModelStatus status, const char *category, const char *msg)
{
    fmi3Status st = status == MODEL_ERROR ? fmi3Error
                  : status == MODEL_WARNING ? fmi3Warning : fmi3OK;
    emit((Instance *)ctx, st, category, msg);
}

static fmi3Status to_fmi(ModelStatus st)
{
    return st == MODEL_OK ? fmi3OK : st == MODEL_WARNING ? fmi3Warning : fmi3Error;
}

/* The single call-order check. */
static int allowed(Instance *c, const char *fn, int mask)
{
    if (c == NULL) return 0;
    if (c->s.state & mask) return 1;
    errorf(c, "%s must not be called in state %s", fn, state_name(c));
    return 0;
}

/* ------------------------------------------------------------------ variable access */
static const char *const TYPE_NAME[] = {"Float64", "Int32", "Boolean"};

static const VariableInfo *lookup(Instance *c, const char *fn, fmi3ValueReference vr,
                                  const char *type)
{
    const VariableInfo *v;
    if (vr == VR_TIME) {
        if (strcmp(type, "Float64") != 0)
            errorf(c, "%s: variable time (vr %u) is Float64, not %s", fn, (unsigned)vr, type);
        else
            errorf(c, "%s: time (vr %u) is the independent variable", fn, (unsigned)vr);
        return NULL;
    }
    if (vr > VR_TIME) {
        errorf(c, "%s: unknown value reference %u (the FMU has 0..%u)", fn, (unsigned)vr,
               (unsigned)VR_TIME);
        return NULL;
    }
    v = &MODEL_VARIABLES[vr];
    if (strcmp(TYPE_NAME[v->type], type) != 0) {
        errorf(c, "%s: variable %s (vr %u) is %s, not %s", fn, v->name, (unsigned)vr,
               TYPE_NAME[v->type], type);
        return NULL;
    }
    return v;
}

/* Every variable of this FMU is a scalar: one value per value reference. */
static int sizes_match(Instance *c, const char *fn, size_t nvr, size_t n_values)
{
    if (nvr == n_values) return 1;
    errorf(c, "%s: %lu values for %lu value references (every variable is a scalar)", fn,
           (unsigned long)n_values, (unsigned long)nvr);
    return 0;
}

/* May this variable be set in the current state? */
static int settable(Instance *c, const char *fn, const VariableInfo *v)
{
    if (v->causality == CAUS_OUTPUT || v->causality == CAUS_LOCAL) {
        errorf(c, "%s: %s is an %s (initial = calculated) and cannot be set", fn, v->name,
               v->causality == CAUS_OUTPUT ? "output" : "internal variable");
        return 0;
    }
    if ((c->s.state & INITIALIZED) && v->causality == CAUS_PARAMETER && !v->tunable) {
        errorf(c, "%s: %s is a fixed parameter and cannot be set after initialization", fn,
               v->name);
        return 0;
    }
    return 1;
}

/* After a value was set: a tunable parameter changed once initialized is re-checked, and
 * restored on failure (core_retune); the refusal enters Terminated. */
static int commit_tunable(Instance *c, const char *fn, const VariableInfo *v, const void *old,
                          size_t size)
{
    if (core_retune(&c->s.data, &c->logger, fn, v, old, size, (c->s.state & INITIALIZED) != 0,
                    c->s.clock.time, &c->s.dirty))
        return 1;
    errorf(c, "%s: the change of %s was refused (see above)", fn, v->name);
    return 0;
}

/* Outputs are refreshed before initialization, and in Step Mode after an input changed for a
 * model with direct feedthrough (core_refresh). */
static void refresh(Instance *c)
{
    core_refresh(&c->s.data, &c->s.dirty, (c->s.state & (ST_INSTANTIATED | ST_INIT)) != 0,
                 c->s.state == ST_STEP);
}

/* ------------------------------------------------------------------ instantiation */
const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName,
                                         fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Instance *c;
    size_t len;
    char why[512];
    (void)resourcePath;
    (void)visible;
    (void)earlyReturnAllowed; /* doStep never returns early */
    (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    why[0] = '\0';
    if (instanceName == NULL || instanceName[strspn(instanceName, " \t\r\n")] == '\0')
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: instanceName must be a non-empty "
                 "string");
    else if (instantiationToken == NULL || strcmp(instantiationToken, MODEL_TOKEN) != 0)
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: instantiationToken %s does not "
                 "match this binary's %s", instantiationToken ? instantiationToken : "(null)",
                 MODEL_TOKEN);
    else if (eventModeUsed)
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: eventModeUsed = true, but this "
                 "FMU has hasEventMode = false");
    else if (nRequiredIntermediateVariables > 0)
        snprintf(why, sizeof why, "fmi3InstantiateCoSimulation: %lu required intermediate "
                 "variables, but no variable has intermediateUpdate = true",
                 (unsigned long)nRequiredIntermediateVariables);
    if (why[0] != '\0') {
        if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError", why);
        return NULL;
    }
    c = calloc(1, sizeof *c);
    if (c == NULL) return NULL;
    len = strlen(instanceName) + 1;
    c->name = malloc(len);
    if (c->name == NULL) {
        free(c);
        return NULL;
    }
    memcpy(c->name, instanceName, len);
    c->env = instanceEnvironment;
    c->log_message = logMessage;
    c->log_events = c->log_warning = c->log_error = c->log_all = loggingOn ? 1 : 0;
    c->logger.log = model_logger_cb;
    c->logger.ctx = c;
    c->s.magic = STATE_MAGIC;
    strncpy(c->s.token, MODEL_TOKEN, sizeof c->s.token - 1);
    c->s.state = ST_INSTANTIATED;
    c->s.dirty = 1;
    core_reset_data(&c->s.data);
    logf_(c, fmi3OK, "logEvents", "fmi3InstantiateCoSimulation: %s instantiated as '%s'",
          MODEL_IDENTIFIER, c->name);
    return c;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateModelExchange: this FMU is Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage)
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "fmi3InstantiateScheduledExecution: this FMU is Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (c == NULL) return;
    free(c->name);
    free(c);
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    Instance *c = (Instance *)instance;
    size_t i;
    int on = loggingOn ? 1 : 0;
    if (!allowed(c, "fmi3SetDebugLogging", MASK_DEBUG_LOGGING)) return fmi3Error;
    if (nCategories > 0 && categories == NULL)
        return errorf(c, "fmi3SetDebugLogging: nCategories = %lu but categories is NULL",
                      (unsigned long)nCategories);
    if (nCategories == 0) {
        c->log_events = c->log_warning = c->log_error = c->log_all = on;
        return fmi3OK;
    }
    for (i = 0; i < nCategories; i++) {
        const char *cat = categories[i] ? categories[i] : "(null)";
        if (strcmp(cat, "logEvents") == 0) c->log_events = on;
        else if (strcmp(cat, "logStatusWarning") == 0) c->log_warning = on;
        else if (strcmp(cat, "logStatusError") == 0) c->log_error = on;
        else if (strcmp(cat, "logAll") == 0) c->log_all = on;
        else
            return errorf(c, "fmi3SetDebugLogging: unknown log category '%s' (the FMU has "
                          "logEvents, logStatusWarning, logStatusError, logAll)", cat);
    }
    return fmi3OK;
}

/* ------------------------------------------------------------------ modes */
fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    Instance *c = (Instance *)instance;
    (void)toleranceDefined; /* fixed-step: the communication step is not error-controlled */
    (void)tolerance;
    if (!allowed(c, "fmi3EnterInitializationMode", MASK_ENTER_INIT)) return fmi3Error;
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime)))
        return errorf(c, "fmi3EnterInitializationMode: startTime = %.16g, stopTime = %.16g "
                      "(stopTimeDefined = %d): startTime must be finite and stopTime not before "
                      "it", startTime, stopTime, stopTimeDefined ? 1 : 0);
    core_clock_start(&c->s.clock, startTime);
    c->s.stop_defined = stopTimeDefined ? 1 : 0;
    c->s.stop_time = stopTime;
    c->s.state = ST_INIT;
    c->s.dirty = 1;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    ModelStatus st;
    if (!allowed(c, "fmi3ExitInitializationMode", MASK_EXIT_INIT)) return fmi3Error;
    if (core_check_all(&c->s.data, &c->logger, "fmi3ExitInitializationMode") == MODEL_ERROR)
        return model_failed(c);
    st = model_initialize(&c->s.data, &c->logger);
    if (st == MODEL_ERROR) return model_failed(c);
    c->s.dirty = 0;
    c->s.state = ST_STEP; /* eventModeUsed = false: Step Mode, not Event Mode */
    logf_(c, fmi3OK, "logEvents", "fmi3ExitInitializationMode: initialized at t = %.16g, in "
          "Step Mode", c->s.clock.time);
    return to_fmi(st);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3EnterEventMode", MASK_ENTER_EVENT)) return fmi3Error;
    return errorf(c, "fmi3EnterEventMode must not be called: the instance was created with "
                  "eventModeUsed = false (hasEventMode = false)");
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    /* Legal only in Event Mode, which this FMU never enters: after
     * fmi3ExitInitializationMode the instance is already in Step Mode. */
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3EnterStepMode", MASK_ENTER_STEP)) return fmi3Error;
    c->s.state = ST_STEP;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3Terminate", MASK_TERMINATE)) return fmi3Error;
    c->s.state = ST_TERMINATED;
    c->s.after_error = 0;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3Reset", MASK_RESET)) return fmi3Error;
    core_reset_data(&c->s.data);
    c->s.state = ST_INSTANTIATED;
    c->s.after_error = 0;
    core_clock_start(&c->s.clock, 0.0);
    c->s.stop_defined = 0;
    c->s.stop_time = 0.0;
    c->s.dirty = 1;
    return fmi3OK;
}

/* ------------------------------------------------------------------ getters */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    if (!allowed(c, "fmi3GetFloat64", MASK_GET)) return fmi3Error;
    if (!sizes_match(c, "fmi3GetFloat64", nValueReferences, nValues)) return fmi3Error;
    refresh(c);
    for (i = 0; i < nValueReferences; i++) {
        const VariableInfo *v;
        if (valueReferences[i] == VR_TIME) {
            values[i] = c->s.clock.time;
            continue;
        }
        v = lookup(c, "fmi3GetFloat64", valueReferences[i], "Float64");
        if (v == NULL) return fmi3Error;
        values[i] = *(const double *)core_value(&c->s.data, v);
    }
    return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    if (!allowed(c, "fmi3GetInt32", MASK_GET)) return fmi3Error;
    if (!sizes_match(c, "fmi3GetInt32", nValueReferences, nValues)) return fmi3Error;
    refresh(c);
    for (i = 0; i < nValueReferences; i++) {
        const VariableInfo *v = lookup(c, "fmi3GetInt32", valueReferences[i], "Int32");
        if (v == NULL) return fmi3Error;
        values[i] = (fmi3Int32)*(const int *)core_value(&c->s.data, v);
    }
    return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    if (!allowed(c, "fmi3GetBoolean", MASK_GET)) return fmi3Error;
    if (!sizes_match(c, "fmi3GetBoolean", nValueReferences, nValues)) return fmi3Error;
    refresh(c);
    for (i = 0; i < nValueReferences; i++) {
        const VariableInfo *v = lookup(c, "fmi3GetBoolean", valueReferences[i], "Boolean");
        if (v == NULL) return fmi3Error;
        values[i] = *(const int *)core_value(&c->s.data, v) ? fmi3True : fmi3False;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------------ setters */
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    if (!allowed(c, "fmi3SetFloat64", MASK_SET)) return fmi3Error;
    if (!sizes_match(c, "fmi3SetFloat64", nValueReferences, nValues)) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const VariableInfo *v = lookup(c, "fmi3SetFloat64", valueReferences[i], "Float64");
        double old;
        if (v == NULL || !settable(c, "fmi3SetFloat64", v)) return fmi3Error;
        if (!core_check_real(&c->logger, "fmi3SetFloat64", v, values[i])) return model_failed(c);
        old = *(double *)core_value(&c->s.data, v);
        *(double *)core_value(&c->s.data, v) = values[i];
        if (!commit_tunable(c, "fmi3SetFloat64", v, &old, sizeof old)) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    if (!allowed(c, "fmi3SetInt32", MASK_SET)) return fmi3Error;
    if (!sizes_match(c, "fmi3SetInt32", nValueReferences, nValues)) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const VariableInfo *v = lookup(c, "fmi3SetInt32", valueReferences[i], "Int32");
        int old;
        if (v == NULL || !settable(c, "fmi3SetInt32", v)) return fmi3Error;
        if (!core_check_int(&c->logger, "fmi3SetInt32", v, (long)values[i])) return model_failed(c);
        old = *(int *)core_value(&c->s.data, v);
        *(int *)core_value(&c->s.data, v) = (int)values[i];
        if (!commit_tunable(c, "fmi3SetInt32", v, &old, sizeof old)) return fmi3Error;
    }
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    size_t i;
    if (!allowed(c, "fmi3SetBoolean", MASK_SET)) return fmi3Error;
    if (!sizes_match(c, "fmi3SetBoolean", nValueReferences, nValues)) return fmi3Error;
    for (i = 0; i < nValueReferences; i++) {
        const VariableInfo *v = lookup(c, "fmi3SetBoolean", valueReferences[i], "Boolean");
        int old;
        if (v == NULL || !settable(c, "fmi3SetBoolean", v)) return fmi3Error;
        old = *(int *)core_value(&c->s.data, v);
        *(int *)core_value(&c->s.data, v) = values[i] ? 1 : 0;
        if (!commit_tunable(c, "fmi3SetBoolean", v, &old, sizeof old)) return fmi3Error;
    }
    return fmi3OK;
}

/* ------------------------------------------------------------------ FMU state */
static Snapshot *new_snapshot(Instance *c, const char *fn)
{
    Snapshot *snap = calloc(1, sizeof *snap);
    if (snap == NULL) errorf(c, "%s: out of memory", fn);
    return snap;
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = (Instance *)instance;
    Snapshot *snap;
    if (!allowed(c, "fmi3GetFMUState", MASK_FMU_STATE)) return fmi3Error;
    if (FMUState == NULL) return errorf(c, "fmi3GetFMUState: FMUState is NULL");
    snap = (Snapshot *)*FMUState;
    if (snap == NULL && (snap = new_snapshot(c, "fmi3GetFMUState")) == NULL) return fmi3Error;
    *snap = c->s;
    *FMUState = snap;
    return fmi3OK;
}

static int is_ours(const Snapshot *snap)
{
    return snap->magic == STATE_MAGIC && core_token_is_ours(snap->token, sizeof snap->token);
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    Instance *c = (Instance *)instance;
    const Snapshot *snap = (const Snapshot *)FMUState;
    if (!allowed(c, "fmi3SetFMUState", MASK_FMU_STATE)) return fmi3Error;
    if (snap == NULL) return errorf(c, "fmi3SetFMUState: FMUState is NULL");
    if (!is_ours(snap))
        return errorf(c, "fmi3SetFMUState: the state was not saved by this FMU (expected token "
                      "%s)", MODEL_TOKEN);
    c->s = *snap;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3FreeFMUState", MASK_FMU_STATE)) return fmi3Error;
    if (FMUState == NULL) return fmi3OK;
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    Instance *c = (Instance *)instance;
    (void)FMUState;
    if (!allowed(c, "fmi3SerializedFMUStateSize", MASK_FMU_STATE)) return fmi3Error;
    *size = sizeof(Snapshot);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3SerializeFMUState", MASK_FMU_STATE)) return fmi3Error;
    if (FMUState == NULL || size < sizeof(Snapshot))
        return errorf(c, "fmi3SerializeFMUState: FMUState is NULL or the buffer has %lu bytes, "
                      "not %lu", (unsigned long)size, (unsigned long)sizeof(Snapshot));
    memcpy(serializedState, FMUState, sizeof(Snapshot));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    Instance *c = (Instance *)instance;
    Snapshot *snap;
    if (!allowed(c, "fmi3DeserializeFMUState", MASK_FMU_STATE)) return fmi3Error;
    if (size != sizeof(Snapshot))
        return errorf(c, "fmi3DeserializeFMUState: expected %lu bytes but got %lu",
                      (unsigned long)sizeof(Snapshot), (unsigned long)size);
    if ((snap = new_snapshot(c, "fmi3DeserializeFMUState")) == NULL) return fmi3Error;
    memcpy(snap, serializedState, sizeof *snap);
    if (!is_ours(snap)) {
        free(snap);
        return errorf(c, "fmi3DeserializeFMUState: the bytes are not a state of this FMU");
    }
    *FMUState = snap;
    return fmi3OK;
}

/* ------------------------------------------------------------------ Co-Simulation */
fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    Instance *c = (Instance *)instance;
    ModelStatus st;
    double t_next, tol;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!allowed(c, "fmi3DoStep", MASK_DO_STEP)) return fmi3Error;
    if (!eventHandlingNeeded || !terminateSimulation || !earlyReturn || !lastSuccessfulTime)
        return errorf(c, "fmi3DoStep: an output argument pointer is NULL");
    /* no events, no termination request, never an early return */
    *eventHandlingNeeded = fmi3False;
    *terminateSimulation = fmi3False;
    *earlyReturn = fmi3False;
    *lastSuccessfulTime = c->s.clock.time;
    tol = core_clock_tolerance(&c->s.clock);
    if (!(communicationStepSize > 0.0))
        return errorf(c, "fmi3DoStep: communication step size must be > 0 but was %.16g",
                      communicationStepSize);
    if (fabs(currentCommunicationPoint - c->s.clock.time) > tol)
        return errorf(c, "fmi3DoStep: expected communication point %.16f but was %.16f",
                      c->s.clock.time, currentCommunicationPoint);
    t_next = currentCommunicationPoint + communicationStepSize;
    if (c->s.stop_defined && t_next > c->s.stop_time + tol)
        return errorf(c, "fmi3DoStep: the step to %.16f would pass stopTime = %.16f", t_next,
                      c->s.stop_time);
    st = model_step(&c->s.data, currentCommunicationPoint, communicationStepSize, &c->logger);
    c->s.dirty = 0;    /* model_step computed the outputs from the inputs as they are */
    if (st == MODEL_ERROR) return model_failed(c);
    core_clock_advance(&c->s.clock, currentCommunicationPoint, communicationStepSize);
    *lastSuccessfulTime = c->s.clock.time;
    return to_fmi(st);
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance,
                                    const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues)
{
    Instance *c = (Instance *)instance;
    (void)valueReferences; (void)orders; (void)values; (void)nValues;
    if (!allowed(c, "fmi3GetOutputDerivatives", MASK_OUTPUT_DERIVATIVES)) return fmi3Error;
    if (nValueReferences == 0) return fmi3OK;
    return errorf(c, "fmi3GetOutputDerivatives: not provided (maxOutputDerivativeOrder = 0)");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, "fmi3EvaluateDiscreteStates", MASK_UPDATE_DISCRETE)) return fmi3Error;
    return errorf(c, "fmi3EvaluateDiscreteStates: providesEvaluateDiscreteStates = false");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    /* Event Mode only, and Event Mode is never entered. */
    Instance *c = (Instance *)instance;
    (void)discreteStatesNeedUpdate; (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged; (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined; (void)nextEventTime;
    if (!allowed(c, "fmi3UpdateDiscreteStates", MASK_UPDATE_DISCRETE)) return fmi3Error;
    return errorf(c, "fmi3UpdateDiscreteStates: hasEventMode = false");
}

/* ------------------------------------------------------------------ for fmi3_refused.c */
fmi3Status fmi3cs_refuse(fmi3Instance instance, const char *fn, const char *why)
{
    Instance *c = (Instance *)instance;
    if (c == NULL) return fmi3Error;
    return errorf(c, "%s: %s", fn, why);
}

fmi3Status fmi3cs_no_such_type(fmi3Instance instance, const char *fn, const char *type, int set,
                               const fmi3ValueReference vr[], size_t nvr)
{
    Instance *c = (Instance *)instance;
    if (!allowed(c, fn, set ? MASK_SET : MASK_GET)) return fmi3Error;
    if (nvr == 0) return fmi3OK;
    lookup(c, fn, vr[0], type);     /* logs why: the variable's own type, or unknown */
    return fmi3Error;
}
