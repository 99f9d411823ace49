/* The Model Exchange test models of the cosim tests, as plain C (no FMI type appears here).
 *
 * One binary holds every model; the instantiation token "{me-NAME}" selects it. Each model's
 * variables are indexed by value reference: Real ones in r[], Integer ones (value reference
 * INT_BASE + k) in i[k]; tests/cosim/me_fmus.py describes the same references. Value reference 0
 * is the time.
 *
 *   BouncingBall  h' = v, v' = g; state event z = h; at h <= 0, v < 0: v = -e v (stops below v_min)
 *   Dahlquist     x' = -k x; a step event (completedIntegratorStep) when x < x_reset: x = 1, resets++;
 *                 at a reset the state's nominal becomes x_nominal (nominalsOfContinuousStatesChanged)
 *   VanDerPol     x0' = x1, x1' = mu (1 - x0^2) x1 - x0
 *   Stair         no state; a time event every `period` s increments counter; terminates at stop_count;
 *                 with check_time (default 1) a setTime beyond the announced nextEventTime is refused
 *   Feedthrough   x' = u - x, y = k u + x (y depends on u directly); state event z = x - level: crossings++
 *   Trolley       a crane trolley (a vendor's ME-only stand-in): p' = v, v' = a[1] = (v_cmd - v) / tau,
 *                 a[2] = a[3] = 0; the acceleration a feeds through from the commanded velocity
 *   Sampled       x' = u + ud + ni + w1 + 2 w2 + 3 w3 - x: u and w continuous inputs (w an array of 3 in
 *                 FMI 3.0, scalars w[1..3] in FMI 2.0), ud a discrete Real input and ni a discrete Integer
 *                 input (both settable in Event Mode only), entries counts fmi*EnterEventMode calls;
 *                 getDerivatives returns Discard once, the first time it sees x > x_discard
 *                 (discards counts it)
 */
#ifndef ME_MODELS_H
#define ME_MODELS_H

#include <float.h>
#include <math.h>
#include <string.h>

enum { BOUNCING_BALL, DAHLQUIST, VAN_DER_POL, STAIR, FEEDTHROUGH, TROLLEY, SAMPLED, N_MODELS };

#define NR 10
#define NI 4
#define INT_BASE 100 /* Integer value references are INT_BASE + index into i[] (FMI 3.0 wants them unique) */
#define MAX_X 2
#define MAX_Z 1

typedef struct {
    int kind;
    double time;
    double r[NR];
    int i[NI];
    /* the continuous states and their derivatives, by value reference */
    int nx, nz;
    int x_vr[MAX_X], dx_vr[MAX_X];
    int z_vr; /* where the event indicator is also readable (FMI 3.0 names it by value reference) */
    /* what the last event update said */
    int next_event_defined;
    double next_event_time;
    int values_changed;
    int nominals_changed;
    int terminate;
    double nominal[MAX_X];
    int discarded; /* Sampled: the one Discard has been returned */
} Model;

static const char *const MODEL_TOKENS[N_MODELS] = {
    "{me-BouncingBall}", "{me-Dahlquist}", "{me-VanDerPol}", "{me-Stair}", "{me-Feedthrough}", "{me-Trolley}",
    "{me-Sampled}",
};

/* value references */
enum { BB_H = 1, BB_DER_H, BB_V, BB_DER_V, BB_G, BB_E, BB_V_MIN, BB_Z }; /* i: 1 bounces */
enum { DQ_X = 1, DQ_DER_X, DQ_K, DQ_X_RESET, DQ_X_NOMINAL };            /* i: 1 resets */
enum { VDP_X0 = 1, VDP_DER_X0, VDP_X1, VDP_DER_X1, VDP_MU };
enum { ST_PERIOD = 1 };                            /* i: 1 counter, 2 stop_count, 3 check_time */
enum { FT_U = 1, FT_Y, FT_X, FT_DER_X, FT_K, FT_LEVEL, FT_Z };          /* i: 1 crossings, 2 side */
enum { TR_V_CMD = 1, TR_P, TR_DER_P, TR_V, TR_DER_V, TR_A1, TR_A2, TR_A3, TR_TAU };
/* w occupies SA_W .. SA_W + 2; i: 1 ni, 2 entries */
enum { SA_U = 1, SA_UD, SA_X, SA_DER_X, SA_W, SA_DISCARDS = SA_W + 3, SA_X_DISCARD };

static int model_kind(const char *token) {
    for (int k = 0; k < N_MODELS; k++)
        if (token && strcmp(token, MODEL_TOKENS[k]) == 0) return k;
    return -1;
}

