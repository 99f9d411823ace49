/* Small dense linear algebra shared by the FMUs (row-major, no allocation). */
#ifndef FMU_LINALG_H
#define FMU_LINALG_H

/* Cholesky factor A = L L^T of a symmetric positive definite n x n matrix (row-major), in
 * place: L is written to the lower triangle (the strict upper triangle is left as it was).
 * Returns 0, or the 1-based index of the first non-positive pivot. */
int linalg_cholesky_factor(int n, double *A);

/* Solve L L^T x = b with the factor from linalg_cholesky_factor; b is overwritten by x. */
void linalg_cholesky_backsolve(int n, const double *L, double *b);

/* Solve A x = b for a symmetric positive definite n x n matrix A (row-major) by Cholesky.
 * A is overwritten by its factor, b by the solution. Returns 0, or the 1-based index of the
 * first non-positive pivot. */
int linalg_cholesky_solve(int n, double *A, double *b);

#endif /* FMU_LINALG_H */
