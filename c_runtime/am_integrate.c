/* am_integrate.c - see am_integrate.h. C99, only <math.h>. */
#include "am_integrate.h"

#include <math.h>

/* y = x + h * k */
static void axpy(int n, const am_real *x, am_real h, const am_real *k, am_real *y)
{
    int i;
    for (i = 0; i < n; ++i) {
        y[i] = x[i] + h * k[i];
    }
}

int am_rk4_step(int n, am_derivative_fn f, void *context, am_real *x, am_real dt)
{
    am_real k1[AM_INTEGRATE_MAX_STATE], k2[AM_INTEGRATE_MAX_STATE], k3[AM_INTEGRATE_MAX_STATE];
    am_real k4[AM_INTEGRATE_MAX_STATE], y[AM_INTEGRATE_MAX_STATE];
    const am_real half = dt / AM_REAL(2.0), sixth = dt / AM_REAL(6.0);
    int i, status;
    if (f == 0 || x == 0 || n < 1 || n > AM_INTEGRATE_MAX_STATE) {
        return AM_ERR_ARGUMENT;
    }
    if ((status = f(context, x, k1)) != AM_OK) {
        return status;
    }
    axpy(n, x, half, k1, y);
    if ((status = f(context, y, k2)) != AM_OK) {
        return status;
    }
    axpy(n, x, half, k2, y);
    if ((status = f(context, y, k3)) != AM_OK) {
        return status;
    }
    axpy(n, x, dt, k3, y);
    if ((status = f(context, y, k4)) != AM_OK) {
        return status;
    }
    for (i = 0; i < n; ++i) {
        y[i] = x[i] + sixth * (k1[i] + AM_REAL(2.0) * k2[i] + AM_REAL(2.0) * k3[i] + k4[i]);
        if (!isfinite(y[i])) {
            return AM_ERR_NONFINITE;
        }
    }
    for (i = 0; i < n; ++i) {
        x[i] = y[i];
    }
    return AM_OK;
}
