/* A vendor stand-in for the unit tests: an FMI 2.0 Co-Simulation FMU that wraps another FMU's
 * binary (loaded from its resources) and really works in other units.
 *
 * resources/unitshim.txt names the inner library (relative to resources/), the inner GUID, and
 * for each converted value reference its unit's SI factor and offset:
 *
 *     library inner/plant.so
 *     guid {....}
 *     <vr> <factor> <offset>
 *
 * The inner model works in SI. fmi2GetReal returns (SI - offset) / factor for those value
 * references, fmi2SetReal passes factor * value + offset on: the wrapper's modelDescription
 * declares the units, and its values are in them. Every other call is passed on unchanged.
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

typedef struct {
    void *lib;
    fmi2Component inner;
    fmi2CallbackFunctions cb;
    char name[64];
    size_t nvr;
    double *factor, *offset;
    unsigned char *converts;
    double *buf;
    size_t nbuf;
    fmi2FreeInstanceTYPE *freeInstance;
    fmi2SetDebugLoggingTYPE *setDebugLogging;
    fmi2SetupExperimentTYPE *setupExperiment;
    fmi2EnterInitializationModeTYPE *enterInit;
    fmi2ExitInitializationModeTYPE *exitInit;
    fmi2TerminateTYPE *terminate;
    fmi2ResetTYPE *reset;
    fmi2GetRealTYPE *getReal;
    fmi2GetIntegerTYPE *getInteger;
    fmi2GetBooleanTYPE *getBoolean;
    fmi2GetStringTYPE *getString;
    fmi2SetRealTYPE *setReal;
    fmi2SetIntegerTYPE *setInteger;
    fmi2SetBooleanTYPE *setBoolean;
    fmi2SetStringTYPE *setString;
    fmi2GetFMUstateTYPE *getState;
    fmi2SetFMUstateTYPE *setState;
    fmi2FreeFMUstateTYPE *freeState;
    fmi2SerializedFMUstateSizeTYPE *stateSize;
    fmi2SerializeFMUstateTYPE *serialize;
    fmi2DeSerializeFMUstateTYPE *deserialize;
    fmi2DoStepTYPE *doStep;
    fmi2CancelStepTYPE *cancelStep;
    fmi2GetStatusTYPE *getStatus;
    fmi2GetRealStatusTYPE *getRealStatus;
    fmi2GetIntegerStatusTYPE *getIntegerStatus;
    fmi2GetBooleanStatusTYPE *getBooleanStatus;
    fmi2GetStringStatusTYPE *getStringStatus;
} Shim;

static void say(const fmi2CallbackFunctions *cb, const char *name, const char *msg) {
    if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError", "%s", msg);
}

/* POSIX: a symbol's address goes through memcpy, not a cast, into a function pointer. */
static int sym(void *lib, const char *fname, void *dest, size_t size) {
    void *p = dlsym(lib, fname);
    if (!p) return 0;
    memcpy(dest, &p, size);
    return 1;
}
#define LOAD(field, fname) ok &= sym(m->lib, fname, &m->field, sizeof m->field)

/* file:///a/b%20c -> /a/b c */
static void uri_to_path(const char *uri, char *out, size_t n) {
    const char *p = uri;
    size_t k = 0;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (*p != '/') p = strchr(p, '/') ? strchr(p, '/') : p;
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    }
    while (*p && k + 1 < n) {
        if (p[0] == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            out[k++] = (char)strtol(hex, NULL, 16);
            p += 3;
        } else {
            out[k++] = *p++;
        }
    }
    out[k] = 0;
}

