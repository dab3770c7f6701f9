/* am_linalg.c - see am_linalg.h. C99, only <math.h>. */
#include "am_linalg.h"

#include <math.h>

#ifdef AM_USE_FLOAT
#define AM_SQRT sqrtf
#else
#define AM_SQRT sqrt
#endif

static int cholesky_factor(int n, am_real *A)
{
    int i, j, k;
    for (j = 0; j < n; ++j) {
        am_real d = A[j * n + j];
        for (k = 0; k < j; ++k) {
            d -= A[j * n + k] * A[j * n + k];
        }
        if (!isfinite(d)) {
            return AM_ERR_NONFINITE;
        }
        if (!(d > 0)) {
            return AM_ERR_SINGULAR;
        }
        d = AM_SQRT(d);
        A[j * n + j] = d;
        for (i = j + 1; i < n; ++i) {
            am_real s = A[i * n + j];
            for (k = 0; k < j; ++k) {
                s -= A[i * n + k] * A[j * n + k];
            }
            A[i * n + j] = s / d;
        }
    }
    return AM_OK;
}

int am_cholesky_solve(int n, am_real *A, am_real *b)
{
    am_real y[AM_LINALG_MAX_N];
    int i, k, status;
    if (A == 0 || b == 0 || n < 1 || n > AM_LINALG_MAX_N) {
        return AM_ERR_ARGUMENT;
    }
    status = cholesky_factor(n, A);
    if (status != AM_OK) {
        return status;
    }
    for (i = 0; i < n; ++i) { /* L y = b */
        am_real s = b[i];
        for (k = 0; k < i; ++k) {
            s -= A[i * n + k] * y[k];
        }
        y[i] = s / A[i * n + i];
    }
    for (i = n - 1; i >= 0; --i) { /* L^T x = y */
        am_real s = y[i];
        for (k = i + 1; k < n; ++k) {
            s -= A[k * n + i] * y[k];
        }
        y[i] = s / A[i * n + i];
    }
    for (i = 0; i < n; ++i) {
        if (!isfinite(y[i])) {
            return AM_ERR_NONFINITE;
        }
    }
    for (i = 0; i < n; ++i) {
        b[i] = y[i];
    }
    return AM_OK;
}
