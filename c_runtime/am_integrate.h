/* am_integrate.h - fixed-step classical Runge-Kutta (RK4) for the plant simulator (hand-written).
 * No allocation, no globals: the derivative is a callback with a caller-owned context.
 */
#ifndef AM_INTEGRATE_H
#define AM_INTEGRATE_H

#include "am_common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define AM_INTEGRATE_MAX_STATE 32

/* x_dot = f(x): writes dx[n] from x[n]; returns an am_status. */
typedef int (*am_derivative_fn)(void *context, const am_real *x, am_real *dx);

/* One RK4 step of length dt, x updated in place (n <= AM_INTEGRATE_MAX_STATE). On error
 * (a status from f, or a non-finite result) x is unchanged and the status is returned. */
int am_rk4_step(int n, am_derivative_fn f, void *context, am_real *x, am_real dt);

#ifdef __cplusplus
}
#endif

#endif /* AM_INTEGRATE_H */
