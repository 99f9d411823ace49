/* The tiny test model of tiny.c as an FMI 3.0 Co-Simulation FMU (same variables and behaviour).
 *
 * Written against the FMI 3.0 calling convention with plain C types so that the functions the
 * tests never call can be link-time stubs (fmpy resolves every fmi3* symbol on load).
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

enum { VR_K, VR_NAN_AT, VR_FAIL_AT, VR_U1, VR_U2, VR_V, VR_X1, VR_X2, VR_Y, VR_X0, NVR };
enum { OK = 0, ERROR = 3 };

typedef void (*LogFn)(void *env, int status, const char *category, const char *message);

typedef struct {
    double r[NVR];
    double time;
    LogFn log;
    void *env;
} Tiny;

static void say(Tiny *m, int st, const char *msg) {
    if (m->log) m->log(m->env, st, "logAll", msg);
}

const char *fmi3GetVersion(void) { return "3.0"; }

void *fmi3InstantiateCoSimulation(const char *name, const char *token, const char *res, bool vis, bool log,
                                  bool eventMode, bool early, const uint32_t req[], size_t nreq, void *env,
                                  LogFn logger, void *update) {
    (void)name; (void)token; (void)res; (void)vis; (void)log; (void)eventMode; (void)early;
    (void)req; (void)nreq; (void)update;
    Tiny *m = calloc(1, sizeof(Tiny));
    if (!m) return NULL;
    m->log = logger;
    m->env = env;
    m->r[VR_K] = 1.0;
    m->r[VR_NAN_AT] = 1e300;
    m->r[VR_FAIL_AT] = 1e300;
    return m;
}
void fmi3FreeInstance(void *c) { free(c); }
int fmi3EnterInitializationMode(void *c, bool td, double tol, double t0, bool sd, double stop) {
    (void)td; (void)tol; (void)sd; (void)stop;
    ((Tiny *)c)->time = t0;
    return OK;
}
int fmi3ExitInitializationMode(void *c) {
    Tiny *m = c;
    m->r[VR_X1] = m->r[VR_X0];
    m->r[VR_X2] = m->r[VR_X0];
    return OK;
}
int fmi3EnterStepMode(void *c) {
    /* legal only from Event Mode, which this FMU (instantiated without event mode) never enters */
    say(c, ERROR, "fmi3EnterStepMode: Illegal call sequence (not in Event Mode)");
    return ERROR;
}
int fmi3Terminate(void *c) { (void)c; return OK; }
int fmi3Reset(void *c) { (void)c; return OK; }
int fmi3GetFloat64(void *c, const uint32_t vr[], size_t n, double v[], size_t nv) {
    Tiny *m = c;
    if (nv != n) return ERROR;
    m->r[VR_Y] = 2.0 * m->r[VR_V];
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR) return ERROR;
        v[i] = m->r[vr[i]];
    }
    return OK;
}
int fmi3SetFloat64(void *c, const uint32_t vr[], size_t n, const double v[], size_t nv) {
    Tiny *m = c;
    if (nv != n) return ERROR;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] >= NVR) return ERROR;
        m->r[vr[i]] = v[i];
    }
    return OK;
}
int fmi3DoStep(void *c, double t, double h, bool noSet, bool *eventNeeded, bool *terminate, bool *early,
               double *last) {
    Tiny *m = c;
    char msg[160];
    (void)noSet;
    *eventNeeded = false;
    *terminate = false;
    *early = false;
    if (fabs(t - m->time) > 1e-12) {
        snprintf(msg, sizeof msg, "expected communication point %.16g but was %.16g", m->time, t);
        say(m, ERROR, msg);
        return ERROR;
    }
    if (t >= m->r[VR_FAIL_AT]) {
        snprintf(msg, sizeof msg, "failing on purpose at t=%.16g", t);
        say(m, ERROR, msg);
        return ERROR;
    }
    m->r[VR_X1] += m->r[VR_K] * m->r[VR_U1] * h;
    m->r[VR_X2] += m->r[VR_K] * m->r[VR_U2] * h;
    m->time = t + h;
    *last = m->time;
    if (m->time >= m->r[VR_NAN_AT]) m->r[VR_X1] = NAN;
    return OK;
}

/* Everything else fmpy resolves but these tests never call. */
#define STUB(f) int f(void) { return ERROR; }
STUB(fmi3ActivateModelPartition) STUB(fmi3CompletedIntegratorStep) STUB(fmi3DeserializeFMUState)
STUB(fmi3EnterConfigurationMode) STUB(fmi3EnterContinuousTimeMode) STUB(fmi3EnterEventMode)
STUB(fmi3EvaluateDiscreteStates) STUB(fmi3ExitConfigurationMode) STUB(fmi3FreeFMUState)
STUB(fmi3GetAdjointDerivative) STUB(fmi3GetBinary) STUB(fmi3GetBoolean) STUB(fmi3GetClock)
STUB(fmi3GetContinuousStateDerivatives) STUB(fmi3GetContinuousStates) STUB(fmi3GetDirectionalDerivative)
STUB(fmi3GetEventIndicators) STUB(fmi3GetFMUState) STUB(fmi3GetFloat32) STUB(fmi3GetInt16)
STUB(fmi3GetInt32) STUB(fmi3GetInt64) STUB(fmi3GetInt8) STUB(fmi3GetIntervalDecimal)
STUB(fmi3GetIntervalFraction) STUB(fmi3GetNominalsOfContinuousStates) STUB(fmi3GetNumberOfContinuousStates)
STUB(fmi3GetNumberOfEventIndicators) STUB(fmi3GetNumberOfVariableDependencies) STUB(fmi3GetOutputDerivatives)
STUB(fmi3GetShiftDecimal) STUB(fmi3GetShiftFraction) STUB(fmi3GetString) STUB(fmi3GetUInt16)
STUB(fmi3GetUInt32) STUB(fmi3GetUInt64) STUB(fmi3GetUInt8) STUB(fmi3GetVariableDependencies)
STUB(fmi3InstantiateModelExchange) STUB(fmi3InstantiateScheduledExecution) STUB(fmi3SerializeFMUState)
STUB(fmi3SerializedFMUStateSize) STUB(fmi3SetBinary) STUB(fmi3SetBoolean) STUB(fmi3SetClock)
STUB(fmi3SetContinuousStates) STUB(fmi3SetDebugLogging) STUB(fmi3SetFMUState) STUB(fmi3SetFloat32)
STUB(fmi3SetInt16) STUB(fmi3SetInt32) STUB(fmi3SetInt64) STUB(fmi3SetInt8) STUB(fmi3SetIntervalDecimal)
STUB(fmi3SetIntervalFraction) STUB(fmi3SetShiftDecimal) STUB(fmi3SetShiftFraction) STUB(fmi3SetString)
STUB(fmi3SetTime) STUB(fmi3SetUInt16) STUB(fmi3SetUInt32) STUB(fmi3SetUInt64) STUB(fmi3SetUInt8)
STUB(fmi3UpdateDiscreteStates)
