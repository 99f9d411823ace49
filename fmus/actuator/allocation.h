/*
 * allocation.h -- thrust allocation for the suspended multirotor platform
 * (Das et al., IEEE T-ASE 2025, eqs. 5-10, 35).  Pure C99, no FMI types,
 * no heap allocation, no global state: every function is reentrant.
 *
 * ----------------------------------------------------------------------
 * PROBLEM
 * ----------------------------------------------------------------------
 * Wrench u (n_wrench <= 6 components) is produced by n_motor <= 16
 * unidirectional thrusters through the allocation matrix A:
 *
 *      u = A F,        0 <= F_i <= F_max,   F_i = 0 if motor i failed.
 *
 * alloc_solve() returns the thrusts F defined lexicographically:
 *
 *   mode ALLOC_MODE_WEIGHTED (0)
 *     stage 1:  r* = argmin_{r = A F, F feasible} || W (r - u_cmd) ||_2^2,
 *               W = diag(weight).  r* is unique because W > 0 and the
 *               attainable set {A F} is convex.  If u_cmd is attainable,
 *               r* = u_cmd: this is exactly eq. (10).
 *     stage 2:  F = argmin ||F||_2^2  s.t.  A F = r*,  F feasible
 *               (strictly convex, hence F is unique).
 *
 *   mode ALLOC_MODE_DIRECTION (1)
 *     stage 1:  s* = max { s in [0,1] : s u_cmd attainable }   (an LP)
 *     stage 2:  F = argmin ||F||^2  s.t.  A F = s* u_cmd,  F feasible.
 *     The realized wrench is parallel to the command (it is 0 when no
 *     positive multiple of the command is attainable, e.g. +F_x after
 *     motors 1 and 2 of planar6 have failed).
 *
 * "feasible" means 0 <= F_i <= F_max for working motors and F_i = 0 for
 * failed ones (motor_ok[i] == 0).
 *
 * ----------------------------------------------------------------------
 * METHOD  (all exact, finite active-set / pivoting methods, deterministic)
 * ----------------------------------------------------------------------
 *   stage 1, mode 0: bounded-variable least squares -- the Lawson-Hanson
 *     NNLS active-set scheme extended to two-sided bounds (the structure
 *     of Stark-Parker BVLS), cold-started with every variable at 0.  The
 *     free-set columns stay linearly independent; each sub-problem is a
 *     dense Householder-QR least-squares solve (at most 6 columns).
 *   stage 1, mode 1: bounded-variable revised primal simplex on
 *     max sigma s.t. A F = sigma u/|u|_inf, started from the feasible
 *     point F = 0, sigma = 0 with [0,0]-bounded artificial variables as
 *     basis (no phase 1: the right-hand side is 0).  The basis is
 *     refactorised (LU, partial pivoting) every iteration, so values and
 *     prices never drift; Dantzig pricing, ratio ties broken by the
 *     largest pivot, switching to Bland's rule after 2(n+m+1) consecutive
 *     degenerate pivots (guaranteed termination).
 *   stage 2: primal active-set QP (Nocedal & Wright, Alg. 16.3),
 *     warm-started at the feasible stage-1 point.  The equality rows are
 *     first replaced by an orthonormal basis E of the row space of the
 *     working columns (failures can make A rank-deficient).  Each
 *     iteration projects -F_S onto null(E_S) through a Householder QR of
 *     E_S^T (so every step keeps A F fixed to O(eps)); at a stationary
 *     point the bound multipliers F_j - E_j^T nu decide which bound to
 *     release.  The working set is kept linearly independent.
 *   This is the "sequential least squares" allocation of Harkegard
 *   (2002) with both stages solved exactly.  The output F satisfies the
 *   bounds exactly (values within 8 ulp * F_max of a bound are snapped
 *   onto it, so idle / saturated motors read exactly 0 / F_max).
 *
 * Cost: fixed-size stack arrays only (no malloc, no globals: reentrant
 * and thread-safe), bounded iterations -- BVLS 20 n + 50 sub-problems,
 * simplex 50 (n + m + 1) + 100 pivots, QP 10 n + 50 iterations, else
 * ALLOC_ERR_MAXITER.  Measured (benchmarks/bench_allocation.py, -O2):
 * planar6 1.7 / 2.4 us median, 3.1 / 3.6 us worst input (mode 0 / 1);
 * omni8 5.8 / 8.8 us median, 10.6 / 11.6 us worst input.  The warm
 * start (alloc_solve_warm below, mode 0) with the saturated set unchanged:
 * planar6 0.23 us median, 0.34 worst; omni8 0.49 / 3.7 (cold 1.4 / 4.4 in
 * the same run on a loaded machine).
 *
 * ----------------------------------------------------------------------
 * WEIGHTS (mode 0) -- defaults set by alloc_config_planar6/omni8
 * ----------------------------------------------------------------------
 * Torque components are weighted 1/L_arm = 2.5 1/m (L_arm = 0.4 m, the
 * yaw lever arm of eq. (8); the omni8 torque lever arms are 0.38-0.39 m),
 * force components 1.  This measures the wrench error in "equivalent
 * motor thrust": 1 N m of torque error costs as much as the 2.5 N of
 * thrust needed to produce it.  With unit weights a yaw error would be
 * 6.25x cheaper than the thrust needed to fix it, and yaw would be the
 * first thing dropped when saturated.
 *   planar6: weight = { 1, 1, 2.5 }                  for [Fx Fy tau_z]
 *   omni8:   weight = { 1, 1, 100, 250, 250, 2.5 }   for [Fx Fy Fz tx ty tz]
 * For omni8 only [Fx Fy tau_z] is commanded; Fz, tau_x, tau_y are held at
 * zero (caller passes u_cmd[2..4] = 0).  Held rows get 100x the neutral
 * weight: when saturated the solver prefers losing commanded wrench over
 * creating a parasitic wrench that the 3-DoF controller of the paper
 * neither models nor rejects.  Over random saturated commands the
 * parasitic |Fz, tau_x, tau_y| is <= 2e-4 of the commanded shortfall
 * (median 4e-5); with neutral (x1) held weights it reaches 0.77, with x10
 * 1e-2.  Exactly zero parasitic wrench: use mode 1.  All weights must be
 * finite and > 0.
 *
 * ----------------------------------------------------------------------
 * SATURATED FLAG
 * ----------------------------------------------------------------------
 *   *saturated = 1  iff the command is not attainable, i.e. the target
 *   wrench (r* in mode 0, s* u_cmd in mode 1) differs from u_cmd in some
 *   component by more than ALLOC_SAT_TOL * max(1, max_k |u_cmd_k|)
 *   (ALLOC_SAT_TOL = 1e-9; N or N m, absolute below 1, relative above).
 *   Active bounds alone do NOT set it: an attainable command realized
 *   with some motor at 0 or at F_max is not saturated.
 *
 * ----------------------------------------------------------------------
 * ORDERING OF THE OMNI8 MATRIX (eq. 35)
 * ----------------------------------------------------------------------
 * A_o is the transpose of the printed 8x6 matrix; rows are taken as
 * [Fx Fy Fz tau_x tau_y tau_z].  Evidence: in every column the first
 * three entries have unit norm (0.994/1.002: a thrust direction), and
 * the last three equal r x d within 0.008 (2-digit rounding) with the
 * rotor position r in the z = 0 plane at azimuths 45, 90, ..., 360 deg and
 * |r| = 0.38-0.39 m -- the SAM geometry scaled to the 0.4 m arm of A_p.
 */
