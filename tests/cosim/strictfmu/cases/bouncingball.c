/* A bouncing ball: h' = v, v' = -g; at the state event h <= 0 with v < 0 it bounces, v = -e v
 * (and rests on the floor once the rebound is slower than v_min). Events are handled inside
 * doStep (the FMU is instantiated without event mode). */
#include "strict.h"

int model_init(Model *m) {
    if (F64(e) < 0.0 || F64(e) > 1.0) {
        say(m, 3, "e = %g: the coefficient of restitution must be in [0, 1]", F64(e));
        return 3;
    }
    return 0;
}
int model_substep(Model *m, double hs) {
    if (BOOLV(resting)) return 0;
    F64(h) += hs * F64(v);
    F64(v) += hs * (-F64(g));
    return 0;
}
int model_event(Model *m, bool *terminate) {
    *terminate = false;
    if (F64(h) <= 0.0 && F64(v) < 0.0) {
        F64(h) = 0.0;
        F64(v) = -F64(e) * F64(v);
        if (F64(v) < F64(v_min)) {
            F64(v) = 0.0;
            BOOLV(resting) = true;
        }
        I32(bounces) += 1;
        if (BOOLV(violate_event_mode)) m->flag_event = true;
    }
    return 0;
}
void model_outputs(Model *m) { (void)m; }
