/* The version-neutral layer under the FMI 2.0 and FMI 3.0 Co-Simulation APIs (no FMI types).
 *
 * fmu_core.c owns what both versions do alike: values through the generated variable table,
 * the range checks of parameters and inputs, the re-check after a tunable change, the refresh
 * of outputs, communication time (t = t_base + n * h, never accumulated), the check that a saved
 * state belongs to this binary, and model_log. fmi2_cs.c and fmi3_cs.c keep only what their
 * version defines: its types and statuses, its call order and states, its messages and its
 * memory and logging callbacks. The core logs through the instance's ModelLogger (category
 * logStatusError for a refused value), which each API file maps to its own status codes. */
#ifndef FMU_CORE_H
#define FMU_CORE_H

#include <stddef.h>

#include "fmu_model.h"

/* Communication time of an instance: time = t_base + n_steps * h_step. */
typedef struct {
    double time;        /* current communication point */
    double t_base;
    double h_step;
    unsigned long n_steps;
} CoreClock;

/* Start the count at t0 (the experiment's start time; 0 after a reset). */
void core_clock_start(CoreClock *clock, double t0);

/* How far a requested communication point may lie from clock->time: 1e-9 * max(1, |time|). */
double core_clock_tolerance(const CoreClock *clock);

/* After a successful step from t of size h: a new step size restarts the count at t. */
void core_clock_advance(CoreClock *clock, double t, double h);

/* The address of variable v's value in the model's data. */
void *core_value(ModelData *m, const VariableInfo *v);

/* A real value for v: finite, and for a parameter positive when declared so and inside its
 * range. Logs why not (naming fn and the variable) and returns 0. */
int core_check_real(const ModelLogger *logger, const char *fn, const VariableInfo *v, double x);

/* An integer value for v inside its declared range; logs why not and returns 0. */
int core_check_int(const ModelLogger *logger, const char *fn, const VariableInfo *v, long x);

/* Every parameter against its declared range (each problem logged), then model_check. */
ModelStatus core_check_all(ModelData *m, const ModelLogger *logger, const char *fn);

/* After v was set (its previous value at old, size bytes): before initialization, or for a
 * variable that is not a parameter, the outputs are marked dirty; a tunable parameter of an
 * initialized instance is re-checked (core_check_all), restored on failure (returns 0) and the
 * change logged (logEvents) otherwise. */
int core_retune(ModelData *m, const ModelLogger *logger, const char *fn, const VariableInfo *v,
                const void *old, size_t size, int initialized, double time, int *dirty);

/* Refresh the outputs when they are dirty: before initialization always, in step mode only for
 * a model with direct feedthrough (MODEL_FEEDTHROUGH). */
void core_refresh(ModelData *m, int *dirty, int before_init, int in_step);

/* The model's data back to its defaults (instantiation, reset). */
void core_reset_data(ModelData *m);

/* Does a saved state's token name this binary (MODEL_TOKEN)? */
int core_token_is_ours(const char *token, size_t size);

#endif /* FMU_CORE_H */
