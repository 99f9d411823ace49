/*
 * allocation.c -- exact two-stage thrust allocation (see allocation.h).
 *
 * Strict C99.  No heap, no globals, no I/O.  All work arrays are fixed-size
 * automatic arrays bounded by ALLOC_MAX_WRENCH / ALLOC_MAX_MOTOR.
 */
#include "allocation.h"

#include <float.h>
#include <math.h>
#include <string.h>

#define MW ALLOC_MAX_WRENCH
#define MM ALLOC_MAX_MOTOR
#define MV (MM + 1 + MW) /* simplex variables: F, sigma, artificials */

/* ------------------------------------------------------------------ */
/* tolerances (dimensionless; scaled where used)                       */
/* ------------------------------------------------------------------ */
#define TOL_RANK 1e-10   /* relative rank threshold (row/column selection) */
#define TOL_QR 1e-11     /* |R_jj| threshold of a sub-problem QR           */
#define TOL_GRAD 1e-12   /* BVLS gradient optimality, relative            */
#define TOL_STEP 1e-13   /* QP: step considered zero, relative to F scale */
#define TOL_MULT 1e-11   /* QP: multiplier sign test, relative to F scale */
#define TOL_PCOMP 1e-12  /* QP: step component ignored, relative to |p|   */
#define TOL_DCOST 1e-12  /* simplex reduced-cost tolerance                */
#define TOL_PIVOT 1e-11  /* simplex pivot tolerance                       */
#define TOL_CONE 1e-9    /* span test: residual of the cone membership    */

/* ------------------------------------------------------------------ */
/* Householder QR of a rows x cols column-major matrix (rows >= cols). */
/* On exit the strict upper triangle of M holds R (off-diagonal),      */
/* rdiag the diagonal of R, and column j of M (rows j..rows-1) the     */
/* Householder vector v_j, H_j = I - beta_j v_j v_j^T.                 */
/* ------------------------------------------------------------------ */
static void house_qr(int rows, int cols, double *M, double *beta,
                     double *rdiag)
{
    int i, j, c;
    for (j = 0; j < cols; ++j) {
        double *v = M + (size_t)j * rows;
        double nrm = 0.0, x0, alpha, s;
        for (i = j; i < rows; ++i)
            nrm += v[i] * v[i];
        nrm = sqrt(nrm);
        if (nrm == 0.0) {
            beta[j] = 0.0;
            rdiag[j] = 0.0;
            continue;
        }
        x0 = v[j];
        alpha = (x0 >= 0.0) ? -nrm : nrm;
        v[j] = x0 - alpha;
        beta[j] = 1.0 / (nrm * (nrm + fabs(x0)));
        rdiag[j] = alpha;
        for (c = j + 1; c < cols; ++c) {
            double *w = M + (size_t)c * rows;
            s = 0.0;
            for (i = j; i < rows; ++i)
                s += v[i] * w[i];
            s *= beta[j];
            for (i = j; i < rows; ++i)
                w[i] -= s * v[i];
        }
    }
}

/* b <- H_j b for j = j0, j0+step, ... (Q^T b: forward, Q b: backward) */
static void house_apply(int rows, int cols, const double *M,
                        const double *beta, double *b, int transpose)
{
    int i, k;
    for (k = 0; k < cols; ++k) {
        int j = transpose ? k : cols - 1 - k;
        const double *v = M + (size_t)j * rows;
        double s = 0.0;
        if (beta[j] == 0.0)
            continue;
        for (i = j; i < rows; ++i)
            s += v[i] * b[i];
        s *= beta[j];
        for (i = j; i < rows; ++i)
            b[i] -= s * v[i];
    }
}

