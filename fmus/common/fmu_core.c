/* The version-neutral layer under fmi2_cs.c and fmi3_cs.c (see fmu_core.h): no FMI types. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmu_core.h"

void model_log(const ModelLogger *logger, ModelStatus status, const char *category,
               const char *fmt, ...)
{
    char buf[1024];
    va_list ap;
    if (logger == NULL || logger->log == NULL) return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    logger->log(logger->ctx, status, category, buf);
}

/* ------------------------------------------------------------------ communication time */
void core_clock_start(CoreClock *clock, double t0)
{
    clock->time = clock->t_base = t0;
    clock->n_steps = 0;
    clock->h_step = 0.0;
}

double core_clock_tolerance(const CoreClock *clock)
{
    return 1e-9 * (1.0 > fabs(clock->time) ? 1.0 : fabs(clock->time));
}

void core_clock_advance(CoreClock *clock, double t, double h)
{
    if (h != clock->h_step) {   /* new step size: restart the count here */
        clock->t_base = t;
        clock->h_step = h;
        clock->n_steps = 0;
    }
    clock->n_steps++;
    clock->time = clock->t_base + (double)clock->n_steps * clock->h_step;
}

/* ------------------------------------------------------------------ variable access */
void *core_value(ModelData *m, const VariableInfo *v)
{
    return (char *)m + v->offset;
}

int core_check_real(const ModelLogger *logger, const char *fn, const VariableInfo *v, double x)
{
    if (!isfinite(x)) {
        model_log(logger, MODEL_ERROR, "logStatusError", "%s: %s = %g is not a finite number", fn,
                  v->name, x);
        return 0;
    }
    if (v->causality != CAUS_PARAMETER) return 1;
    if (v->positive && !(x > 0.0)) {
        model_log(logger, MODEL_ERROR, "logStatusError", "%s: %s = %.17g must be greater than 0",
                  fn, v->name, x);
        return 0;
    }
    if (x < v->min || x > v->max) {
        model_log(logger, MODEL_ERROR, "logStatusError", "%s: %s = %.17g is outside [%g, %g]", fn,
                  v->name, x, v->min, v->max);
        return 0;
    }
    return 1;
}

int core_check_int(const ModelLogger *logger, const char *fn, const VariableInfo *v, long x)
{
    if (x >= v->min && x <= v->max) return 1;
    model_log(logger, MODEL_ERROR, "logStatusError", "%s: %s = %ld is outside [%g, %g]", fn,
              v->name, x, v->min, v->max);
    return 0;
}

ModelStatus core_check_all(ModelData *m, const ModelLogger *logger, const char *fn)
{
    int i, bad = 0;
    for (i = 0; i < MODEL_N_VARIABLES; i++) {
        const VariableInfo *v = &MODEL_VARIABLES[i];
        if (v->causality != CAUS_PARAMETER) continue;
        if (v->type == VAR_REAL)
            bad |= !core_check_real(logger, fn, v, *(double *)core_value(m, v));
        else if (v->type == VAR_INTEGER)
            bad |= !core_check_int(logger, fn, v, *(int *)core_value(m, v));
    }
    if (bad) return MODEL_ERROR;
    return model_check(m, logger);
}

int core_retune(ModelData *m, const ModelLogger *logger, const char *fn, const VariableInfo *v,
                const void *old, size_t size, int initialized, double time, int *dirty)
{
    if (!initialized || v->causality != CAUS_PARAMETER) {
        *dirty = 1;
        return 1;
    }
    if (core_check_all(m, logger, fn) == MODEL_ERROR) {
        memcpy(core_value(m, v), old, size);
        return 0;
    }
    model_log(logger, MODEL_OK, "logEvents", "%s: tunable parameter %s changed at t = %.16g", fn,
              v->name, time);
    return 1;
}

void core_refresh(ModelData *m, int *dirty, int before_init, int in_step)
{
#ifdef MODEL_FEEDTHROUGH
    int refreshes = before_init || in_step;
#else
    int refreshes = before_init;
    (void)in_step;
#endif
    if (*dirty && refreshes) {
        model_outputs(m);
        *dirty = 0;
    }
}

void core_reset_data(ModelData *m)
{
    memset(m, 0, sizeof *m);
    model_variables_defaults(m);
}

int core_token_is_ours(const char *token, size_t size)
{
    return strncmp(token, MODEL_TOKEN, size) == 0;
}
