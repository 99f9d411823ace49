/* The strict test FMU: the variable store and the fixed-step loop of doStep, for both FMI versions. */
#include <stdarg.h>
#include "strict.h"

void say(Model *m, int status, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (m->log) m->log(m, status, buf);
}

const VarInfo *find_var(unsigned vr) {
    for (int i = 0; i < NVARS; i++)
        if (VARS[i].vr == vr) return &VARS[i];
    return NULL;
}

void store_start_values(Model *m) {
    memset(m->v, 0, sizeof m->v);
    memset(m->str, 0, sizeof m->str);
    memset(m->bin_len, 0, sizeof m->bin_len);
    SET_START_VALUES(m);
}

void refresh_outputs(Model *m) {
    m->v[TIME_SLOT].f64 = m->time;
    model_outputs(m);
}

int store_step(Model *m, double t, double h, bool *terminate, const char *fname) {
    if (fabs(t - m->next_cp) > 1e-12 * fmax(1.0, fabs(t))) {
        say(m, 3, "%s: expected communication point %.16g but was %.16g", fname, m->next_cp, t);
        return 3;
    }
    if (!(h > 0.0)) {
        say(m, 3, "%s: communication step size must be > 0 but was %.16g", fname, h);
        return 3;
    }
    const double target = t + h;
    if (m->stop_defined && target > m->stop_time + 1e-12 * fmax(1.0, fabs(target))) {
        say(m, 3, "%s: step to %.16g passes the stop time %.16g", fname, target, m->stop_time);
        return 3;
    }
    *terminate = false;
    while (m->t0 + (double)(m->n + 1) * SOLVER_STEP <= target + 1e-9 * SOLVER_STEP) {
        int st = model_substep(m, SOLVER_STEP);
        if (st > 1) return st;
        m->n += 1;
        m->time = m->t0 + (double)m->n * SOLVER_STEP;
        st = model_event(m, terminate);
        if (st > 1) return st;
        if (*terminate) break;
    }
    m->next_cp = target;
    return 0;
}
