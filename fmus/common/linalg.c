/* Cholesky factorization and solves (see linalg.h). */
#include <math.h>

#include "linalg.h"

int linalg_cholesky_factor(int n, double *A)
{
    int i, j, k;
    for (j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (k = 0; k < j; k++) d -= A[j * n + k] * A[j * n + k];
        if (!(d > 0.0)) return j + 1;
        d = sqrt(d);
        A[j * n + j] = d;
        for (i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (k = 0; k < j; k++) s -= A[i * n + k] * A[j * n + k];
            A[i * n + j] = s / d;
        }
    }
    return 0;
}

void linalg_cholesky_backsolve(int n, const double *L, double *b)
{
    int i, k;
    for (i = 0; i < n; i++) {           /* L y = b */
        double s = b[i];
        for (k = 0; k < i; k++) s -= L[i * n + k] * b[k];
        b[i] = s / L[i * n + i];
    }
    for (i = n - 1; i >= 0; i--) {      /* L^T x = y */
        double s = b[i];
        for (k = i + 1; k < n; k++) s -= L[k * n + i] * b[k];
        b[i] = s / L[i * n + i];
    }
}

int linalg_cholesky_solve(int n, double *A, double *b)
{
    int rc = linalg_cholesky_factor(n, A);
    if (rc != 0) return rc;
    linalg_cholesky_backsolve(n, A, b);
    return 0;
}
