/* The load's complementary filter (paper eq 33) and its conversion to the model's q6, q7
 * (physics only).
 *
 * Eq 33 estimates the load's tilt with respect to gravity, roll phi and pitch theta of
 * R3 = Rz(psi) Ry(theta) Rx(phi), recursively at each IMU sample (period dt):
 *     tilt_k = alpha * tilt_acc + (1 - alpha) * (tilt_{k-1} + rate * dt),
 * with the accelerometer tilt phi_acc = atan2(a_y, a_z), theta_acc = atan2(-a_x, |a_yz|)
 * (the specific force at rest is R3^T (0, 0, g); the paper's atan(a_x / a_z) in our axes
 * carries a minus sign) and the Euler rates from the gyro (exact ZYX kinematics in place of
 * the paper's small-angle omega_x, omega_y).
 *
 * The model's q6, q7 are relative to the platform, R3 = R2 Rx(q6) Ry(q7). The tilt fixes the
 * load's "up" direction in load axes, g3 = R3^T e_z; the platform estimate gives
 * g2 = R2^T e_z. Then Rx(q6)^T g2 = Ry(q7) g3 splits into one equation in q7
 * (g2_x = c7 g3_x + s7 g3_z) and one in q6 (g3_y = c6 g2_y + s6 g2_z), each solved on the
 * branch through 0. Rates: omega3 = R23^T omega2 + Ry(q7)^T e_x qd6 + e_y qd7. */
#ifndef ESTIMATOR_LOAD_CF_H
#define ESTIMATOR_LOAD_CF_H

/* Accelerometer tilt [phi, theta] of the load from a specific force in load axes. */
void cf_accel_tilt(const double acc[3], double tilt[2]);

/* One step of eq 33 (first: start from the accelerometer tilt). */
void cf_step(double tilt[2], const double acc[3], const double gyro[3], double alpha,
             double dt, int first);

/* q6, q7 and their rates relative to the platform, from the load's tilt and gyro (load axes)
 * and the platform's attitude R2 (row-major) and body angular velocity w2. */
void cf_relative(const double tilt[2], const double gyro[3], const double R2[9],
                 const double w2[3], double q67[2], double qd67[2]);

#endif /* ESTIMATOR_LOAD_CF_H */