static int read_config(Shim *m, const char *dir, char *lib, size_t nlib, char *guid, size_t nguid) {
    char path[4096], line[512];
    if (snprintf(path, sizeof path, "%s/unitshim.txt", dir) >= (int)sizeof path) return 0;
    FILE *f = fopen(path, "r");
    if (!f) return 0;
    size_t cap = 0;
    lib[0] = guid[0] = 0;
    while (fgets(line, sizeof line, f)) {
        char word[400];
        unsigned vr;
        double fac, off;
        if (sscanf(line, "library %399s", word) == 1) {
            if (snprintf(lib, nlib, "%s/%s", dir, word) >= (int)nlib) lib[0] = 0;
        } else if (sscanf(line, "guid %399s", word) == 1) {
            snprintf(guid, nguid, "%s", word);
        } else if (sscanf(line, "%u %lf %lf", &vr, &fac, &off) == 3) {
            if (vr >= cap) {
                size_t ncap = 2 * (size_t)vr + 16;
                m->factor = realloc(m->factor, ncap * sizeof(double));
                m->offset = realloc(m->offset, ncap * sizeof(double));
                m->converts = realloc(m->converts, ncap);
                if (!m->factor || !m->offset || !m->converts) { fclose(f); return 0; }
                memset(m->converts + cap, 0, ncap - cap);
                cap = ncap;
            }
            m->factor[vr] = fac;
            m->offset[vr] = off;
            m->converts[vr] = 1;
            if (vr + 1 > m->nvr) m->nvr = vr + 1;
        }
    }
    fclose(f);
    return lib[0] && guid[0];
}

static void shim_free(Shim *m) {
    if (!m) return;
    free(m->factor);
    free(m->offset);
    free(m->converts);
    free(m->buf);
    free(m);
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String loc,
                              const fmi2CallbackFunctions *cb, fmi2Boolean vis, fmi2Boolean log) {
    char dir[4096], lib[4096], inner_guid[400], msg[4400];
    fmi2InstantiateTYPE *instantiate = NULL;
    int ok = 1;
    (void)guid;
    Shim *m = calloc(1, sizeof(Shim));
    if (!m) return NULL;
    m->cb = *cb;
    snprintf(m->name, sizeof m->name, "%s", name);
    uri_to_path(loc ? loc : "", dir, sizeof dir);
    if (!read_config(m, dir, lib, sizeof lib, inner_guid, sizeof inner_guid)) {
        snprintf(msg, sizeof msg, "unitshim: cannot read %s/unitshim.txt", dir);
        say(cb, name, msg);
        shim_free(m);
        return NULL;
    }
    m->lib = dlopen(lib, RTLD_NOW | RTLD_LOCAL);
    if (!m->lib) {
        snprintf(msg, sizeof msg, "unitshim: cannot load %s: %s", lib, dlerror());
        say(cb, name, msg);
        shim_free(m);
        return NULL;
    }
    ok &= sym(m->lib, "fmi2Instantiate", &instantiate, sizeof instantiate);
    LOAD(freeInstance, "fmi2FreeInstance");
    LOAD(setDebugLogging, "fmi2SetDebugLogging");
    LOAD(setupExperiment, "fmi2SetupExperiment");
    LOAD(enterInit, "fmi2EnterInitializationMode");
    LOAD(exitInit, "fmi2ExitInitializationMode");
    LOAD(terminate, "fmi2Terminate");
    LOAD(reset, "fmi2Reset");
    LOAD(getReal, "fmi2GetReal");
    LOAD(getInteger, "fmi2GetInteger");
    LOAD(getBoolean, "fmi2GetBoolean");
    LOAD(getString, "fmi2GetString");
    LOAD(setReal, "fmi2SetReal");
    LOAD(setInteger, "fmi2SetInteger");
    LOAD(setBoolean, "fmi2SetBoolean");
    LOAD(setString, "fmi2SetString");
    LOAD(getState, "fmi2GetFMUstate");
    LOAD(setState, "fmi2SetFMUstate");
    LOAD(freeState, "fmi2FreeFMUstate");
    LOAD(stateSize, "fmi2SerializedFMUstateSize");
    LOAD(serialize, "fmi2SerializeFMUstate");
    LOAD(deserialize, "fmi2DeSerializeFMUstate");
    LOAD(doStep, "fmi2DoStep");
    LOAD(cancelStep, "fmi2CancelStep");
    LOAD(getStatus, "fmi2GetStatus");
    LOAD(getRealStatus, "fmi2GetRealStatus");
    LOAD(getIntegerStatus, "fmi2GetIntegerStatus");
    LOAD(getBooleanStatus, "fmi2GetBooleanStatus");
    LOAD(getStringStatus, "fmi2GetStringStatus");
    if (!ok) {
        snprintf(msg, sizeof msg, "unitshim: %s lacks FMI 2.0 functions", lib);
        say(cb, name, msg);
        dlclose(m->lib);
        shim_free(m);
        return NULL;
    }
    m->inner = instantiate(name, type, inner_guid, loc, cb, vis, log);
    if (!m->inner) {
        dlclose(m->lib);
        shim_free(m);
        return NULL;
    }
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Shim *m = c;
    if (!m) return;
    m->freeInstance(m->inner);
    dlclose(m->lib);
    shim_free(m);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Shim *m = c;
    fmi2Status st = m->getReal(m->inner, vr, n, v);
    for (size_t i = 0; i < n; i++)
        if (vr[i] < m->nvr && m->converts[vr[i]]) v[i] = (v[i] - m->offset[vr[i]]) / m->factor[vr[i]];
    return st;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Shim *m = c;
    if (n > m->nbuf) {
        double *b = realloc(m->buf, n * sizeof(double));
        if (!b) return fmi2Error;
        m->buf = b;
        m->nbuf = n;
    }
    for (size_t i = 0; i < n; i++)
        m->buf[i] = (vr[i] < m->nvr && m->converts[vr[i]]) ? m->factor[vr[i]] * v[i] + m->offset[vr[i]] : v[i];
    return m->setReal(m->inner, vr, n, m->buf);
}

