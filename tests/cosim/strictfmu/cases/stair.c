/* A stair: the counter starts at 1, steps up by one at every whole second (time events at
 * n * SOLVER_STEP = 1 s, 2 s...) and asks to terminate when it reaches 10 (at 9 s). */
#include "strict.h"

int model_init(Model *m) { (void)m; return 0; }
int model_substep(Model *m, double hs) { (void)m; (void)hs; return 0; }
int model_event(Model *m, bool *terminate) {
    const long per_second = lround(1.0 / SOLVER_STEP);
    if (m->n % per_second == 0) I32(counter) += 1;
    if (I32(counter) > 10) {
        say(m, 3, "counter cannot go past 10 (t = %.16g)", m->time);
        return 3;
    }
    *terminate = I32(counter) >= 10;
    return 0;
}
void model_outputs(Model *m) { (void)m; }