#ifndef SLUNGLOAD_ALLOCATION_H
#define SLUNGLOAD_ALLOCATION_H

#ifdef __cplusplus
extern "C" {
#endif

#define ALLOC_MAX_WRENCH 6
#define ALLOC_MAX_MOTOR 16

#define ALLOC_MODE_WEIGHTED 0
#define ALLOC_MODE_DIRECTION 1

#define ALLOC_SAT_TOL 1e-9

/* return codes */
#define ALLOC_OK 0
#define ALLOC_ERR_ARG (-1)     /* NULL pointer or invalid AllocConfig     */
#define ALLOC_ERR_INPUT (-2)   /* non-finite u_cmd                        */
#define ALLOC_ERR_MAXITER (-3) /* iteration bound hit (not converged)     */
#define ALLOC_ERR_NUMERIC (-4) /* unexpected numerical rank loss          */

typedef struct {
    int n_wrench;  /* 1..ALLOC_MAX_WRENCH                                 */
    int n_motor;   /* 1..ALLOC_MAX_MOTOR                                  */
    /* A[k * n_motor + i]: wrench row k, motor i (row-major, packed with
     * leading dimension n_motor; entries beyond n_wrench*n_motor unused) */
    double A[ALLOC_MAX_WRENCH * ALLOC_MAX_MOTOR];
    double F_max;  /* thrust upper bound of every motor [N], finite > 0  */
    double weight[ALLOC_MAX_WRENCH]; /* mode 0 row weights, finite > 0   */
    int mode;      /* ALLOC_MODE_WEIGHTED or ALLOC_MODE_DIRECTION         */
    /* bit k set: wrench row k is not commanded but held at zero (omni8
     * rows Fz, tau_x, tau_y).  Only used by alloc_span_ok(): the
     * "commanded wrench space" is {u : u_k = 0 for held k}.             */
    unsigned held_mask;
} AllocConfig;

/* Optional diagnostics of alloc_solve_ex (pass NULL if not needed). */
typedef struct {
    int iter_stage1;    /* BVLS sub-problems (mode 0) / simplex iterations */
    int iter_stage2;    /* active-set QP iterations                      */
    double scale;       /* mode 1: s*; mode 0: 1 if attainable, else 0   */
    double obj_stage1;  /* mode 0: ||W (A F - u_cmd)||^2; mode 1: 1 - s* */
    int n_working;      /* number of motors with motor_ok != 0           */
    int rank;           /* rank of the working columns of A (0 when     
                         * stage 2 is skipped: u_cmd = 0 or no motor)  */
} AllocInfo;

/* Fill cfg with planar6 (eq. 8: A_p, 3x6) or omni8 (eq. 35: A_o, 6x8)
 * and the default weights documented above; mode = ALLOC_MODE_WEIGHTED.
 * F_max <= 0 selects the default 20 N. */
void alloc_config_planar6(AllocConfig *cfg, double F_max);
void alloc_config_omni8(AllocConfig *cfg, double F_max);

/* ALLOC_OK if cfg is usable, ALLOC_ERR_ARG otherwise. */
int alloc_config_check(const AllocConfig *cfg);

/*
 * Solve the allocation (see top of file).
 *   u_cmd     [n_wrench]  commanded wrench (omni8: u_cmd[2..4] = 0)
 *   motor_ok  [n_motor]   nonzero = working; NULL = all working
 *   F         [n_motor]   out: thrusts, 0 <= F_i <= F_max exactly,
 *                         F_i == 0.0 exactly for failed motors
 *   u_real    [n_wrench]  out: realized wrench A F (may be NULL)
 *   saturated             out: see SATURATED FLAG (may be NULL)
 * Returns ALLOC_OK or a negative ALLOC_ERR_*.  On error F = 0,
 * u_real = 0, *saturated = 1 (a safe, defined output; for ALLOC_ERR_ARG
 * only if cfg, F are non-NULL and n_wrench, n_motor are in range).
 * F, u_real must not alias u_cmd or cfg.
 */
int alloc_solve(const AllocConfig *cfg, const double *u_cmd,
                const int *motor_ok, double *F, double *u_real,
                int *saturated);
int alloc_solve_ex(const AllocConfig *cfg, const double *u_cmd,
                   const int *motor_ok, double *F, double *u_real,
                   int *saturated, AllocInfo *info);

/*
 * Warm-started alloc_solve (mode ALLOC_MODE_WEIGHTED; other modes and
 * missing guesses call alloc_solve).  state[n_motor] is the caller's
 * guess of the bound state of every motor, -1 at 0, +1 at F_max, 0
 * between (ALLOC_STATE_UNKNOWN: no guess), normally what the previous
 * call left there: the saturated set rarely changes between two steps.
 * The guess is verified, never trusted: its free thrusts are the min-norm
 * least-squares solution of W A_S F_S = W (u - A_B F_B) (one QR of at most
 * 6 x 16), accepted only if they lie strictly inside (0, F_max) and the
 * multipliers of both stages have strictly the right sign (margins 1e-9,
 * relative), i.e. the KKT conditions of the lexicographic problem hold
 * with strict complementarity, and the saturated flag is unambiguous
 * (residual <= ALLOC_SAT_TOL / 2 or >= 2 ALLOC_SAT_TOL, as scaled there).
 * A clear violation flips that one motor's state and tries again (up to 4
 * times); otherwise, and for degenerate or rank-deficient free sets, the
 * cold alloc_solve runs.  The solution is unique, so warm and cold agree
 * up to rounding (1e-12 N in the tests).  On return state holds the bound
 * state of the returned F (failed motors -1); on error ALLOC_STATE_UNKNOWN.
 * *warm (may be NULL): 1 if the verified warm start gave F, 0 if cold.
 * Same results, arguments and errors as alloc_solve otherwise.
 */
#define ALLOC_STATE_UNKNOWN 2
int alloc_solve_warm(const AllocConfig *cfg, const double *u_cmd,
                     const int *motor_ok, int *state, double *F,
                     double *u_real, int *saturated, int *warm);

/*
 * Motor command of eq. (9) with the peak precomputed: motor_omega(poly, F,
 * clamped) bit for bit when F_peak == motor_poly_peak(poly), without the
 * cubic's stationary points for 0 <= F <= F_peak (the common case).
 */
double motor_omega_peak(const double poly[5], double F_peak, double F,
                        int *clamped);

/*
 * Positive-spanning test: 1 if every wrench of the commanded space
 * (rows not in held_mask, held rows = 0) is a nonnegative combination of
 * the working columns of A (so some F >= 0, without upper bound, realizes
 * it), 0 if not, ALLOC_ERR_ARG on bad arguments.  Method: the cone
 * generated by the working columns contains the subspace iff it contains
 * +e_k and -e_k for every commanded row k; each membership is an exact
 * NNLS problem (residual <= 1e-9).  With held_mask = 0 this is the classic
 * "columns positively span R^n_wrench" property.  Independent of F_max.
 * planar6: every single failure keeps span; of the 15 failure pairs only
 * {1,4} {1,5} {2,3} {2,6} {3,5} {4,6} keep it ({1,2}: no +Fx; note that
 * {1,3}, which the paper's Section V.E says keeps span, does NOT with A_p
 * as printed in eq. 8).  omni8 (commanded [Fx Fy tau_z], held rows 0):
 * only the all-working set spans -- any single failure loses some
 * direction.
 */
int alloc_span_ok(const AllocConfig *cfg, const int *motor_ok);

/*
 * Motor command of eq. (9): omega = a F^4 + b F^3 + c F^2 + d F + e,
 * poly = {a, b, c, d, e} (highest power first).  The fitted polynomial is
 * only invertible (monotone increasing) on [0, F_peak], F_peak = smallest
 * F >= 0 at which d omega/dF reaches 0 (bisection on the monotone pieces
 * of the cubic derivative, to full double precision).  For the paper
 * coefficients (-0.05252, 1.399, -13.69, 107.2, 979.5): F_peak = 12.9597 N,
 * omega(F_peak) = 1633.09, and omega falls above it (omega(20 N) = 436.3,
 * below omega(0) = 979.5).  motor_omega() clamps F to [0, F_peak]
 * (NaN -> 0) and sets *clamped (may be NULL) to 1 if it had to, else 0.
 * motor_poly_peak() returns F_peak (0 if the slope at 0 is <= 0,
 * +INFINITY if the polynomial never stops increasing on [0, inf)).
 */
double motor_poly_peak(const double poly[5]);
double motor_omega(const double poly[5], double F, int *clamped);

#ifdef __cplusplus
}
#endif
#endif /* SLUNGLOAD_ALLOCATION_H */
