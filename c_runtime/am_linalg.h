/* am_linalg.h - fixed-size dense linear algebra for amgen's controllers and plant (hand-written).
 *
 * Small symmetric positive definite systems (n <= AM_LINALG_MAX_N): the 4x4 J J^T of the
 * pseudo-inverse (eq. 60). (The plant's n x n Gp M is solved by the generated, structure-aware
 * am_<robot>_forward_dynamics instead.) No allocation, no globals; matrices
 * row-major, A[i * n + j].
 */
#ifndef AM_LINALG_H
#define AM_LINALG_H

#include "am_common.h"

#ifdef __cplusplus
extern "C" {
#endif

#define AM_LINALG_MAX_N 16

/* Solve A x = b for symmetric positive definite A (n x n) by Cholesky, A = L L^T.
 * A is overwritten by L (lower triangle), b by x. Returns AM_OK, AM_ERR_ARGUMENT (n out of
 * range, NULL), AM_ERR_NONFINITE (a non-finite entry) or AM_ERR_SINGULAR (a pivot <= 0: A is not
 * numerically positive definite); on error b is unchanged. */
int am_cholesky_solve(int n, am_real *A, am_real *b);

#ifdef __cplusplus
}
#endif

#endif /* AM_LINALG_H */
