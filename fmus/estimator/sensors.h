/* Sensor realism and signal conditioning for the estimator (physics side, no FMI types):
 * a small deterministic PRNG (splitmix64-seeded xoshiro256**, Box-Muller normals) whose state
 * is four integers held in the model's struct, so saving and restoring the FMU state replays
 * the same noise; and the 2nd-order Butterworth low-pass of the load IMU. */
#ifndef ESTIMATOR_SENSORS_H
#define ESTIMATOR_SENSORS_H

/* Seed a xoshiro256** state from (seed, stream): the four words are splitmix64 outputs. */
void rng_seed(unsigned long long s[4], unsigned long long seed, unsigned long long stream);

/* Next 64-bit output of xoshiro256**. */
unsigned long long rng_next(unsigned long long s[4]);

/* A standard normal sample (Box-Muller, cosine branch; two uniforms per sample). */
double rng_normal(unsigned long long s[4]);

/* 2nd-order Butterworth low-pass by the bilinear transform with pre-warping: cut-off fc,
 * sample rate fs (fc < fs / 2). coef = {b0, b1, b2, a1, a2}. */
void lpf_design(double fc, double fs, double coef[5]);

/* Set the state of one channel (2 values) to the steady state of a constant input x. */
void lpf_reset(const double coef[5], double state[2], double x);

/* One sample through one channel (direct form II transposed); returns the output. */
double lpf_step(const double coef[5], double state[2], double x);

#endif /* ESTIMATOR_SENSORS_H */
