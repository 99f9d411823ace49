/* The interface every model implements for the shared FMI layer (physics side: no FMI types).
 *
 * The model's header defines ModelData (generated from its contract). The shared layer owns
 * time, the call order, logging and FMU state; the model owns its equations. */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include "model_variables.h"

typedef enum { MODEL_OK = 0, MODEL_WARNING = 1, MODEL_ERROR = 3 } ModelStatus;

typedef struct {
    void (*log)(void *ctx, ModelStatus status, const char *category, const char *message);
    void *ctx;
} ModelLogger;

/* printf-style logging through a ModelLogger (implemented by the shared layer). */
void model_log(const ModelLogger *logger, ModelStatus status, const char *category,
               const char *fmt, ...)
#ifdef __GNUC__
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* Model-specific validation of parameters (beyond the table's ranges); log each problem,
 * naming the variable. Called when leaving initialization mode and after a tunable change. */
ModelStatus model_check(const ModelData *m, const ModelLogger *logger);

/* Leave initialization mode: set the initial state from the start parameters and compute
 * the outputs. */
ModelStatus model_initialize(ModelData *m, const ModelLogger *logger);

/* Refresh the outputs from the current state and parameters (initialization mode; for a model
 * with direct feedthrough, MODEL_FEEDTHROUGH, also in step mode after an input changed: then
 * from the state as the last step left it and the inputs as they are now). */
void model_outputs(ModelData *m);

/* Advance one communication step from time t to t + h (inputs held constant), then compute
 * the outputs at t + h. */
ModelStatus model_step(ModelData *m, double t, double h, const ModelLogger *logger);

#endif /* FMU_MODEL_H */
