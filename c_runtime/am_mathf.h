/* am_mathf.h - portable single-precision math for amgen's generated code (hand-written).
 *
 * Portable single-precision sin, cos, tanh and atan2: float arithmetic only (+ - * /, exact
 * scaling), no tables, no library calls, so with -ffp-contract=off every IEEE-754 target rounds
 * them identically. Used instead of <math.h>'s sinf/cosf/tanhf/atan2f when both AM_USE_FLOAT and
 * AM_PORTABLE_MATH are defined (the firmware and `amgen simulate --backend c --precision float`):
 * glibc's sinf/cosf and newlib's differ in the last bit for about 7 % of arguments (measured
 * over [-7, 7]), which a closed loop grows to 1e-5 relative; with these the processor-in-the-loop
 * log equals the host simulation bit for bit. Accuracy: about 2 ulp for |x| < 1e4 (sin, cos:
 * Cody-Waite reduction by pi/2 in three parts, Taylor polynomials to degree 11/12 on
 * [-pi/4, pi/4], truncation < 2e-9); tanh and atan2 a few ulp (absolute error < 1e-7). Finite
 * arguments; a NaN gives a NaN.
 */
#ifndef AM_MATHF_H
#define AM_MATHF_H

/* x rounded to the nearest integer (|x| < 2^22), as a float */
static inline float am_rintf_(float x)
{
    const float shift = 12582912.0f; /* 1.5 * 2^23 */
    return x >= 0.0f ? (x + shift) - shift : (x - shift) + shift;
}

static inline float am_sin_kernel_(float r)
{
    const float s = r * r;
    return r + r * s * (-1.66666672e-01f + s * (8.33333377e-03f + s * (-1.98412701e-04f + s * (2.75573188e-06f
        + s * -2.50521079e-08f))));
}

static inline float am_cos_kernel_(float r)
{
    const float s = r * r;
    return 1.0f + s * (-0.5f + s * (4.16666679e-02f + s * (-1.38888892e-03f + s * (2.48015876e-05f
        + s * (-2.75573188e-07f + s * 2.08767570e-09f)))));
}

/* r = x - k pi/2 in [-pi/4, pi/4] (about), *quadrant = k mod 4 */
static inline float am_reduce_(float x, int *quadrant)
{
    const float k = am_rintf_(x * 0.636619747f);
    *quadrant = (int)(long)k & 3;
    return ((x - k * 1.5703125f) - k * 4.83870506e-04f) - k * -4.37113883e-08f;
}

/* sin(x + shift pi/2): the quadrant of the reduced argument picks the kernel and the sign */
static inline float am_sin_shifted_(float x, int shift)
{
    int quadrant;
    float r;
    if (!(x - x == 0.0f)) {
        return x - x;
    }
    r = am_reduce_(x, &quadrant);
    switch ((quadrant + shift) & 3) {
    case 0: return am_sin_kernel_(r);
    case 1: return am_cos_kernel_(r);
    case 2: return -am_sin_kernel_(r);
    default: return -am_cos_kernel_(r);
    }
}

static inline float am_sinf(float x)
{
    return am_sin_shifted_(x, 0);
}

static inline float am_cosf(float x)
{
    return am_sin_shifted_(x, 1);
}

/* e^y for 0 <= y <= 20: y = k ln 2 + r, |r| <= ln 2 / 2, Taylor to r^8, times 2^k */
static inline float am_exp_pos_(float y)
{
    const float k = am_rintf_(y * 1.44269502f);
    const float r = (y - k * 0.693115234f) - k * 3.19461833e-05f;
    float e = 1.0f + r * (1.0f + r * (0.5f + r * (1.66666672e-01f + r * (4.16666679e-02f + r * (8.33333377e-03f
        + r * (1.38888892e-03f + r * (1.98412701e-04f + r * 2.48015876e-05f)))))));
    int i;
    for (i = 0; i < (int)(long)k; ++i) {
        e *= 2.0f;
    }
    return e;
}

static inline float am_tanhf(float x)
{
    const float a = x < 0.0f ? -x : x;
    float t;
    if (!(x == x)) {
        return x;
    }
    if (a < 0.4f) { /* odd Taylor series to x^13 (truncation < 2e-9) */
        const float s = x * x;
        return x + x * s * (-3.33333343e-01f + s * (1.33333340e-01f + s * (-5.39682545e-02f + s * (2.18694881e-02f
            + s * (-8.86323582e-03f + s * 3.59212719e-03f)))));
    }
    t = a > 9.0f ? 1.0f : 1.0f - 2.0f / (am_exp_pos_(2.0f * a) + 1.0f);
    return x < 0.0f ? -t : t;
}

/* atan(t) for 0 <= t <= 1: t > tan(pi/12) is moved by pi/6, then a Taylor polynomial to u^11 */
static inline float am_atan_unit_(float t)
{
    float u = t, base = 0.0f, s;
    if (t > 0.267949194f) {
        u = (t * 1.73205078f - 1.0f) / (t + 1.73205078f);
        base = 0.523598790f;
    }
    s = u * u;
    return base + (u + u * s * (-3.33333343e-01f + s * (2.00000003e-01f + s * (-1.42857149e-01f
        + s * (1.11111112e-01f + s * -9.09090936e-02f)))));
}

static inline float am_atan2f(float y, float x)
{
    const float ax = x < 0.0f ? -x : x, ay = y < 0.0f ? -y : y;
    float r;
    if (!(x == x) || !(y == y)) {
        return x + y;
    }
    if (ax == 0.0f && ay == 0.0f) {
        r = 1.0f / x < 0.0f ? 3.14159274f : 0.0f; /* atan2(+-0, -0) = +-pi */
    } else {
        r = ay <= ax ? am_atan_unit_(ay / ax) : 1.57079637f - am_atan_unit_(ax / ay);
        if (x < 0.0f) {
            r = 3.14159274f - r;
        }
    }
    return y < 0.0f || (y == 0.0f && 1.0f / y < 0.0f) ? -r : r;
}

#endif /* AM_MATHF_H */
