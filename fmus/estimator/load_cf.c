/* The load's complementary filter (see load_cf.h). */
#include <math.h>

#include "load_cf.h"

static double clamp1(double v) { return v > 1.0 ? 1.0 : (v < -1.0 ? -1.0 : v); }

void cf_accel_tilt(const double acc[3], double tilt[2])
{
    tilt[0] = atan2(acc[1], acc[2]);
    tilt[1] = atan2(-acc[0], sqrt(acc[1] * acc[1] + acc[2] * acc[2]));
}

void cf_step(double tilt[2], const double acc[3], const double gyro[3], double alpha,
             double dt, int first)
{
    double meas[2], rate[2];
    const double sp = sin(tilt[0]), cp = cos(tilt[0]), tt = tan(tilt[1]);
    cf_accel_tilt(acc, meas);
    if (first) {
        tilt[0] = meas[0];
        tilt[1] = meas[1];
        return;
    }
    rate[0] = gyro[0] + (gyro[1] * sp + gyro[2] * cp) * tt;
    rate[1] = gyro[1] * cp - gyro[2] * sp;
    tilt[0] = alpha * meas[0] + (1.0 - alpha) * (tilt[0] + rate[0] * dt);
    tilt[1] = alpha * meas[1] + (1.0 - alpha) * (tilt[1] + rate[1] * dt);
}

void cf_relative(const double tilt[2], const double gyro[3], const double R2[9],
                 const double w2[3], double q67[2], double qd67[2])
{
    const double sf = sin(tilt[0]), cf = cos(tilt[0]), st = sin(tilt[1]), ct = cos(tilt[1]);
    const double g3[3] = {-st, ct * sf, ct * cf};           /* R3^T e_z */
    const double g2[3] = {R2[6], R2[7], R2[8]};             /* R2^T e_z: third row of R2 */
    const double r7 = sqrt(g3[0] * g3[0] + g3[2] * g3[2]);
    const double r6 = sqrt(g2[1] * g2[1] + g2[2] * g2[2]);
    double q6, q7, c6, s6, c7, s7, R23[9], rel[3];
    int i;
    q7 = atan2(g3[2], g3[0]) - acos(clamp1(g2[0] / r7));
    q6 = atan2(g2[2], g2[1]) - acos(clamp1(g3[1] / r6));
    c6 = cos(q6); s6 = sin(q6); c7 = cos(q7); s7 = sin(q7);
    /* R23 = Rx(q6) Ry(q7) */
    R23[0] = c7;       R23[1] = 0.0; R23[2] = s7;
    R23[3] = s6 * s7;  R23[4] = c6;  R23[5] = -s6 * c7;
    R23[6] = -c6 * s7; R23[7] = s6;  R23[8] = c6 * c7;
    for (i = 0; i < 3; i++) {
        rel[i] = gyro[i] - (R23[0 + i] * w2[0] + R23[3 + i] * w2[1] + R23[6 + i] * w2[2]);
    }
    q67[0] = q6;
    q67[1] = q7;
    qd67[0] = rel[0] / c7;
    qd67[1] = rel[1];
}