#define S ((Shim *)c)
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    return S->setDebugLogging(S->inner, on, n, cat);
}
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real stop) {
    return S->setupExperiment(S->inner, td, tol, t0, sd, stop);
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return S->enterInit(S->inner); }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return S->exitInit(S->inner); }
fmi2Status fmi2Terminate(fmi2Component c) { return S->terminate(S->inner); }
fmi2Status fmi2Reset(fmi2Component c) { return S->reset(S->inner); }
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    return S->getInteger(S->inner, vr, n, v);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[]) {
    return S->getBoolean(S->inner, vr, n, v);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[]) {
    return S->getString(S->inner, vr, n, v);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    return S->setInteger(S->inner, vr, n, v);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[]) {
    return S->setBoolean(S->inner, vr, n, v);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[]) {
    return S->setString(S->inner, vr, n, v);
}
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { return S->getState(S->inner, s); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { return S->setState(S->inner, s); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { return S->freeState(S->inner, s); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n) { return S->stateSize(S->inner, s, n); }
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n) {
    return S->serialize(S->inner, s, b, n);
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s) {
    return S->deserialize(S->inner, b, n, s);
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[], size_t nu,
                                        const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    (void)c; (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fmi2Error; /* the wrapper declares providesDirectionalDerivative="false" */
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer o[], const fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error; /* canInterpolateInputs is false */
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer o[], fmi2Real v[]) {
    (void)c; (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error; /* maxOutputDerivativeOrder is 0 */
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) { return S->doStep(S->inner, t, h, noSet); }
fmi2Status fmi2CancelStep(fmi2Component c) { return S->cancelStep(S->inner); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v) { return S->getStatus(S->inner, k, v); }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) { return S->getRealStatus(S->inner, k, v); }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v) { return S->getIntegerStatus(S->inner, k, v); }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) { return S->getBooleanStatus(S->inner, k, v); }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v) { return S->getStringStatus(S->inner, k, v); }
