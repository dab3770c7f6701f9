/* am_lanes.h - part of amgen's hand-written C runtime.
 *
 * AM_LANES doubles side by side (GNU C vector extensions, gcc and clang), for simulating
 * AM_LANES closed loops at once on the host: the plant of amgen montecarlo
 * (generated/c/am_<robot>_lanes.h, am_<scenario>_simulate_lanes). Host simulation only: flight
 * firmware never includes this file, and nothing here is used in single precision.
 *
 * Every operation is lane-wise, so a lane's result depends on its own inputs only, never on the
 * other lanes or on how many are in use. +, -, *, / are IEEE-754 lane by lane (what the scalar
 * code computes); sin and cos are not libm's: am_lanes_sin/cos reduce by pi/2 in three parts
 * (Cody-Waite, fdlibm's constants) and evaluate fdlibm's kernel polynomials, within about 1 ulp
 * of the correctly rounded value for |x| <= AM_LANES_TRIG_LIMIT; a lane outside (or not finite)
 * gets libm's value. tests/test_lanes.py measures the difference to libm.
 */
#ifndef AM_LANES_H
#define AM_LANES_H

#include <math.h>

#include "am_common.h"

#define AM_LANES 4
typedef double am_lanes __attribute__((vector_size(AM_LANES * sizeof(double))));
typedef long long am_lanes_mask __attribute__((vector_size(AM_LANES * sizeof(long long))));
typedef unsigned long long am_lanes_bits __attribute__((vector_size(AM_LANES * sizeof(long long))));

/* Inlined into their caller, so that a caller compiled for a wider instruction set (the
 * target_clones of am_<scenario>_simulate_lanes) compiles them for it too. No vector crosses a
 * call, hence no ABI question for gcc to warn about. */
#define AM_LANES_INLINE static inline __attribute__((always_inline))
#if defined(__clang__)
#if __has_warning("-Wpsabi")
#pragma clang diagnostic ignored "-Wpsabi"
#endif
#elif defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif

/* k = round(x 2/pi) is exact below 2^19 (x pio2_1 has at most 53 bits), so the reduction
 * r = x - k pi/2 loses nothing to the first part. */
#define AM_LANES_TRIG_LIMIT 823549.0

AM_LANES_INLINE am_lanes am_lanes_broadcast(double v)
{
    am_lanes out = { v, v, v, v };
    return out;
}

/* All-ones in lane i where a[i] is finite (NaN and +-inf give zero). */
AM_LANES_INLINE am_lanes_mask am_lanes_finite(am_lanes a)
{
    return (a - a) == am_lanes_broadcast(0.0);
}

AM_LANES_INLINE am_lanes am_lanes_select(am_lanes_mask m, am_lanes yes, am_lanes no)
{
    return (am_lanes)(((am_lanes_mask)yes & m) | ((am_lanes_mask)no & ~m));
}

/* sin (cosine = 0) or cos (cosine = 1) of every lane. Inlined with the same x, the two calls
 * share the reduction and both polynomials after common-subexpression elimination. */
AM_LANES_INLINE am_lanes am_lanes_trig(am_lanes x, int cosine)
{
    const double invpio2 = 6.36619772367581382433e-01, pio2_1 = 1.57079632673412561417e+00,
                 pio2_2 = 6.07710050630396597660e-11, pio2_3 = 2.02226624871116645580e-21;
    const double round = 6755399441055744.0; /* 1.5 2^52: adding it rounds to an integer */
    const double S1 = -1.66666666666666324348e-01, S2 = 8.33333333332248946124e-03,
                 S3 = -1.98412698298579493134e-04, S4 = 2.75573137070700676789e-06,
                 S5 = -2.50507602534068634195e-08, S6 = 1.58969099521155010221e-10;
    const double C1 = 4.16666666666666019037e-02, C2 = -1.38888888888741095749e-03,
                 C3 = 2.48015872894767294178e-05, C4 = -2.75573143513906633035e-07,
                 C5 = 2.08757232129817482790e-09, C6 = -1.13596475577881948265e-11;
    const am_lanes_mask inside = (am_lanes)((am_lanes_mask)x & ~(am_lanes_mask)am_lanes_broadcast(-0.0))
        <= am_lanes_broadcast(AM_LANES_TRIG_LIMIT); /* |x| <= limit, false for NaN */
    const am_lanes xr = am_lanes_select(inside, x, am_lanes_broadcast(0.0));
    const am_lanes kf = (xr * invpio2 + round) - round;
    const am_lanes_mask quadrant = __builtin_convertvector(kf, am_lanes_mask);
    const am_lanes r = ((xr - kf * pio2_1) - kf * pio2_2) - kf * pio2_3;
    const am_lanes z = r * r, hz = 0.5 * z, w = 1.0 - hz;
    const am_lanes s = am_lanes_select(r == am_lanes_broadcast(0.0), r, /* sin(-0) = -0 */
        r + r * z * (S1 + z * (S2 + z * (S3 + z * (S4 + z * (S5 + z * S6))))));
    const am_lanes c = w + (((1.0 - w) - hz) + z * z * (C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))))));
    /* sin: s, c, -s, -c and cos: c, -s, -c, s in quadrants 0..3 */
    const am_lanes_mask k = quadrant + (cosine ? 1 : 0);
    const am_lanes_mask odd = -(k & 1);
    const am_lanes_bits sign = (am_lanes_bits)(k & 2) << 62;
    am_lanes out = (am_lanes)((am_lanes_bits)am_lanes_select(odd, c, s) ^ sign);
    if (!(inside[0] & inside[1] & inside[2] & inside[3])) {
        int i;
        for (i = 0; i < AM_LANES; ++i) {
            if (!inside[i]) {
                out[i] = cosine ? cos(x[i]) : sin(x[i]);
            }
        }
    }
    return out;
}

/* sqrt of every lane (libm's, lane by lane: the scalar code's value). */
AM_LANES_INLINE am_lanes am_lanes_sqrt(am_lanes x)
{
    int i;
    for (i = 0; i < AM_LANES; ++i) {
        x[i] = sqrt(x[i]);
    }
    return x;
}

AM_LANES_INLINE am_lanes am_lanes_sin(am_lanes x)
{
    return am_lanes_trig(x, 0);
}

AM_LANES_INLINE am_lanes am_lanes_cos(am_lanes x)
{
    return am_lanes_trig(x, 1);
}

#endif /* AM_LANES_H */
