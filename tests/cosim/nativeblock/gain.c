/* A native block for the cosim tests (cosim/README.md, "Native blocks"): inputs x[1], x[2], c;
 * outputs u[1] = -g x[1] + c t, u[2] = -g x[2] - c.  It returns 7 once t >= fail_at and writes
 * NaN into u[2] once t >= nan_at. */
#include <math.h>

typedef struct {
    double g, fail_at, nan_at;
    long calls;
} gain_ctx;

int gain_step(void *ctx, double t, const double *in, double *out)
{
    gain_ctx *p = ctx;
    p->calls++;
    if (t >= p->fail_at) return 7;
    out[0] = -p->g * in[0] + in[2] * t;
    out[1] = t >= p->nan_at ? NAN : -p->g * in[1] - in[2];
    return 0;
}
