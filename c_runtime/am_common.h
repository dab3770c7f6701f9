/* am_common.h - part of amgen's hand-written C runtime.
 *
 * The scalar type, status codes and finiteness check shared by c_runtime/ and by every
 * generated robot.
 * Compile with -DAM_USE_FLOAT for single precision (microcontrollers without a double FPU);
 * the default is double.
 */
#ifndef AM_COMMON_H
#define AM_COMMON_H

#include <math.h>

#ifdef AM_USE_FLOAT
typedef float am_real;
#define AM_REAL(x) x##f /* a literal of type am_real: AM_REAL(0.5) */
#else
typedef double am_real;
#define AM_REAL(x) x
#endif

/* Status codes returned by functions that validate their input. */
enum am_status {
    AM_OK = 0,
    AM_ERR_NONFINITE = 1, /* an input is NaN or infinite */
    AM_ERR_DOMAIN = 2,    /* an input is finite but out of its range (e.g. a mass <= 0) */
    AM_ERR_SINGULAR = 3,  /* a matrix that must be invertible is not (numerically) */
    AM_ERR_ARGUMENT = 4   /* a required pointer is NULL or a size is invalid */
};

/* 1 if v[0 .. n-1] are all finite (no NaN, no infinity), else 0: the input check of the
 * generated controllers, reference and plant. */
static inline int am_all_finite(const am_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

#endif /* AM_COMMON_H */
