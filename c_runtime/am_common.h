/* am_common.h - part of amgen's hand-written C runtime.
 *
 * The scalar type and status codes shared by c_runtime/ and by every generated robot.
 * Compile with -DAM_USE_FLOAT for single precision (microcontrollers without a double FPU);
 * the default is double.
 */
#ifndef AM_COMMON_H
#define AM_COMMON_H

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

#endif /* AM_COMMON_H */
