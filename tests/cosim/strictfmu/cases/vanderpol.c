/* The Van der Pol oscillator x0' = x1, x1' = mu (1 - x0^2) x1 - x0, explicit Euler at the fixed solver step. */
#include "strict.h"

int model_init(Model *m) { (void)m; return 0; }
int model_substep(Model *m, double hs) {
    const double x0 = F64(x0), x1 = F64(x1);
    F64(x0) = x0 + hs * x1;
    F64(x1) = x1 + hs * (F64(mu) * (1.0 - x0 * x0) * x1 - x0);
    return 0;
}
int model_event(Model *m, bool *terminate) { (void)m; *terminate = false; return 0; }
void model_outputs(Model *m) { (void)m; }
