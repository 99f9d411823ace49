/* Sensor noise and the IMU low-pass (see sensors.h). */
#include <math.h>

#include "sensors.h"

#define TWO_PI 6.283185307179586476925286766559
#define U64 0xffffffffffffffffULL

static unsigned long long splitmix64(unsigned long long *x)
{
    unsigned long long z = (*x = (*x + 0x9e3779b97f4a7c15ULL) & U64);
    z = ((z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL) & U64;
    z = ((z ^ (z >> 27)) * 0x94d049bb133111ebULL) & U64;
    return z ^ (z >> 31);
}

static unsigned long long rotl(unsigned long long x, int k)
{
    return ((x << k) | (x >> (64 - k))) & U64;
}

void rng_seed(unsigned long long s[4], unsigned long long seed, unsigned long long stream)
{
    unsigned long long x = (seed ^ (stream * 0xd1b54a32d192ed03ULL)) & U64;
    int i;
    for (i = 0; i < 4; i++) s[i] = splitmix64(&x);
}

unsigned long long rng_next(unsigned long long s[4])
{
    const unsigned long long result = (rotl((s[1] * 5) & U64, 7) * 9) & U64;
    const unsigned long long t = (s[1] << 17) & U64;
    s[2] ^= s[0];
    s[3] ^= s[1];
    s[1] ^= s[2];
    s[0] ^= s[3];
    s[2] ^= t;
    s[3] = rotl(s[3], 45);
    return result;
}

double rng_normal(unsigned long long s[4])
{
    /* u1 in (0, 1] so that log(u1) is finite; u2 in [0, 1). 53-bit uniforms. */
    const double u1 = ((double)(rng_next(s) >> 11) + 1.0) * (1.0 / 9007199254740992.0);
    const double u2 = (double)(rng_next(s) >> 11) * (1.0 / 9007199254740992.0);
    return sqrt(-2.0 * log(u1)) * cos(TWO_PI * u2);
}

void lpf_design(double fc, double fs, double coef[5])
{
    const double k = tan(TWO_PI * 0.5 * fc / fs);
    const double norm = 1.0 / (1.0 + sqrt(2.0) * k + k * k);
    coef[0] = k * k * norm;
    coef[1] = 2.0 * coef[0];
    coef[2] = coef[0];
    coef[3] = 2.0 * (k * k - 1.0) * norm;
    coef[4] = (1.0 - sqrt(2.0) * k + k * k) * norm;
}

void lpf_reset(const double coef[5], double state[2], double x)
{
    state[0] = (1.0 - coef[0]) * x;
    state[1] = (coef[2] - coef[4]) * x;
}

double lpf_step(const double coef[5], double state[2], double x)
{
    const double y = coef[0] * x + state[0];
    state[0] = coef[1] * x - coef[3] * y + state[1];
    state[1] = coef[2] * x - coef[4] * y;
    return y;
}