static void model_start(Model *m, int kind) {
    memset(m, 0, sizeof *m);
    m->kind = kind;
    for (int k = 0; k < MAX_X; k++) m->nominal[k] = 1.0;
    switch (kind) {
    case BOUNCING_BALL:
        m->r[BB_H] = 1.0; m->r[BB_V] = 0.0; m->r[BB_G] = -9.81; m->r[BB_E] = 0.7; m->r[BB_V_MIN] = 0.1;
        m->nx = 2; m->nz = 1; m->z_vr = BB_Z;
        m->x_vr[0] = BB_H; m->dx_vr[0] = BB_DER_H; m->x_vr[1] = BB_V; m->dx_vr[1] = BB_DER_V;
        break;
    case DAHLQUIST:
        m->r[DQ_X] = 1.0; m->r[DQ_K] = 1.0; m->r[DQ_X_RESET] = 0.0; m->r[DQ_X_NOMINAL] = 1.0;
        m->nx = 1; m->x_vr[0] = DQ_X; m->dx_vr[0] = DQ_DER_X;
        break;
    case VAN_DER_POL:
        m->r[VDP_X0] = 2.0; m->r[VDP_X1] = 0.0; m->r[VDP_MU] = 1.0;
        m->nx = 2;
        m->x_vr[0] = VDP_X0; m->dx_vr[0] = VDP_DER_X0; m->x_vr[1] = VDP_X1; m->dx_vr[1] = VDP_DER_X1;
        break;
    case STAIR:
        m->r[ST_PERIOD] = 1.0; m->i[1] = 1; m->i[2] = 10; m->i[3] = 1;
        break;
    case FEEDTHROUGH:
        m->r[FT_K] = 2.0; m->r[FT_LEVEL] = 0.5;
        m->nx = 1; m->nz = 1; m->z_vr = FT_Z; m->x_vr[0] = FT_X; m->dx_vr[0] = FT_DER_X;
        break;
    case TROLLEY:
        m->r[TR_TAU] = 0.5;
        m->nx = 2; m->x_vr[0] = TR_P; m->dx_vr[0] = TR_DER_P; m->x_vr[1] = TR_V; m->dx_vr[1] = TR_DER_V;
        break;
    case SAMPLED:
        m->r[SA_X_DISCARD] = 1e300;
        m->nx = 1; m->x_vr[0] = SA_X; m->dx_vr[0] = SA_DER_X;
        break;
    default:
        break;
    }
}

/* derivatives and algebraic outputs from time, states and inputs */
static void model_compute(Model *m) {
    double *r = m->r;
    r[0] = m->time;
    switch (m->kind) {
    case BOUNCING_BALL: r[BB_DER_H] = r[BB_V]; r[BB_DER_V] = r[BB_G]; break;
    case DAHLQUIST: r[DQ_DER_X] = -r[DQ_K] * r[DQ_X]; break;
    case VAN_DER_POL:
        r[VDP_DER_X0] = r[VDP_X1];
        r[VDP_DER_X1] = r[VDP_MU] * (1.0 - r[VDP_X0] * r[VDP_X0]) * r[VDP_X1] - r[VDP_X0];
        break;
    case FEEDTHROUGH: r[FT_DER_X] = r[FT_U] - r[FT_X]; r[FT_Y] = r[FT_K] * r[FT_U] + r[FT_X]; break;
    case TROLLEY:
        r[TR_DER_P] = r[TR_V];
        r[TR_A1] = r[TR_DER_V] = (r[TR_V_CMD] - r[TR_V]) / r[TR_TAU];
        r[TR_A2] = r[TR_A3] = 0.0;
        break;
    case SAMPLED:
        r[SA_DER_X] = r[SA_U] + r[SA_UD] + m->i[1] + r[SA_W] + 2.0 * r[SA_W + 1] + 3.0 * r[SA_W + 2] - r[SA_X];
        break;
    default: break;
    }
}

static void model_event_indicators(Model *m, double z[]) {
    const double *r = m->r;
    if (m->kind == BOUNCING_BALL) {
        /* resting on the ground, or just bounced (h slightly above 0, v > 0): no crossing */
        z[0] = (r[BB_H] <= 0.0 && r[BB_V] >= 0.0) ? DBL_MIN : r[BB_H];
    } else if (m->kind == FEEDTHROUGH) {
        z[0] = r[FT_X] - r[FT_LEVEL];
    }
    if (m->nz) m->r[m->z_vr] = z[0];
}