static double clampd(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* ------------------------------------------------------------------ */
/* Stage 1, mode 0 (and the span test): bounded-variable least squares  */
/*   min ||C x - d||^2   s.t.  0 <= x_j <= ub_j  (ub_j may be +inf)     */
/* Lawson-Hanson active-set scheme extended to two bounds (BVLS).       */
/* C is m x n stored C[k][j].  state: 0 free, -1 at 0, +1 at ub.        */
/* ------------------------------------------------------------------ */
static int bvls(int m, int n, double C[MW][MM], const double *d,
                const double *ub, double *x, signed char *state, int *iters)
{
    double cn[MM], r[MW], w[MM], z[MW], b[MW];
    double M[MW * MW], beta[MW], rdiag[MW];
    int P[MW];
    signed char blocked[MM];
    double cmax = 0.0, dnorm = 0.0;
    int i, j, k, it = 0;
    const int maxit = 20 * n + 50;

    for (j = 0; j < n; ++j) {
        double s = 0.0;
        for (k = 0; k < m; ++k)
            s += C[k][j] * C[k][j];
        cn[j] = sqrt(s);
        if (cn[j] > cmax)
            cmax = cn[j];
        x[j] = 0.0;
        state[j] = -1;
        blocked[j] = 0;
    }
    for (k = 0; k < m; ++k)
        dnorm += d[k] * d[k];
    dnorm = sqrt(dnorm);
    *iters = 0;
    if (cmax == 0.0 || dnorm == 0.0)
        return ALLOC_OK;

    for (;;) {
        double best, xs = 0.0;
        int t = -1, np, first;
        signed char t_from;

        /* negative gradient w = C^T (d - C x) */
        for (k = 0; k < m; ++k) {
            double s = d[k];
            for (j = 0; j < n; ++j)
                s -= C[k][j] * x[j];
            r[k] = s;
        }
        for (j = 0; j < n; ++j) {
            double s = 0.0;
            for (k = 0; k < m; ++k)
                s += C[k][j] * r[k];
            w[j] = s;
            xs += cn[j] * fabs(x[j]);
        }
        best = TOL_GRAD * cmax * (dnorm + xs);
        np = 0;
        for (j = 0; j < n; ++j) {
            double v;
            if (state[j] == 0) {
                ++np;
                continue;
            }
            if (blocked[j])
                continue;
            v = (state[j] < 0) ? w[j] : -w[j];
            if (v > best) {
                best = v;
                t = j;
            }
        }
        if (t < 0 || np >= m)
            break; /* KKT satisfied (or free set already spans R^m) */

        t_from = state[t];
        state[t] = 0;
        first = 1;

        for (;;) { /* inner loop */
            int feasible = 1, rankdef = 0, hit = -1;
            double alpha = 1.0;

            if (++it > maxit) {
                *iters = it;
                return ALLOC_ERR_MAXITER;
            }
            np = 0;
            for (j = 0; j < n; ++j)
                if (state[j] == 0)
                    P[np++] = j;
            for (k = 0; k < m; ++k) {
                double s = d[k];
                for (j = 0; j < n; ++j)
                    if (state[j] != 0)
                        s -= C[k][j] * x[j];
                b[k] = s;
            }
            for (i = 0; i < np; ++i)
                for (k = 0; k < m; ++k)
                    M[(size_t)i * m + k] = C[k][P[i]];
            house_qr(m, np, M, beta, rdiag);
            for (i = 0; i < np; ++i)
                if (fabs(rdiag[i]) <= TOL_QR * cmax)
                    rankdef = 1;
            if (!rankdef) {
                house_apply(m, np, M, beta, b, 1);
                for (i = np - 1; i >= 0; --i) {
                    double s = b[i];
                    for (k = i + 1; k < np; ++k)
                        s -= M[(size_t)k * m + i] * z[k];
                    z[i] = s / rdiag[i];
                }
            }
            if (first) {
                /* Lawson-Hanson safeguard: the new variable must be
                 * independent and must move into the box. */
                int pos = -1;
                for (i = 0; i < np; ++i)
                    if (P[i] == t)
                        pos = i;
                if (rankdef ||
                    (t_from < 0 && !(z[pos] > 0.0)) ||
                    (t_from > 0 && !(z[pos] < ub[t]))) {
                    state[t] = t_from;
                    blocked[t] = 1;
                    break;
                }
                first = 0;
            } else if (rankdef) {
                *iters = it;
                return ALLOC_ERR_NUMERIC;
            }
            for (i = 0; i < np; ++i)
                if (!(z[i] > 0.0 && z[i] < ub[P[i]]))
                    feasible = 0;
            if (feasible) {
                for (i = 0; i < np; ++i)
                    x[P[i]] = z[i];
                for (j = 0; j < n; ++j)
                    blocked[j] = 0;
                break;
            }
            /* step towards z until the first free variable hits a bound */
            for (i = 0; i < np; ++i) {
                int jj = P[i];
                double a;
                if (z[i] <= 0.0)
                    a = x[jj] / (x[jj] - z[i]);
                else if (z[i] >= ub[jj])
                    a = (ub[jj] - x[jj]) / (z[i] - x[jj]);
                else
                    continue;
                if (!(a >= 0.0))
                    a = 0.0;
                if (a < alpha) {
                    alpha = a;
                    hit = i;
                }
            }
            for (i = 0; i < np; ++i) {
                int jj = P[i];
                double xn = x[jj] + alpha * (z[i] - x[jj]);
                if (i == hit || xn <= 0.0 || xn >= ub[jj]) {
                    if (i == hit)
                        xn = (z[i] <= 0.0) ? 0.0 : ub[jj];
                    if (xn <= 0.0) {
                        x[jj] = 0.0;
                        state[jj] = -1;
                    } else {
                        x[jj] = ub[jj];
                        state[jj] = 1;
                    }
                } else {
                    x[jj] = xn;
                }
            }
            for (j = 0; j < n; ++j)
                blocked[j] = 0;
        }
    }
    for (j = 0; j < n; ++j) {
        if (state[j] < 0)
            x[j] = 0.0;
        else if (state[j] > 0)
            x[j] = ub[j];
        else
            x[j] = clampd(x[j], 0.0, ub[j]);
    }
    *iters = it;
    return ALLOC_OK;
}

/* ------------------------------------------------------------------ */
/* Orthonormal basis E (r x n) of the row space of A (m x n), greedy    */
/* pivoted Gram-Schmidt (twice) -- removes rows made redundant by motor */
/* failures.  Returns r.                                                */
/* ------------------------------------------------------------------ */
static int row_basis(int m, int n, double A[MW][MM], double E[MW][MM])
{
    double R[MW][MM];
    int used[MW], r = 0, k, j, q, pass;
    double amax = 0.0;

    for (k = 0; k < m; ++k) {
        double s = 0.0;
        for (j = 0; j < n; ++j)
            s += A[k][j] * A[k][j];
        if (s > amax)
            amax = s;
        used[k] = 0;
    }
    amax = sqrt(amax);
    if (amax == 0.0)
        return 0;
    while (r < m) {
        int bk = -1;
        double bn = TOL_RANK * amax;
        for (k = 0; k < m; ++k) {
            double s = 0.0;
            if (used[k])
                continue;
            for (j = 0; j < n; ++j)
                R[k][j] = A[k][j];
            for (pass = 0; pass < 2; ++pass)
                for (q = 0; q < r; ++q) {
                    double c = 0.0;
                    for (j = 0; j < n; ++j)
                        c += E[q][j] * R[k][j];
                    for (j = 0; j < n; ++j)
                        R[k][j] -= c * E[q][j];
                }
            for (j = 0; j < n; ++j)
                s += R[k][j] * R[k][j];
            s = sqrt(s);
            if (s > bn) {
                bn = s;
                bk = k;
            }
        }
        if (bk < 0)
            break;
        for (j = 0; j < n; ++j)
            E[r][j] = R[bk][j] / bn;
        used[bk] = 1;
        ++r;
    }
    return r;
}

/* Residual res (r) of column j of E after removing, twice, its components */
/* along the dim orthonormal rows of basis; returns its 2-norm.          */
static double col_residual(int r, double E[MW][MM], int j,
                           double basis[MW][MW], int dim, double *res)
{
    double s = 0.0;
    int k, q;
    for (k = 0; k < r; ++k)
        res[k] = E[k][j];
    for (q = 0; q < 2 * dim; ++q) {
        double c = 0.0;
        for (k = 0; k < r; ++k)
            c += basis[q % dim][k] * res[k];
        for (k = 0; k < r; ++k)
            res[k] -= c * basis[q % dim][k];
    }
    for (k = 0; k < r; ++k)
        s += res[k] * res[k];
    return sqrt(s);
}

/* ------------------------------------------------------------------ */
/* Stage 2: primal active-set QP                                        */
/*   min ||F||^2  s.t.  A F = A F0,  0 <= F <= ub                       */
/* warm-started at the feasible F0 (passed in F).  Working set: the     */
/* independent equality rows E plus bounds of the variables not in S;  */
/* kept linearly independent (E_S of full row rank).                   */
/* ------------------------------------------------------------------ */
static int minnorm_qp(int m, int n, double A[MW][MM], const double *ub,
                      double *F, int *iters, int *rank_out)
{
    double E[MW][MM], t[MW], basis[MW][MW];
    double M[MM * MW], beta[MW], rdiag[MW], y[MW], nu[MW], z[MM];
    signed char state[MM];
    int S[MM];
    double fscale = 0.0;
    int r, j, k, i, q, dim = 0, it = 0;
    const int maxit = 10 * n + 50;

    *iters = 0;
    r = row_basis(m, n, A, E);
    *rank_out = r;
    for (j = 0; j < n; ++j)
        if (ub[j] > fscale)
            fscale = ub[j];
    fscale = 1.0 + fscale;
    if (r == 0) {
        for (j = 0; j < n; ++j)
            F[j] = 0.0;
        return ALLOC_OK;
    }
    for (k = 0; k < r; ++k) {
        double s = 0.0;
        for (j = 0; j < n; ++j)
            s += E[k][j] * F[j];
        t[k] = s;
    }
    /* classify; interior variables are necessarily free */
    for (j = 0; j < n; ++j) {
        if (F[j] <= 0.0) {
            F[j] = 0.0;
            state[j] = -1;
        } else if (F[j] >= ub[j]) {
            F[j] = ub[j];
            state[j] = 1;
        } else {
            state[j] = 0;
        }
    }
    /* dimension of span{E_j : j free}, then complete it to R^r with
     * at-bound columns (they stay at their bound but become free) */
    for (;;) {
        int bj = -1;
        double bn = TOL_RANK, res[MW];
        dim = 0;
        for (j = 0; j < n; ++j) {
            double s;
            if (state[j] != 0)
                continue;
            s = col_residual(r, E, j, basis, dim, res);
            if (s > TOL_RANK && dim < r) {
                for (k = 0; k < r; ++k)
                    basis[dim][k] = res[k] / s;
                ++dim;
            }
        }
        if (dim >= r)
            break;
        for (j = 0; j < n; ++j) {
            double s;
            if (state[j] == 0)
                continue;
            s = col_residual(r, E, j, basis, dim, res);
            if (s > bn) {
                bn = s;
                bj = j;
            }
        }
        if (bj < 0)
            return ALLOC_ERR_NUMERIC;
        state[bj] = 0;
    }

    for (;;) {
        int ns = 0;
        double b[MW], pmax = 0.0;

        if (++it > maxit) {
            *iters = it;
            return ALLOC_ERR_MAXITER;
        }
        for (j = 0; j < n; ++j)
            if (state[j] == 0)
                S[ns++] = j;
        /* right-hand side of the free variables: E_S F_S = t - E_B F_B */
        for (k = 0; k < r; ++k) {
            double s = t[k];
            for (j = 0; j < n; ++j)
                if (state[j] != 0)
                    s -= E[k][j] * F[j];
            b[k] = s;
        }
        if (ns < r)
            return ALLOC_ERR_NUMERIC;
        for (k = 0; k < r; ++k)
            for (i = 0; i < ns; ++i)
                M[(size_t)k * ns + i] = E[k][S[i]];
        house_qr(ns, r, M, beta, rdiag);
        for (k = 0; k < r; ++k)
            if (fabs(rdiag[k]) <= TOL_QR)
                return ALLOC_ERR_NUMERIC;
        /* descent direction restricted to the working set:
         * p = -(I - Q1 Q1^T) F_S = -Q [0; Q2^T F_S]  (exactly in null(E_S)
         * up to O(eps |F|), independent of the conditioning of E_S) */
        for (i = 0; i < ns; ++i)
            z[i] = F[S[i]];
        house_apply(ns, r, M, beta, z, 1);
        for (i = 0; i < r; ++i)
            z[i] = 0.0;
        house_apply(ns, r, M, beta, z, 0);
        for (i = 0; i < ns; ++i) {
            z[i] = -z[i];
            if (fabs(z[i]) > pmax)
                pmax = fabs(z[i]);
        }

        if (pmax <= TOL_STEP * fscale) {
            /* stationary on the working set.  First remove the O(eps)
             * equality residual (min-norm correction), then test the
             * bound multipliers nu = R^{-1} Q1^T F_S. */
            int rel = -1;
            double worst = TOL_MULT * fscale;
            for (k = 0; k < r; ++k) {
                double sacc = b[k];
                for (i = 0; i < ns; ++i)
                    sacc -= E[k][S[i]] * F[S[i]];
                y[k] = sacc;
            }
            for (k = 0; k < r; ++k) { /* R^T y = residual */
                double sacc = y[k];
                for (q = 0; q < k; ++q)
                    sacc -= M[(size_t)k * ns + q] * y[q];
                y[k] = sacc / rdiag[k];
            }
            for (i = 0; i < ns; ++i)
                z[i] = (i < r) ? y[i] : 0.0;
            house_apply(ns, r, M, beta, z, 0);
            for (i = 0; i < ns; ++i)
                F[S[i]] = clampd(F[S[i]] + z[i], 0.0, ub[S[i]]);
            for (i = 0; i < ns; ++i)
                z[i] = F[S[i]];
            house_apply(ns, r, M, beta, z, 1);
            for (k = r - 1; k >= 0; --k) { /* R nu = Q1^T F_S */
                double sacc = z[k];
                for (q = k + 1; q < r; ++q)
                    sacc -= M[(size_t)q * ns + k] * nu[q];
                nu[k] = sacc / rdiag[k];
            }
            for (j = 0; j < n; ++j) {
                double lam, v;
                if (state[j] == 0)
                    continue;
                lam = F[j];
                for (k = 0; k < r; ++k)
                    lam -= E[k][j] * nu[k];
                v = (state[j] < 0) ? -lam : lam;
                if (v > worst) {
                    /* Bland-type smallest index once many iterations ran */
                    if (it > 4 * n + 10) {
                        if (rel < 0)
                            rel = j;
                    } else {
                        worst = v;
                        rel = j;
                    }
                }
            }
            if (rel < 0)
                break; /* KKT: optimal */
            state[rel] = 0;
        } else {
            double alpha = 1.0;
            int blk = -1;
            signed char bside = 0;
            for (i = 0; i < ns; ++i) {
                int jj = S[i];
                double p = z[i], a;
                if (fabs(p) <= TOL_PCOMP * pmax)
                    continue;
                if (p < 0.0 && F[jj] + p < 0.0) {
                    a = F[jj] / (-p);
                    if (a < alpha) {
                        alpha = a;
                        blk = jj;
                        bside = -1;
                    }
                } else if (p > 0.0 && F[jj] + p > ub[jj]) {
                    a = (ub[jj] - F[jj]) / p;
                    if (a < alpha) {
                        alpha = a;
                        blk = jj;
                        bside = 1;
                    }
                }
            }
            if (alpha < 0.0)
                alpha = 0.0;
            for (i = 0; i < ns; ++i) {
                int jj = S[i];
                F[jj] = clampd(F[jj] + alpha * z[i], 0.0, ub[jj]);
            }
            if (blk >= 0) {
                F[blk] = (bside < 0) ? 0.0 : ub[blk];
                state[blk] = bside;
            }
        }
    }
    /* snap values within a few ulps of a bound onto it (A F moves by
     * O(eps); makes saturated / idle motors exactly F_max / 0) */
    for (j = 0; j < n; ++j) {
        double snap = 8.0 * DBL_EPSILON * fscale;
        F[j] = clampd(F[j], 0.0, ub[j]);
        if (F[j] <= snap)
            F[j] = 0.0;
        else if (ub[j] - F[j] <= snap)
            F[j] = ub[j];
    }
    *iters = it;
    return ALLOC_OK;
}

/* ------------------------------------------------------------------ */
/* LU factorisation with partial pivoting of an m x m matrix (row-major */
/* B[i][j]), in place; returns 0, or -1 if numerically singular.       */
/* ------------------------------------------------------------------ */
static int lu_factor(int m, double B[MW][MW], int *piv, double tol)
{
    int i, j, k;
    for (k = 0; k < m; ++k) {
        int p = k;
        double big = fabs(B[k][k]);
        for (i = k + 1; i < m; ++i)
            if (fabs(B[i][k]) > big) {
                big = fabs(B[i][k]);
                p = i;
            }
        if (!(big > tol))
            return -1;
        piv[k] = p;
        if (p != k)
            for (j = 0; j < m; ++j) {
                double t = B[k][j];
                B[k][j] = B[p][j];
                B[p][j] = t;
            }
        for (i = k + 1; i < m; ++i) {
            double f = B[i][k] / B[k][k];
            B[i][k] = f;
            for (j = k + 1; j < m; ++j)
                B[i][j] -= f * B[k][j];
        }
    }
    return 0;
}

/* solve B x = b (trans = 0) or B^T x = b (trans = 1) with the LU above */
static void lu_solve(int m, double B[MW][MW], const int *piv, double *b,
                     int trans)
{
    int i, j, k;
    if (!trans) {
        for (k = 0; k < m; ++k)
            if (piv[k] != k) {
                double t = b[k];
                b[k] = b[piv[k]];
                b[piv[k]] = t;
            }
        for (i = 1; i < m; ++i)
            for (j = 0; j < i; ++j)
                b[i] -= B[i][j] * b[j];
        for (i = m - 1; i >= 0; --i) {
            for (j = i + 1; j < m; ++j)
                b[i] -= B[i][j] * b[j];
            b[i] /= B[i][i];
        }
    } else {
        for (i = 0; i < m; ++i) {
            for (j = 0; j < i; ++j)
                b[i] -= B[j][i] * b[j];
            b[i] /= B[i][i];
        }
        for (i = m - 1; i >= 0; --i)
            for (j = i + 1; j < m; ++j)
                b[i] -= B[j][i] * b[j];
        for (k = m - 1; k >= 0; --k)
            if (piv[k] != k) {
                double t = b[k];
                b[k] = b[piv[k]];
                b[piv[k]] = t;
            }
    }
}

/* ------------------------------------------------------------------ */
/* Stage 1, mode 1: bounded-variable revised primal simplex.            */
/*   max sigma  s.t.  A F - sigma v = 0,  0 <= F <= ub,  0 <= sigma <= un */
/* with v = u / un, un = max|u_k|, so s* = sigma / un.  Artificial      */
/* variables with bounds [0, 0] form the initial (feasible) basis.      */
/* The basis is refactorised (LU, partial pivoting) every iteration, so */
/* values and prices never drift.  Ratio ties are broken by the largest */
/* pivot; after a streak of degenerate pivots the rule switches to      */
/* Bland's (smallest index for entering and leaving), which guarantees */
/* termination.                                                          */
/* ------------------------------------------------------------------ */
static double lp_col(int n, double A[MW][MM], const double *v,
                     int j, int k)
{
    if (j < n)
        return A[k][j];
    if (j == n)
        return -v[k];
    return (j - n - 1 == k) ? 1.0 : 0.0;
}

static int lp_scale(int m, int n, double A[MW][MM], const double *u,
                    const double *ub, double *F, double *s_out, int *iters)
{
    double x[MV], lo[MV], hi[MV], v[MW], B[MW][MW], xb[MW], y[MW], al[MW];
    int basisv[MW], isbasic[MV], piv[MW];
    double un = 0.0;
    int nv = n + 1 + m, i, j, k, it = 0, streak = 0, bland = 0;
    const int maxit = 50 * nv + 100;

    for (k = 0; k < m; ++k)
        if (fabs(u[k]) > un)
            un = fabs(u[k]);
    *iters = 0;
    if (un == 0.0) {
        for (j = 0; j < n; ++j)
            F[j] = 0.0;
        *s_out = 1.0;
        return ALLOC_OK;
    }
    for (k = 0; k < m; ++k)
        v[k] = u[k] / un;
    for (j = 0; j < nv; ++j) {
        x[j] = 0.0;
        lo[j] = 0.0;
        hi[j] = (j < n) ? ub[j] : (j == n ? un : 0.0);
        isbasic[j] = -1;
    }
    for (k = 0; k < m; ++k) {
        basisv[k] = n + 1 + k;
        isbasic[n + 1 + k] = k;
    }

    for (;;) {
        int e = -1, leave = -1;
        double dir = 0.0, theta, best = 0.0, ysum = 0.0, amax = 0.0;
        double gleave = 0.0;

        /* factorise the basis, basic values x_B = -B^{-1} N x_N */
        for (k = 0; k < m; ++k)
            for (i = 0; i < m; ++i)
                B[k][i] = lp_col(n, A, v, basisv[i], k);
        if (lu_factor(m, B, piv, 1e-13) != 0) {
            *iters = it;
            return ALLOC_ERR_NUMERIC;
        }
        for (k = 0; k < m; ++k) {
            double sacc = 0.0;
            for (j = 0; j < nv; ++j)
                if (isbasic[j] < 0 && x[j] != 0.0)
                    sacc -= lp_col(n, A, v, j, k) * x[j];
            xb[k] = sacc;
        }
        lu_solve(m, B, piv, xb, 0);
        for (i = 0; i < m; ++i)
            x[basisv[i]] = xb[i];
        if (++it > maxit) {
            *iters = it;
            return ALLOC_ERR_MAXITER;
        }
        /* prices y = B^{-T} c_B for  min -sigma */
        for (i = 0; i < m; ++i)
            y[i] = (basisv[i] == n) ? -1.0 : 0.0;
        lu_solve(m, B, piv, y, 1);
        for (k = 0; k < m; ++k)
            ysum += fabs(y[k]);
        for (j = 0; j < nv; ++j) {
            double dj, gain;
            int dj_dir = 0;
            if (isbasic[j] >= 0 || !(hi[j] > lo[j]))
                continue;
            dj = (j == n) ? -1.0 : 0.0;
            for (k = 0; k < m; ++k)
                dj -= y[k] * lp_col(n, A, v, j, k);
            if (x[j] == lo[j] && dj < -TOL_DCOST * (1.0 + ysum))
                dj_dir = 1;
            else if (x[j] == hi[j] && dj > TOL_DCOST * (1.0 + ysum))
                dj_dir = -1;
            if (!dj_dir)
                continue;
            gain = fabs(dj);
            if (bland) {
                e = j;
                dir = dj_dir;
                break;
            }
            if (gain > best) { /* Dantzig */
                best = gain;
                e = j;
                dir = dj_dir;
            }
        }
        if (e < 0)
            break; /* optimal */
        /* direction: basic values change by -dir * B^{-1} M_e per unit */
        for (k = 0; k < m; ++k)
            al[k] = lp_col(n, A, v, e, k);
        lu_solve(m, B, piv, al, 0);
        for (k = 0; k < m; ++k)
            if (fabs(al[k]) > amax)
                amax = fabs(al[k]);
        theta = hi[e] - lo[e];
        for (k = 0; k < m; ++k) {
            double g = -dir * al[k], lim;
            int bv = basisv[k];
            if (g > TOL_PIVOT * (amax > 1.0 ? amax : 1.0))
                lim = (hi[bv] - x[bv]) / g;
            else if (g < -TOL_PIVOT * (amax > 1.0 ? amax : 1.0))
                lim = (lo[bv] - x[bv]) / g;
            else
                continue;
            if (lim < 0.0)
                lim = 0.0;
            if (leave < 0 ? lim <= theta : lim < theta - 1e-12 * (1.0 + theta)) {
                theta = lim;
                leave = k;
                gleave = g;
            } else if (leave >= 0 && lim <= theta + 1e-12 * (1.0 + theta)) {
                /* tie */
                if (bland ? (bv < basisv[leave]) : (fabs(g) > fabs(gleave))) {
                    if (lim < theta)
                        theta = lim;
                    leave = k;
                    gleave = g;
                }
            }
        }
        if (theta == 0.0) {
            if (++streak > 2 * nv)
                bland = 1;
        } else {
            streak = 0;
        }
        if (leave < 0) { /* bound flip of the entering variable */
            x[e] = (dir > 0.0) ? hi[e] : lo[e];
            continue;
        }
        {
            int bv = basisv[leave];
            x[e] += dir * theta;
            x[bv] = (gleave > 0.0) ? hi[bv] : lo[bv];
            isbasic[bv] = -1;
            basisv[leave] = e;
            isbasic[e] = leave;
        }
    }
    for (j = 0; j < n; ++j)
        F[j] = clampd(x[j], 0.0, ub[j]);
    *s_out = clampd(x[n] / un, 0.0, 1.0);
    *iters = it;
    return ALLOC_OK;
}

/* ------------------------------------------------------------------ */
/* configuration                                                       */
/* ------------------------------------------------------------------ */
static const double A_PLANAR6[3][6] = {
    {1.0, 1.0, -0.5, -0.5, -0.5, -0.5},
    {0.0, 0.0, 0.86, 0.86, -0.86, -0.86},
    {0.4, -0.4, 0.4, -0.4, -0.4, 0.4}};

/* eq. (35) as printed (8 x 6, one row per motor); A_o is its transpose */
static const double A_OMNI8_T[8][6] = {
    {0.56, -0.56, 0.60, 0.17, -0.17, -0.3},
    {-0.81, 0.0, 0.59, 0.23, 0.0, 0.3},
    {-0.56, -0.56, -0.60, -0.17, -0.17, 0.3},
    {0.0, 0.81, -0.59, 0.0, -0.23, -0.3},
    {-0.56, 0.56, 0.60, -0.17, 0.17, -0.3},
    {0.81, 0.0, 0.59, -0.23, 0.0, 0.3},
    {0.56, 0.56, -0.60, 0.17, 0.17, 0.3},
    {0.0, -0.81, -0.59, 0.0, 0.23, -0.3}};

void alloc_config_planar6(AllocConfig *cfg, double F_max)
{
    int k, i;
    if (!cfg)
        return;
    memset(cfg, 0, sizeof *cfg);
    cfg->n_wrench = 3;
    cfg->n_motor = 6;
    for (k = 0; k < 3; ++k)
        for (i = 0; i < 6; ++i)
            cfg->A[k * 6 + i] = A_PLANAR6[k][i];
    cfg->F_max = (F_max > 0.0) ? F_max : 20.0;
    cfg->weight[0] = 1.0;
    cfg->weight[1] = 1.0;
    cfg->weight[2] = 2.5;
    cfg->mode = ALLOC_MODE_WEIGHTED;
    cfg->held_mask = 0u;
}

void alloc_config_omni8(AllocConfig *cfg, double F_max)
{
    int k, i;
    if (!cfg)
        return;
    memset(cfg, 0, sizeof *cfg);
    cfg->n_wrench = 6;
    cfg->n_motor = 8;
    for (k = 0; k < 6; ++k)
        for (i = 0; i < 8; ++i)
            cfg->A[k * 8 + i] = A_OMNI8_T[i][k];
    cfg->F_max = (F_max > 0.0) ? F_max : 20.0;
    cfg->weight[0] = 1.0;   /* Fx              */
    cfg->weight[1] = 1.0;   /* Fy              */
    cfg->weight[2] = 100.0; /* Fz    (held 0)  */
    cfg->weight[3] = 250.0; /* tau_x (held 0)  */
    cfg->weight[4] = 250.0; /* tau_y (held 0)  */
    cfg->weight[5] = 2.5;   /* tau_z           */
    cfg->mode = ALLOC_MODE_WEIGHTED;
    cfg->held_mask = (1u << 2) | (1u << 3) | (1u << 4);
}

int alloc_config_check(const AllocConfig *cfg)
{
    int k, i;
    if (!cfg)
        return ALLOC_ERR_ARG;
    if (cfg->n_wrench < 1 || cfg->n_wrench > MW || cfg->n_motor < 1 ||
        cfg->n_motor > MM)
        return ALLOC_ERR_ARG;
    if (!(cfg->F_max > 0.0) || !isfinite(cfg->F_max))
        return ALLOC_ERR_ARG;
    if (cfg->mode != ALLOC_MODE_WEIGHTED && cfg->mode != ALLOC_MODE_DIRECTION)
        return ALLOC_ERR_ARG;
    for (k = 0; k < cfg->n_wrench; ++k) {
        if (cfg->mode == ALLOC_MODE_WEIGHTED &&
            (!(cfg->weight[k] > 0.0) || !isfinite(cfg->weight[k])))
            return ALLOC_ERR_ARG;
        for (i = 0; i < cfg->n_motor; ++i)
            if (!isfinite(cfg->A[k * cfg->n_motor + i]))
                return ALLOC_ERR_ARG;
    }
    return ALLOC_OK;
}

/* ------------------------------------------------------------------ */
/* public solver                                                       */
/* ------------------------------------------------------------------ */
static void fail_output(int m, int nm, double *F, double *u_real,
                        int *saturated)
{
    int i;
    for (i = 0; i < nm; ++i)
        F[i] = 0.0;
    if (u_real)
        for (i = 0; i < m; ++i)
            u_real[i] = 0.0;
    if (saturated)
        *saturated = 1;
}

/* The working motors' thrusts Fw (nw, motor idx[i]) into F (all motors, */
/* the others 0) and, when u_real is given, the wrench A F it makes.     */
static void scatter_output(const AllocConfig *cfg, int m, int nw,
                           const int *idx, const double *Fw, double *F,
                           double *u_real)
{
    const int nm = cfg->n_motor;
    int i, k;
    for (i = 0; i < nm; ++i)
        F[i] = 0.0;
    for (i = 0; i < nw; ++i)
        F[idx[i]] = Fw[i];
    if (u_real) {
        for (k = 0; k < m; ++k) {
            double s = 0.0;
            for (i = 0; i < nm; ++i)
                s += cfg->A[k * nm + i] * F[i];
            u_real[k] = s;
        }
    }
}

int alloc_solve_ex(const AllocConfig *cfg, const double *u_cmd,
                   const int *motor_ok, double *F, double *u_real,
                   int *saturated, AllocInfo *info)
{
    double Aw[MW][MM], Fw[MM], ub[MM], target[MW];
    int idx[MM];
    int m, nm, nw = 0, k, i, rc, sat, it1 = 0, it2 = 0, rank = 0;
    double umax = 0.0, scale = 1.0, obj1 = 0.0, tol;

    if (info)
        memset(info, 0, sizeof *info);
    if (!cfg || !u_cmd || !F)
        return ALLOC_ERR_ARG;
    if (alloc_config_check(cfg) != ALLOC_OK) {
        if (cfg->n_motor >= 1 && cfg->n_motor <= MM && cfg->n_wrench >= 1 &&
            cfg->n_wrench <= MW)
            fail_output(cfg->n_wrench, cfg->n_motor, F, u_real, saturated);
        return ALLOC_ERR_ARG;
    }
    m = cfg->n_wrench;
    nm = cfg->n_motor;
    for (k = 0; k < m; ++k) {
        if (!isfinite(u_cmd[k])) {
            fail_output(m, nm, F, u_real, saturated);
            return ALLOC_ERR_INPUT;
        }
        if (fabs(u_cmd[k]) > umax)
            umax = fabs(u_cmd[k]);
    }
    tol = ALLOC_SAT_TOL * (umax > 1.0 ? umax : 1.0);
    for (i = 0; i < nm; ++i) {
        if (motor_ok && !motor_ok[i])
            continue;
        idx[nw] = i;
        ub[nw] = cfg->F_max;
        for (k = 0; k < m; ++k)
            Aw[k][nw] = cfg->A[k * nm + i];
        Fw[nw] = 0.0;
        ++nw;
    }

    if (nw == 0 || umax == 0.0) {
        /* F = 0 is the only (nw = 0) or the min-norm (u = 0) solution */
        for (k = 0; k < m; ++k)
            target[k] = 0.0;
        scale = (umax == 0.0) ? 1.0 : 0.0;
        if (cfg->mode == ALLOC_MODE_WEIGHTED) {
            for (k = 0; k < m; ++k)
                obj1 += cfg->weight[k] * cfg->weight[k] * u_cmd[k] * u_cmd[k];
        } else {
            obj1 = 1.0 - scale;
        }
    } else if (cfg->mode == ALLOC_MODE_WEIGHTED) {
        double C[MW][MM], d[MW] = {0.0};
        signed char st[MM];
        for (k = 0; k < m; ++k) {
            d[k] = cfg->weight[k] * u_cmd[k];
            for (i = 0; i < nw; ++i)
                C[k][i] = cfg->weight[k] * Aw[k][i];
        }
        rc = bvls(m, nw, C, d, ub, Fw, st, &it1);
        if (rc != ALLOC_OK) {
            fail_output(m, nm, F, u_real, saturated);
            return rc;
        }
        for (k = 0; k < m; ++k) {
            double s = 0.0, e;
            for (i = 0; i < nw; ++i)
                s += Aw[k][i] * Fw[i];
            target[k] = s;
            e = cfg->weight[k] * (s - u_cmd[k]);
            obj1 += e * e;
        }
    } else {
        rc = lp_scale(m, nw, Aw, u_cmd, ub, Fw, &scale, &it1);
        if (rc != ALLOC_OK) {
            fail_output(m, nm, F, u_real, saturated);
            return rc;
        }
        for (k = 0; k < m; ++k)
            target[k] = scale * u_cmd[k];
        obj1 = 1.0 - scale;
    }

    sat = 0;
    for (k = 0; k < m; ++k)
        if (fabs(target[k] - u_cmd[k]) > tol)
            sat = 1;
    if (cfg->mode == ALLOC_MODE_WEIGHTED && nw > 0 && umax > 0.0)
        scale = sat ? 0.0 : 1.0;

    if (nw > 0 && umax > 0.0) {
        rc = minnorm_qp(m, nw, Aw, ub, Fw, &it2, &rank);
        if (rc != ALLOC_OK) {
            fail_output(m, nm, F, u_real, saturated);
            return rc;
        }
    }

    scatter_output(cfg, m, nw, idx, Fw, F, u_real);
    if (saturated)
        *saturated = sat;
    if (info) {
        info->iter_stage1 = it1;
        info->iter_stage2 = it2;
        info->scale = scale;
        info->obj_stage1 = obj1;
        info->n_working = nw;
        info->rank = rank;
    }
    return ALLOC_OK;
}

int alloc_solve(const AllocConfig *cfg, const double *u_cmd,
                const int *motor_ok, double *F, double *u_real,
                int *saturated)
{
    return alloc_solve_ex(cfg, u_cmd, motor_ok, F, u_real, saturated, NULL);
}

/* ------------------------------------------------------------------ */
/* warm start (mode 0): verify a guessed bound state by the KKT         */
/* conditions of both stages; the cold start above is the fallback.     */
/* ------------------------------------------------------------------ */
#define WARM_MARGIN 1e-9 /* strictness of the KKT tests, relative         */
#define WARM_TRIES 4     /* active-set corrections before the cold start   */
#define WARM_RANK 1e-6   /* |R_kk| below this (relative): cold start       */
#define WARM_ZERO_GRAD 1e-13 /* stage-1 gradient taken as 0 (cold: 1e-12)  */
#define WARM_EDGE 1e-6  /* a free thrust this near a bound (relative): cold */
#define WARM_SPAN 1e-9   /* column in the span of the free ones, relative */

/* One candidate: working motors with st == 0 free, the others at their
 * bound (-1: 0, +1: ub).  The free thrusts are the minimum-norm least-
 * squares solution of W A_S F_S = W (u - A_B F_B): with W A_S of full row
 * rank ("attainable" case) the exact min-norm solution, with full column
 * rank ("saturated" case) the unique weighted least-squares one.  Returns
 * 1 when the candidate passes every test (then Fw is the solution), else
 * 0 with *flip = the working motor whose state should change to
 * *flip_to, or *flip = -1 (no clear violation: cold start). */
static int warm_candidate(int m, int nw, double Aw[MW][MM], const double *wt,
                          const double *u, double ub, const signed char *st,
                          double *Fw, int *sat_out, int *flip,
                          signed char *flip_to)
{
    double M[MM * MW], beta[MW], rdiag[MW], d[MW], y[MW], z[MM], lam[MW];
    double cn[MM], cmax = 0.0, dnorm = 0.0, xs = 0.0, tol, umax = 0.0;
    const double mp = WARM_MARGIN * (1.0 + ub);
    double worst = 0.0, eres = 0.0;
    int S[MM], ns = 0, i, j, k, q, attainable, fail = 0, zero_resid;

    *flip = -1;
    for (j = 0; j < nw; ++j) {
        double s = 0.0;
        for (k = 0; k < m; ++k)
            s += wt[k] * wt[k] * Aw[k][j] * Aw[k][j];
        cn[j] = sqrt(s);
        if (cn[j] > cmax)
            cmax = cn[j];
        if (st[j] == 0)
            S[ns++] = j;
        Fw[j] = (st[j] > 0) ? ub : 0.0;
    }
    for (k = 0; k < m; ++k) {
        double s = u[k];
        for (j = 0; j < nw; ++j)
            if (st[j] > 0)
                s -= Aw[k][j] * ub;
        d[k] = wt[k] * s;
        dnorm += wt[k] * wt[k] * u[k] * u[k];
        if (fabs(u[k]) > umax)
            umax = fabs(u[k]);
    }
    dnorm = sqrt(dnorm);
    tol = ALLOC_SAT_TOL * (umax > 1.0 ? umax : 1.0);
    attainable = ns >= m;
    if (attainable) {
        /* QR of (W A_S)^T (ns x m): x = Q R^-T d, multipliers R^-1 R^-T d */
        for (k = 0; k < m; ++k)
            for (i = 0; i < ns; ++i)
                M[(size_t)k * ns + i] = wt[k] * Aw[k][S[i]];
        house_qr(ns, m, M, beta, rdiag);
        for (k = 0; k < m; ++k)
            if (!(fabs(rdiag[k]) > WARM_RANK * cmax))
                attainable = -1;
        if (attainable < 0) {
            if (ns > m)
                return 0; /* rank-deficient free set: cold start */
            attainable = 0;
        }
    }
    if (attainable) {
        for (k = 0; k < m; ++k) {
            double s = d[k];
            for (q = 0; q < k; ++q)
                s -= M[(size_t)k * ns + q] * y[q];
            y[k] = s / rdiag[k];
        }
        for (i = 0; i < ns; ++i)
            z[i] = (i < m) ? y[i] : 0.0;
        house_apply(ns, m, M, beta, z, 0);
        for (i = 0; i < ns; ++i)
            Fw[S[i]] = z[i];
        for (k = m - 1; k >= 0; --k) {
            double s = y[k];
            for (q = k + 1; q < m; ++q)
                s -= M[(size_t)q * ns + k] * lam[q];
            lam[k] = s / rdiag[k];
        }
        for (k = 0; k < m; ++k)
            lam[k] *= wt[k]; /* F_S = A_S^T lam */
    } else {
        /* QR of W A_S (m x ns): x = R^-1 Q^T d, residual e = d - W A_S x */
        for (i = 0; i < ns; ++i)
            for (k = 0; k < m; ++k)
                M[(size_t)i * m + k] = wt[k] * Aw[k][S[i]];
        house_qr(m, ns, M, beta, rdiag);
        for (i = 0; i < ns; ++i)
            if (!(fabs(rdiag[i]) > WARM_RANK * cmax))
                return 0;
        for (k = 0; k < m; ++k)
            y[k] = d[k];
        house_apply(m, ns, M, beta, y, 1);
        for (i = ns - 1; i >= 0; --i) {
            double s = y[i];
            for (q = i + 1; q < ns; ++q)
                s -= M[(size_t)q * m + i] * z[q];
            z[i] = s / rdiag[i];
        }
        for (i = 0; i < ns; ++i)
            Fw[S[i]] = z[i];
        for (k = 0; k < m; ++k) { /* lam = W e: the stage-1 gradient is A^T W lam */
            double s = d[k];
            for (i = 0; i < ns; ++i)
                s -= wt[k] * Aw[k][S[i]] * z[i];
            lam[k] = wt[k] * s;
        }
    }
    /* primal: free thrusts strictly inside the box */
    for (i = 0; i < ns; ++i) {
        const double x = Fw[S[i]];
        const double v = (x < 0.0) ? -x : (x > ub ? x - ub : 0.0);
        if (!(x > mp && x < ub - mp))
            fail = 1;
        if (v > worst) {
            worst = v;
            *flip = S[i];
            *flip_to = (x < 0.0) ? -1 : 1;
        }
    }
    if (fail)
        return 0;
    for (j = 0; j < nw; ++j)
        xs += cn[j] * Fw[j];
    /* the saturated flag must be unambiguous: residual e <= tol / 2 (the
     * command is attained; with fewer free motors than rows too, when the
     * working columns do not span all rows) or >= 2 tol */
    for (k = 0; k < m; ++k) {
        double s = 0.0;
        for (j = 0; j < nw; ++j)
            s += Aw[k][j] * Fw[j];
        if (fabs(s - u[k]) > eres)
            eres = fabs(s - u[k]);
    }
    if (!(eres <= 0.5 * tol) && !(eres > 2.0 * tol))
        return 0;
    if (attainable && !(eres <= 0.5 * tol))
        return 0;
    zero_resid = !attainable && eres <= 0.5 * tol;
    *sat_out = !(eres <= 0.5 * tol);
    /* dual.  Attainable: stage-2 multipliers z_j = A_j^T lam <= 0 at 0 and
     * >= ub at ub.  Saturated: stage-1 gradient g_j = A_j^T W^2 (u - A F)
     * < 0 at 0 and > 0 at ub, strictly (then the bound holds in every
     * stage-1 optimum); a bound with g_j = 0 (below the cold start's own
     * threshold) is kept by stage 2 instead: its column must lie in the
     * span of the free ones and its stage-2 multiplier z_j = A_j^T lam2,
     * A_S^T lam2 = F_S (lam2 = W Q1 R^-T F_S), must have the right sign
     * strictly.  With the command attained by fewer free motors than rows
     * (zero residual, stage 1 trivial) every bound takes that stage-2 test.
     * Clear violations are flipped, stage 1's first. */
    {
        const double hi = attainable ? ub : 0.0;
        const double md = attainable ? mp : WARM_MARGIN * cmax * (dnorm + xs);
        const double md0 = WARM_ZERO_GRAD * cmax * (dnorm + xs);
        double worst2 = 0.0, mu[MW];
        int flip2 = -1, have_mu = 0;
        for (j = 0; j < nw; ++j) {
            double g = 0.0, v;
            if (st[j] == 0)
                continue;
            if (!zero_resid) {
                for (k = 0; k < m; ++k)
                    g += Aw[k][j] * lam[k];
                v = (st[j] < 0) ? g : hi - g; /* > 0: releasing helps */
                if (v > worst) {
                    worst = v;
                    *flip = j;
                    *flip_to = 0;
                }
                if (v < -md)
                    continue;
                if (attainable || !(fabs(v) <= md0)) {
                    fail = 1;
                    continue;
                }
            }
            /* saturated, zero stage-1 gradient: the stage-2 test */
            {
                double c[MW], tail = 0.0, z2 = 0.0;
                if (!have_mu) {
                    for (i = 0; i < ns; ++i) { /* R^T mu = F_S */
                        double sacc = Fw[S[i]];
                        for (q = 0; q < i; ++q)
                            sacc -= M[(size_t)i * m + q] * mu[q];
                        mu[i] = sacc / rdiag[i];
                    }
                    have_mu = 1;
                }
                for (k = 0; k < m; ++k)
                    c[k] = wt[k] * Aw[k][j];
                house_apply(m, ns, M, beta, c, 1);
                for (k = ns; k < m; ++k)
                    tail += c[k] * c[k];
                if (!(sqrt(tail) <= WARM_SPAN * cn[j])) {
                    fail = 1;
                    continue;
                }
                for (i = 0; i < ns; ++i)
                    z2 += c[i] * mu[i];
                v = (st[j] < 0) ? z2 : ub - z2;
                if (v > worst2) {
                    worst2 = v;
                    flip2 = j;
                }
                if (!(v < -mp))
                    fail = 1;
            }
        }
        if (*flip < 0 && flip2 >= 0) {
            *flip = flip2;
            *flip_to = 0;
        }
        if (fail)
            return 0;
    }
    return 1;
}

int alloc_solve_warm(const AllocConfig *cfg, const double *u_cmd,
                     const int *motor_ok, int *state, double *F,
                     double *u_real, int *saturated, int *warm)
{
    double Aw[MW][MM], Fw[MM];
    signed char st[MM];
    int idx[MM], m, nm, nw = 0, k, i, rc, sat = 1, tries, ok = 0, guess = 1;
    double umax = 0.0;

    if (warm)
        *warm = 0;
    if (!cfg || !u_cmd || !F || !state)
        return ALLOC_ERR_ARG;
    if (alloc_config_check(cfg) != ALLOC_OK)
        return alloc_solve(cfg, u_cmd, motor_ok, F, u_real, saturated);
    m = cfg->n_wrench;
    nm = cfg->n_motor;
    for (k = 0; k < m; ++k) {
        if (!isfinite(u_cmd[k]))
            guess = 0;
        else if (fabs(u_cmd[k]) > umax)
            umax = fabs(u_cmd[k]);
    }
    for (i = 0; i < nm; ++i) {
        if (motor_ok && !motor_ok[i])
            continue;
        if (state[i] < -1 || state[i] > 1)
            guess = 0;
        idx[nw] = i;
        st[nw] = (signed char)state[i];
        for (k = 0; k < m; ++k)
            Aw[k][nw] = cfg->A[k * nm + i];
        ++nw;
    }
    if (guess && cfg->mode == ALLOC_MODE_WEIGHTED && nw > 0 && umax > 0.0) {
        for (tries = 0; tries <= WARM_TRIES && !ok; ++tries) {
            int flip;
            signed char to = 0;
            ok = warm_candidate(m, nw, Aw, cfg->weight, u_cmd, cfg->F_max, st,
                                Fw, &sat, &flip, &to);
            if (!ok && flip < 0)
                break;
            if (!ok)
                st[flip] = to;
        }
    }
    /* A command the warm candidate attains with a free thrust at the edge of
     * the box lies at the edge of the attainable set, where the cold solver's
     * own tolerance decides whether it saturates: the cold solver answers, so
     * the saturated flag and the thrusts never depend on warm_start or on the
     * run's history. */
    if (ok && !sat) {
        const double edge = WARM_EDGE * (1.0 + cfg->F_max);
        for (i = 0; i < nw; ++i)
            if (st[i] == 0 && (Fw[i] < edge || Fw[i] > cfg->F_max - edge))
                ok = 0;
    }
    if (ok) {
        scatter_output(cfg, m, nw, idx, Fw, F, u_real);
        if (saturated)
            *saturated = sat;
        if (warm)
            *warm = 1;
    } else {
        rc = alloc_solve(cfg, u_cmd, motor_ok, F, u_real, saturated);
        if (rc != ALLOC_OK) {
            for (i = 0; i < nm; ++i)
                state[i] = ALLOC_STATE_UNKNOWN;
            return rc;
        }
    }
    for (i = 0; i < nm; ++i)
        state[i] = (F[i] <= 0.0) ? -1 : (F[i] >= cfg->F_max ? 1 : 0);
    return ALLOC_OK;
}

/* ------------------------------------------------------------------ */
/* positive spanning of the commanded wrench space                      */
/* ------------------------------------------------------------------ */
int alloc_span_ok(const AllocConfig *cfg, const int *motor_ok)
{
    double Aw[MW][MM], ub[MM], x[MM], d[MW];
    signed char st[MM];
    int m, nm, nw = 0, k, i, sgn, it;

    if (alloc_config_check(cfg) != ALLOC_OK)
        return ALLOC_ERR_ARG;
    m = cfg->n_wrench;
    nm = cfg->n_motor;
    for (i = 0; i < nm; ++i) {
        if (motor_ok && !motor_ok[i])
            continue;
        for (k = 0; k < m; ++k)
            Aw[k][nw] = cfg->A[k * nm + i];
        ub[nw] = INFINITY;
        ++nw;
    }
    for (k = 0; k < m; ++k) {
        if (cfg->held_mask & (1u << k))
            continue;
        for (sgn = -1; sgn <= 1; sgn += 2) {
            double res = 0.0;
            int q, rc;
            if (nw == 0)
                return 0;
            for (q = 0; q < m; ++q)
                d[q] = (q == k) ? (double)sgn : 0.0;
            rc = bvls(m, nw, Aw, d, ub, x, st, &it);
            if (rc != ALLOC_OK)
                return rc;
            for (q = 0; q < m; ++q) {
                double s = -d[q];
                for (i = 0; i < nw; ++i)
                    s += Aw[q][i] * x[i];
                res += s * s;
            }
            if (sqrt(res) > TOL_CONE)
                return 0;
        }
    }
    return 1;
}

/* ------------------------------------------------------------------ */
/* motor command polynomial, eq. (9)                                    */
/* ------------------------------------------------------------------ */
static double horner(const double *c, int deg, double x)
{
    double s = c[0];
    int i;
    for (i = 1; i <= deg; ++i)
        s = s * x + c[i];
    return s;
}

/* derivative coefficients (cubic, highest first) */
static void poly_deriv(const double p[5], double q[4])
{
    q[0] = 4.0 * p[0];
    q[1] = 3.0 * p[1];
    q[2] = 2.0 * p[2];
    q[3] = p[3];
}

/* sorted positive stationary points of the cubic q: roots of q' */
static int cubic_crit(const double q[4], double c[2])
{
    double a = 3.0 * q[0], b = 2.0 * q[1], cc = q[2];
    double r[2];
    int n = 0, i, k = 0;
    if (a == 0.0) {
        if (b != 0.0)
            r[n++] = -cc / b;
    } else {
        double disc = b * b - 4.0 * a * cc;
        if (disc >= 0.0) {
            double sq = sqrt(disc);
            double qq = -0.5 * (b + (b >= 0.0 ? sq : -sq));
            r[n++] = qq / a;
            if (qq != 0.0)
                r[n++] = cc / qq;
        }
    }
    for (i = 0; i < n; ++i)
        if (r[i] > 0.0 && isfinite(r[i]))
            c[k++] = r[i];
    if (k == 2 && c[0] > c[1]) {
        double tmp = c[0];
        c[0] = c[1];
        c[1] = tmp;
    }
    return k;
}

/* Is the slope of the quartic poly positive on [0, F]?  The cubic slope  */
/* q can only change sign at F or at a local minimum of q inside (0, F). */
static int slope_positive(const double poly[5], double F)
{
    double q[4], c[2];
    int nc, i, mono;
    poly_deriv(poly, q);
    mono = horner(q, 3, 0.0) > 0.0 && horner(q, 3, F) > 0.0;
    nc = cubic_crit(q, c);
    for (i = 0; i < nc && mono; ++i)
        if (c[i] < F && !(horner(q, 3, c[i]) > 0.0))
            mono = 0;
    return mono;
}

double motor_poly_peak(const double poly[5])
{
    double q[4], c[2], lo = 0.0, hi;
    int nc, seg, i, lead = -1;

    if (!poly)
        return 0.0;
    poly_deriv(poly, q);
    if (!(horner(q, 3, 0.0) > 0.0))
        return 0.0;
    nc = cubic_crit(q, c);
    for (seg = 0; seg <= nc; ++seg) {
        if (seg < nc) {
            hi = c[seg];
        } else {
            /* unbounded last segment: q -> -inf only if leading coef < 0 */
            double bound = 0.0;
            for (i = 0; i < 4; ++i)
                if (q[i] != 0.0) {
                    lead = i;
                    break;
                }
            if (lead < 0 || lead == 3 || q[lead] > 0.0)
                return INFINITY;
            for (i = lead + 1; i < 4; ++i)
                if (fabs(q[i] / q[lead]) > bound)
                    bound = fabs(q[i] / q[lead]);
            hi = 1.0 + bound; /* Cauchy bound: all roots are below */
            if (hi < lo)
                hi = lo + 1.0;
        }
        if (!(horner(q, 3, hi) > 0.0)) {
            /* q(lo) > 0 >= q(hi), q monotone on [lo, hi]: bisect */
            for (i = 0; i < 200; ++i) {
                double mid = 0.5 * (lo + hi);
                if (mid <= lo || mid >= hi)
                    break;
                if (horner(q, 3, mid) > 0.0)
                    lo = mid;
                else
                    hi = mid;
            }
            return lo;
        }
        lo = hi;
    }
    return INFINITY;
}

double motor_omega(const double poly[5], double F, int *clamped)
{
    int cl = 0;
    double Fc = F;
    if (!poly) {
        if (clamped)
            *clamped = 1;
        return 0.0;
    }
    if (!(F >= 0.0)) { /* negative or NaN */
        Fc = 0.0;
        cl = 1;
    } else {
        /* fast path: no clamp where the slope stays positive on [0, F] */
        if (!slope_positive(poly, F)) {
            double pk = motor_poly_peak(poly);
            if (F > pk) {
                Fc = pk;
                cl = 1;
            }
        }
    }
    if (clamped)
        *clamped = cl;
    return horner(poly, 4, Fc);
}

double motor_omega_peak(const double poly[5], double F_peak, double F,
                        int *clamped)
{
    int mono;
    if (!poly || !(F >= 0.0))
        return motor_omega(poly, F, clamped);
    if (F <= F_peak) {
        /* motor_omega's monotone test may only fail where F > F_peak */
        if (clamped)
            *clamped = 0;
        return horner(poly, 4, F);
    }
    /* motor_omega's test, then its clamp with the peak given */
    mono = slope_positive(poly, F);
    if (clamped)
        *clamped = !mono;
    return horner(poly, 4, mono ? F : F_peak);
}
