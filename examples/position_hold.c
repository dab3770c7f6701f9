/* position_hold.c - the whole cascade in C, as flight firmware would run it (hand-written example).
 *
 * The paper's Table 4 from q4(t0): kinematic controller (eq. 63), dynamic compensation (eq. 78),
 * saturation at the platform and servo limits, and the plant simulator in place of the vehicle.
 * No allocation, no globals. Prints the final end-effector pose and its error; the test suite
 * checks it against `amgen simulate paper-position-4 --backend c`.
 * Build: cmake -S . -B build/cmake && cmake --build build/cmake --target am_example_position_hold
 */
#include <math.h>
#include <stdio.h>

#include "am_paper_control.h"

int main(void)
{
    const am_real pi = AM_REAL(3.141592653589793);
    am_paper_params params = AM_PAPER_DEFAULT_PARAMS;
    am_paper_prepared pp;
    am_paper_kinematic_gains kin = {{AM_REAL(0.5), AM_REAL(0.5), AM_REAL(0.1), AM_REAL(0.1)},
                                    {AM_REAL(1.0), AM_REAL(1.0), AM_REAL(1.0), AM_REAL(1.0)},
                                    {0, 0, 0, 0, AM_REAL(1.5), AM_REAL(1.75), AM_REAL(1.75)},
                                    {0, -pi / 3, 3 * pi / 4},
                                    0};
    am_paper_compensation_gains comp = {{AM_REAL(0.85), AM_REAL(0.85), AM_REAL(0.8), AM_REAL(0.64),
                                         AM_REAL(0.8), AM_REAL(0.8), AM_REAL(0.8)},
                                        {1, 1, 1, 1, 1, 1, 1},
                                        AM_REAL(0.1),
                                        0};
    am_paper_compensation_state state = {{0}, {0}, 0};
    const am_real lower[AM_PAPER_NQ] = {-18, -18, -3, AM_REAL(-2.618), AM_REAL(-4.71), AM_REAL(-4.71), AM_REAL(-4.71)};
    const am_real upper[AM_PAPER_NQ] = {18, 18, 5, AM_REAL(2.618), AM_REAL(4.71), AM_REAL(4.71), AM_REAL(4.71)};
    const am_real xi_d[AM_PAPER_NXI] = {2, 3, 2, AM_REAL(0.5)}, v_d[AM_PAPER_NXI] = {0, 0, 0, 0};
    const am_real zero[AM_PAPER_NQ] = {0};
    am_real q[AM_PAPER_NQ] = {14, -7, 3, pi / 3, -pi / 4, 0, pi / 3}, mu[AM_PAPER_NQ] = {0};
    am_real mu_K[AM_PAPER_NQ], mu_D[AM_PAPER_NQ], mu_ref[AM_PAPER_NQ], xi[AM_PAPER_NXI];
    int k, status = am_paper_prepare(&params, &pp);
    for (k = 0; k < 3000 && status == AM_OK; ++k) { /* 300 s at T0 = 0.1 s */
        status = am_paper_kinematic_control(&pp, &kin, q, xi_d, v_d, mu_K, 0);
        if (status == AM_OK) {
            status = am_paper_dynamic_compensation(&pp, &comp, &state, q, mu, mu_K, mu_D);
        }
        if (status == AM_OK && am_paper_saturate(lower, upper, mu_D, mu_ref) < 0) {
            status = AM_ERR_NONFINITE;
        }
        if (status == AM_OK) {
            status = am_paper_plant_step(&pp, mu_ref, zero, comp.T0, 10, q, mu);
        }
    }
    if (status != AM_OK) {
        fprintf(stderr, "position_hold: status %d at step %d\n", status, k);
        return 1;
    }
    am_paper_task_pose(q, &pp, xi);
    printf("%.17g %.17g %.17g %.17g\n", (double)xi[0], (double)xi[1], (double)xi[2], (double)xi[3]);
    printf("position error %.3e m\n", sqrt((double)((xi[0] - xi_d[0]) * (xi[0] - xi_d[0]) + (xi[1] - xi_d[1]) * (xi[1] - xi_d[1])
                                           + (xi[2] - xi_d[2]) * (xi[2] - xi_d[2]))));
    return 0;
}
