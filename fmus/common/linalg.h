/* Small dense linear algebra shared by the FMUs (row-major, no allocation). */
#ifndef FMU_LINALG_H
#define FMU_LINALG_H

/* Solve A x = b for a symmetric positive definite n x n matrix A (row-major) by Cholesky.
 * A is overwritten by its factor, b by the solution. Returns 0, or the 1-based index of the
 * first non-positive pivot. */
int linalg_cholesky_solve(int n, double *A, double *b);

#endif /* FMU_LINALG_H */