/* after initialization (first = 1) and at every event: update discrete states, once */
static void model_event_update(Model *m, int first) {
    double *r = m->r;
    m->values_changed = 0;
    m->nominals_changed = 0;
    m->terminate = 0;
    switch (m->kind) {
    case BOUNCING_BALL:
        m->next_event_defined = 0;
        if (r[BB_H] <= 0.0 && r[BB_V] < 0.0) {
            r[BB_H] = DBL_MIN;
            r[BB_V] = -r[BB_E] * r[BB_V];
            if (r[BB_V] < r[BB_V_MIN]) { r[BB_V] = 0.0; r[BB_G] = 0.0; r[BB_H] = 0.0; }
            m->i[1]++;
            m->values_changed = 1;
        }
        break;
    case DAHLQUIST:
        m->next_event_defined = 0;
        if (r[DQ_X] < r[DQ_X_RESET]) {
            r[DQ_X] = 1.0; m->i[1]++; m->values_changed = 1;
            if (r[DQ_X_NOMINAL] != m->nominal[0]) { m->nominal[0] = r[DQ_X_NOMINAL]; m->nominals_changed = 1; }
        }
        break;
    case STAIR:
        if (first) {
            m->next_event_time = r[ST_PERIOD];
        } else if (m->time >= m->next_event_time - 1e-12 * fmax(1.0, fabs(m->next_event_time))) {
            m->i[1]++;
            m->next_event_time = (m->i[1]) * r[ST_PERIOD];
        }
        m->next_event_defined = 1;
        m->terminate = m->i[1] >= m->i[2];
        break;
    case FEEDTHROUGH: {
        /* i[2] holds the side of the level x was on at the last event: a change is a crossing */
        int side = r[FT_X] >= r[FT_LEVEL] ? 1 : -1;
        if (!first && side != m->i[2]) m->i[1]++;
        m->i[2] = side;
        m->next_event_defined = 0;
        break;
    }
    default:
        m->next_event_defined = 0;
        break;
    }
    model_compute(m);
}

/* completedIntegratorStep: does the model ask for an event now (a step event)? */
static int model_step_event(const Model *m) {
    return m->kind == DAHLQUIST && m->r[DQ_X] < m->r[DQ_X_RESET];
}

/* Sampled: should getDerivatives return Discard now (once, the first time x > x_discard)? */
static int model_discard(Model *m) {
    if (m->kind != SAMPLED || m->discarded || !(m->r[SA_X] > m->r[SA_X_DISCARD])) return 0;
    m->discarded = 1;
    m->r[SA_DISCARDS] += 1.0;
    return 1;
}

/* Stair: is t beyond the nextEventTime the model announced (and does it check that)? */
static int model_beyond_next_event(const Model *m, double t) {
    return m->kind == STAIR && m->i[3] && m->next_event_defined && t > m->next_event_time;
}

/* fmi*EnterEventMode was called */
static void model_entered_event_mode(Model *m) {
    if (m->kind == SAMPLED) m->i[2]++;
}

/* elements of the Real variable vr (FMI 3.0 arrays; FMI 2.0 addresses each element by its own reference) */
static inline int model_real_size(const Model *m, unsigned vr) { return m->kind == SAMPLED && vr == SA_W ? 3 : 1; }

/* may value reference vr be set now? The rules follow causality and variability (FMI 2.0 table 3.2.3,
 * FMI 3.0 section 3.2): continuous inputs in any phase, discrete inputs and tunable parameters in
 * Event Mode at the latest (never in Continuous-Time Mode), fixed parameters and start values
 * before initialization ends. phase: 0 instantiated, 1 initialization, 2 event, 3 continuous */
static int model_settable_real(const Model *m, unsigned vr, int phase) {
    switch (m->kind) {
    case BOUNCING_BALL:
        if (vr == BB_H || vr == BB_V) return phase <= 1;
        if (vr == BB_G || vr == BB_V_MIN) return phase <= 1;
        if (vr == BB_E) return phase <= 2;
        return 0;
    case DAHLQUIST: return (vr == DQ_X || vr == DQ_K || vr == DQ_X_RESET || vr == DQ_X_NOMINAL) && phase <= 1;
    case VAN_DER_POL: return (vr == VDP_X0 || vr == VDP_X1 || vr == VDP_MU) && phase <= 1;
    case STAIR: return vr == ST_PERIOD && phase <= 1;
    case FEEDTHROUGH:
        if (vr == FT_U) return 1;                      /* a continuous input: any phase */
        if (vr == FT_K) return phase <= 2;             /* tunable: not in continuous-time mode */
        return vr == FT_LEVEL && phase <= 1;
    case TROLLEY:
        if (vr == TR_V_CMD) return 1;
        return (vr == TR_P || vr == TR_V || vr == TR_TAU) && phase <= 1;
    case SAMPLED:
        if (vr == SA_U || (vr >= SA_W && vr < SA_W + 3)) return 1; /* continuous inputs */
        if (vr == SA_UD) return phase <= 2;                        /* a discrete input: Event Mode */
        return (vr == SA_X || vr == SA_X_DISCARD) && phase <= 1;
    default: return 0;
    }
}

static int model_settable_int(const Model *m, unsigned vr, int phase) {
    if (m->kind == STAIR) return (vr == INT_BASE + 2 || vr == INT_BASE + 3) && phase <= 1;
    if (m->kind == SAMPLED) return vr == INT_BASE + 1 && phase <= 2; /* a discrete input: Event Mode */
    return 0;
}

static int model_n_real(void) { return NR; }
/* index into i[] of an Integer value reference, or -1 */
static int model_int_index(unsigned vr) { return vr >= INT_BASE && vr < INT_BASE + NI ? (int)(vr - INT_BASE) : -1; }

#endif
