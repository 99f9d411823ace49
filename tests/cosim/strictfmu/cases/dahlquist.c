/* Dahlquist's test equation x' = -k x, explicit Euler at the fixed solver step. */
#include "strict.h"

int model_init(Model *m) { (void)m; return 0; }
int model_substep(Model *m, double hs) {
    F64(x) += hs * (-F64(k) * F64(x));
    return 0;
}
int model_event(Model *m, bool *terminate) { (void)m; *terminate = false; return 0; }
void model_outputs(Model *m) { (void)m; }
