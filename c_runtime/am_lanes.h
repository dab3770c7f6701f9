/* am_lanes.h - part of amgen's hand-written C runtime.
 *
 * AM_LANES doubles side by side (GNU C vector extensions, gcc and clang), for simulating
 * AM_LANES closed loops at once on the host: the plant of amgen montecarlo
 * (generated/c/am_<robot>_lanes.h, am_<scenario>_simulate_lanes). Host simulation only: flight
 * firmware never includes this file, and nothing here is used in single precision.
 *
 * Every operation is lane-wise, so a lane's result depends on its own inputs only, never on the
 * other lanes or on how many are in use. +, -, *, / are IEEE-754 lane by lane (what the scalar
 * code computes), and sin, cos and sqrt are libm's, lane by lane: a lane computes the scalar
 * code's values to the last bit.
 */
#ifndef AM_LANES_H
#define AM_LANES_H

#include <math.h>

#include "am_common.h"

#define AM_LANES 4
typedef double am_lanes __attribute__((vector_size(AM_LANES * sizeof(double))));
typedef long long am_lanes_mask __attribute__((vector_size(AM_LANES * sizeof(long long))));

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

/* sqrt, sin and cos of every lane: libm's, lane by lane (the scalar code's values). */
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
    int i;
    for (i = 0; i < AM_LANES; ++i) {
        x[i] = sin(x[i]);
    }
    return x;
}

AM_LANES_INLINE am_lanes am_lanes_cos(am_lanes x)
{
    int i;
    for (i = 0; i < AM_LANES; ++i) {
        x[i] = cos(x[i]);
    }
    return x;
}

#endif /* AM_LANES_H */
