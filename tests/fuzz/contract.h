/* contract.h - the contracts of the generated C entry points, checked on arbitrary bytes.
 *
 * Shared by the libFuzzer harnesses (harness.c, one binary per family) and the sanitizer driver
 * (driver.c). Bytes become am_real values through take(): raw bit patterns (NaN, infinities,
 * subnormals, huge values), a table of special values, or moderate numbers. Every family checks
 * more than "no crash" and calls abort() (a fuzzer finding) when the contract is broken:
 *
 *   prepare      rejected (status != AM_OK) -> pp untouched, status 2 when every field is finite
 *                (else 1 or 2: the first offending field decides); accepted -> every constant finite when each
 *                |field| <= AM_FUZZ_PARAM_MAX and every positive field >= 1 / AM_FUZZ_PARAM_MAX
 *   model        every model function and the fused one: finite inputs with |q|, |mu| <=
 *                AM_FUZZ_STATE_MAX give finite outputs (forward dynamics: |mu|, |mu_ref| <= AM_FUZZ_RATE_MAX; its
 *                eq. 49 residual within rounding on |values| <= 100); fused_terms (any outputs NULL) agrees with
 *                the single functions to 1e-12 relative (|q|, |mu| <= 100); non-finite inputs: no undefined behaviour
 *   regressor    Y finite on the same domain; Y theta = M mu_dot + C mu + g (relative 1e-9 on
 *                |values| <= 100)
 *   kinematic    status in {0, 1, 2, 3}; status != 0 -> mu_K, mu_h untouched; non-finite
 *                q/xi_d/v_d/gains -> 1; status 0 -> finite mu_K and mu_h (mu_h may be NULL)
 *   compensation status != 0 -> mu_D and state untouched; status 0 -> finite mu_D, state =
 *                (mu_K, mu), started = 1
 *   saturate     -1 iff an input is non-finite (out untouched); else out = clamp, mask exact
 *   plant        status != 0 -> q, mu untouched; status 0 -> q, mu finite
 *
 *   step         the firmware control step of a scenario (templates/c/loop.*): status in {0, 1, 2,
 *                3}; non-finite q or mu -> 1 (with the scenario's gains; else rejected); rejected -> *state and *out untouched (the firmware
 *                holds the last command); accepted -> finite xi_d, v_d, mu_K, mu_ref within
 *                [lower, upper] (where lower <= upper), mask in range, compensation state = (mu_K, mu)
 *
 * Define AM_HEADER ("am_<robot>_control.h"), AMR(x) (am_<robot>_##x) and AMU(x) (AM_<ROBOT>_##x);
 * for the step family also AM_LOOP_HEADER ("am_<scenario>_loop.h"), AMS(x) (am_<scenario>_##x) and
 * AMSU(x) (AM_<SCENARIO>_##x), from the scenario's C (`amgen firmware SCENARIO --out DIR`).
 */
#ifndef AM_FUZZ_CONTRACT_H
#define AM_FUZZ_CONTRACT_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include AM_HEADER

#define NQ AMU(NQ)
#define NXI AMU(NXI)
#define NTH AMU(NTHETA)

#ifdef AM_USE_FLOAT
#define AM_FUZZ_PARAM_MAX 1e6
#define AM_FUZZ_STATE_MAX 1e6
#define AM_FUZZ_RATE_MAX 1e9 /* velocities whose squares times the parameters stay below FLT_MAX */
#else
#define AM_FUZZ_PARAM_MAX 1e30
#define AM_FUZZ_STATE_MAX 1e100
#define AM_FUZZ_RATE_MAX 1e100
#endif

#define EXPECT(cond, what)                                                                   \
    do {                                                                                     \
        if (!(cond)) {                                                                       \
            fprintf(stderr, "contract broken: %s (%s:%d)\n", what, __FILE__, __LINE__);       \
            abort();                                                                         \
        }                                                                                    \
    } while (0)

static long accepted; /* inputs that reached the "accepted" half of a contract (driver.c prints it) */

typedef struct {
    const uint8_t *data;
    size_t size, pos;
} source;

static uint8_t take_byte(source *s)
{
    return s->pos < s->size ? s->data[s->pos++] : 0;
}

/* One am_real from the bytes: raw bits, a special value, or a moderate number. */
static am_real take(source *s)
{
    static const double special[] = {0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 4.9e-324, 2.2250738585072014e-308,
                                     1e150, -1e150, 1.7976931348623157e308, -1e300, 1e30, 3.14159265358979};
    uint8_t mode = take_byte(s);
    if (mode < 32) { /* raw bit pattern */
        uint64_t bits = 0;
        double d;
        int i;
        for (i = 0; i < 8; ++i) {
            bits = bits << 8 | take_byte(s);
        }
        memcpy(&d, &bits, sizeof d);
        return (am_real)d;
    }
    if (mode < 40) {
        return (am_real)(mode == 32 ? NAN : mode == 33 ? INFINITY : mode == 34 ? -INFINITY
                         : special[(mode - 35 + take_byte(s)) % (sizeof special / sizeof special[0])]);
    }
    {
        int16_t v = (int16_t)(take_byte(s) << 8 | take_byte(s));
        return (am_real)v / (am_real)(mode < 160 ? 10000 : mode < 224 ? 1000 : 100);
    }
}

static void take_n(source *s, am_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        v[i] = take(s);
    }
}

static int finite_n(const am_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int bounded_n(const am_real *v, int n, double bound)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i]) || fabs((double)v[i]) > bound) {
            return 0;
        }
    }
    return 1;
}

/* |a - b| <= tol (1 + max |.|) entry by entry (the fused function shares subexpressions
 * differently, so it agrees to rounding, not bit for bit) */
static int close_n(const am_real *a, const am_real *b, int n)
{
    int i;
    double scale = 1;
#ifdef AM_USE_FLOAT
    const double tol = 1e-4;
#else
    const double tol = 1e-12;
#endif
    for (i = 0; i < n; ++i) {
        scale = fmax(scale, fmax(fabs((double)a[i]), fabs((double)b[i])));
    }
    for (i = 0; i < n; ++i) {
        if (!(fabs((double)a[i] - (double)b[i]) <= tol * scale)) {
            return 0;
        }
    }
    return 1;
}

/* the residual of eq. 49 within rounding of its terms: |M mu_dot + C mu + g - mu_ref|_i <= tol (1 +
 * sum of the magnitudes of the terms of row i), which a backward-stable solve meets whatever the
 * condition of M */
static int solves_eq49(const am_real *M, const am_real *Cmu, const am_real *g, const am_real *mu_ref,
                       const am_real *mu_dot)
{
    int i, j;
#ifdef AM_USE_FLOAT
    const double tol = 1e-3;
#else
    const double tol = 1e-10;
#endif
    for (i = 0; i < NQ; ++i) {
        double r = (double)Cmu[i] + (double)g[i] - (double)mu_ref[i];
        double scale = 1 + fabs((double)Cmu[i]) + fabs((double)g[i]) + fabs((double)mu_ref[i]);
        for (j = 0; j < NQ; ++j) {
            r += (double)M[i * NQ + j] * (double)mu_dot[j];
            scale += fabs((double)M[i * NQ + j] * (double)mu_dot[j]);
        }
        if (!(fabs(r) <= tol * scale)) {
            return 0;
        }
    }
    return 1;
}

static void default_prepared(AMR(prepared) *pp)
{
    AMR(params) p = AMU(DEFAULT_PARAMS);
    EXPECT(AMR(prepare)(&p, pp) == AM_OK, "the default parameters are accepted");
}

/* ---- prepare ---------------------------------------------------------------------------- */

static void check_prepare(source *s)
{
    AMR(params) p = AMU(DEFAULT_PARAMS), good = AMU(DEFAULT_PARAMS);
    AMR(prepared) pp, before;
    am_real *field = (am_real *)&p, *defaults = (am_real *)&good;
    const int nfield = (int)(sizeof p / sizeof(am_real));
    int i, status, finite, in_domain = 1;
    uint8_t how = take_byte(s);
    for (i = 0; i < nfield; ++i) { /* mostly perturb a few fields, sometimes all of them */
        if (how & 1 || take_byte(s) < 64) {
            field[i] = take(s);
        }
    }
    memset(&pp, 0x5a, sizeof pp);
    memcpy(&before, &pp, sizeof pp);
    status = AMR(prepare)(&p, &pp);
    finite = finite_n(field, nfield);
    if (status != AM_OK) {
        EXPECT(memcmp(&pp, &before, sizeof pp) == 0, "prepare: rejected parameters leave pp untouched");
        /* the first offending field (in struct order) decides between 1 and 2 */
        EXPECT(finite ? status == AM_ERR_DOMAIN : status == AM_ERR_NONFINITE || status == AM_ERR_DOMAIN,
               "prepare: status names the problem");
        return;
    }
    EXPECT(finite, "prepare: accepted parameters are finite");
    for (i = 0; i < nfield; ++i) {
        double v = fabs((double)field[i]);
        /* fields whose default is > 0 are the ones that must stay > 0 (masses, Gp), or lengths */
        if (v > AM_FUZZ_PARAM_MAX || (defaults[i] > 0 && v < 1.0 / AM_FUZZ_PARAM_MAX)) {
            in_domain = 0;
        }
    }
    EXPECT(memcmp(&pp.params, &p, sizeof p) == 0, "prepare: pp holds the parameters");
    if (in_domain) {
        EXPECT(finite_n(pp.k, AMU(NK)), "prepare: constants finite in the documented domain");
        ++accepted;
    }
    EXPECT(AMR(prepare)(0, &pp) == AM_ERR_ARGUMENT, "prepare: NULL params");
    EXPECT(AMR(prepare)(&p, 0) == AM_ERR_ARGUMENT, "prepare: NULL pp");
}

/* ---- model functions ---------------------------------------------------------------------- */

static void check_model(source *s)
{
    AMR(prepared) pp;
    am_real q[NQ], mu[NQ], qdot[NQ], xi[NXI], J[NXI * NQ], T[NQ * NQ], Td[NQ * NQ], Mb[NQ * NQ],
        Cb[NQ * NQ], Cbq[NQ], gb[NQ], M[NQ * NQ], C[NQ * NQ], Cmu[NQ], g[NQ], theta[NTH], mu_ref[NQ],
        mu_dot[NQ];
    am_real fxi[NXI], fJ[NXI * NQ], fM[NQ * NQ], fCmu[NQ], fg[NQ], fqd[NQ];
    uint8_t nulls;
    int domain;
    default_prepared(&pp);
    take_n(s, q, NQ);
    take_n(s, mu, NQ);
    take_n(s, mu_ref, NQ);
    nulls = take_byte(s);
    domain = bounded_n(q, NQ, AM_FUZZ_STATE_MAX) && bounded_n(mu, NQ, AM_FUZZ_STATE_MAX);
    AMR(task_pose)(q, &pp, xi);
    AMR(task_jacobian)(q, &pp, J);
    AMR(velocity_transform)(q, &pp, T);
    AMR(velocity_transform_dot)(q, mu, &pp, Td);
    AMR(coordinate_rates)(q, mu, &pp, qdot);
    AMR(mass_matrix_bar)(q, &pp, Mb);
    AMR(coriolis_matrix_bar)(q, qdot, &pp, Cb);
    AMR(coriolis_bar_qdot)(q, qdot, &pp, Cbq);
    AMR(gravity_bar)(q, &pp, gb);
    AMR(mass_matrix)(q, &pp, M);
    AMR(coriolis_matrix)(q, mu, &pp, C);
    AMR(coriolis_mu)(q, mu, &pp, Cmu);
    AMR(gravity)(q, &pp, g);
    AMR(base_parameters)(&pp, theta);
    AMR(forward_dynamics)(q, mu, mu_ref, &pp, mu_dot);
    AMR(fused_terms)(q, mu, &pp, nulls & 1 ? 0 : fxi, nulls & 2 ? 0 : fJ, nulls & 4 ? 0 : fM,
                     nulls & 8 ? 0 : fCmu, nulls & 16 ? 0 : fg, nulls & 32 ? 0 : fqd);
    EXPECT(finite_n(theta, NTH), "base_parameters finite");
    if (!domain) {
        return; /* non-finite or huge inputs: only "no undefined behaviour" (the sanitizers) */
    }
    EXPECT(finite_n(xi, NXI) && finite_n(J, NXI * NQ), "task pose and Jacobian finite");
    EXPECT(finite_n(T, NQ * NQ) && finite_n(Td, NQ * NQ) && finite_n(qdot, NQ), "T, T_dot, q_dot finite");
    EXPECT(finite_n(Mb, NQ * NQ) && finite_n(gb, NQ) && finite_n(M, NQ * NQ) && finite_n(g, NQ),
           "mass matrices and gravity finite");
    if (bounded_n(mu, NQ, AM_FUZZ_RATE_MAX)) {
        EXPECT(finite_n(Cb, NQ * NQ) && finite_n(Cbq, NQ) && finite_n(C, NQ * NQ) && finite_n(Cmu, NQ),
               "Coriolis terms finite");
        if (bounded_n(mu_ref, NQ, AM_FUZZ_RATE_MAX)) {
            EXPECT(finite_n(mu_dot, NQ), "forward dynamics finite");
        }
    }
    if (!bounded_n(q, NQ, 100) || !bounded_n(mu, NQ, 100)) {
        return;
    }
    EXPECT(!bounded_n(mu_ref, NQ, 100) || solves_eq49(M, Cmu, g, mu_ref, mu_dot),
           "forward dynamics: M mu_dot + C mu + g = mu_ref (eq. 49, backward error)");
#define SAME(a, b, n) close_n((a), (b), (n))
    EXPECT((nulls & 1 || SAME(fxi, xi, NXI)) && (nulls & 2 || SAME(fJ, J, NXI * NQ)) &&
               (nulls & 4 || SAME(fM, M, NQ * NQ)) && (nulls & 8 || SAME(fCmu, Cmu, NQ)) &&
               (nulls & 16 || SAME(fg, g, NQ)) && (nulls & 32 || SAME(fqd, qdot, NQ)),
           "fused_terms equals the single functions (relative 1e-12 on |q|, |mu| <= 100)");
#undef SAME
    ++accepted;
}

/* ---- regressor ------------------------------------------------------------------------------ */

static void check_regressor(source *s)
{
    AMR(prepared) pp;
    am_real q[NQ], mu[NQ], mu_dot[NQ], Y[NQ * NTH], theta[NTH], M[NQ * NQ], Cmu[NQ], g[NQ];
    int i, j;
    default_prepared(&pp);
    take_n(s, q, NQ);
    take_n(s, mu, NQ);
    take_n(s, mu_dot, NQ);
    AMR(regressor)(q, mu, mu_dot, &pp, Y);
    if (!bounded_n(q, NQ, AM_FUZZ_STATE_MAX) || !bounded_n(mu, NQ, AM_FUZZ_RATE_MAX)
        || !bounded_n(mu_dot, NQ, AM_FUZZ_RATE_MAX)) {
        return;
    }
    EXPECT(finite_n(Y, NQ * NTH), "regressor finite");
    if (!bounded_n(q, NQ, 100) || !bounded_n(mu, NQ, 100) || !bounded_n(mu_dot, NQ, 100)) {
        return;
    }
    AMR(base_parameters)(&pp, theta);
    AMR(mass_matrix)(q, &pp, M);
    AMR(coriolis_mu)(q, mu, &pp, Cmu);
    AMR(gravity)(q, &pp, g);
    for (i = 0; i < NQ; ++i) {
        double y = 0, scale = 0, model = (double)Cmu[i] + (double)g[i];
        for (j = 0; j < NTH; ++j) {
            y += (double)Y[i * NTH + j] * (double)theta[j];
            scale += fabs((double)Y[i * NTH + j] * (double)theta[j]);
        }
        for (j = 0; j < NQ; ++j) {
            model += (double)M[i * NQ + j] * (double)mu_dot[j];
            scale += fabs((double)M[i * NQ + j] * (double)mu_dot[j]);
        }
#ifdef AM_USE_FLOAT
        EXPECT(fabs(y - model) <= 1e-3 * (1 + scale), "Y theta = M mu_dot + C mu + g");
#else
        EXPECT(fabs(y - model) <= 1e-9 * (1 + scale), "Y theta = M mu_dot + C mu + g");
#endif
    }
    ++accepted;
}

/* ---- kinematic controller ------------------------------------------------------------------ */

static void check_kinematic(source *s)
{
    AMR(prepared) pp;
    AMR(kinematic_gains) gains;
    am_real q[NQ], xi_d[NXI], v_d[NXI], mu_K[NQ], mu_h[NQ], keep_K[NQ], keep_h[NQ];
    am_real xi[NXI], sc[2 * NQ], at_K[NQ], at_h[NQ], sc_K[NQ], sc_h[NQ];
    int status, use_h, finite;
    default_prepared(&pp);
    take_n(s, gains.Gamma, NXI);
    take_n(s, gains.sigma, NXI);
    take_n(s, gains.K2, NQ);
    take_n(s, gains.q_d, NQ - 4);
    gains.damping = take(s);
    take_n(s, q, NQ);
    take_n(s, xi_d, NXI);
    take_n(s, v_d, NXI);
    use_h = take_byte(s) & 1;
    take_n(s, mu_K, NQ);
    take_n(s, mu_h, NQ);
    memcpy(keep_K, mu_K, sizeof mu_K);
    memcpy(keep_h, mu_h, sizeof mu_h);
    memcpy(at_K, mu_K, sizeof mu_K);
    memcpy(at_h, mu_h, sizeof mu_h);
    memcpy(sc_K, mu_K, sizeof mu_K);
    memcpy(sc_h, mu_h, sizeof mu_h);
    status = AMR(kinematic_control)(&pp, &gains, q, xi_d, v_d, mu_K, use_h ? mu_h : 0);
    AMR(angle_trig)(q, sc);
    AMR(task_pose_sc)(q, sc, &pp, xi);
    EXPECT(AMR(kinematic_control_at)(&pp, &gains, q, xi, xi_d, v_d, at_K, use_h ? at_h : 0) == status
               && memcmp(at_K, mu_K, sizeof mu_K) == 0 && memcmp(at_h, mu_h, sizeof mu_h) == 0,
           "kinematic: _at at task_pose_sc(q, angle_trig(q)) is kinematic_control, status and bits");
    EXPECT(AMR(kinematic_control_sc)(&pp, &gains, q, sc, xi, xi_d, v_d, sc_K, use_h ? sc_h : 0) == status
               && memcmp(sc_K, mu_K, sizeof mu_K) == 0 && memcmp(sc_h, mu_h, sizeof mu_h) == 0,
           "kinematic: _sc at angle_trig(q) is kinematic_control, status and bits");
    finite = finite_n(q, NQ) && finite_n(xi_d, NXI) && finite_n(v_d, NXI) &&
             finite_n((const am_real *)&gains, (int)(sizeof gains / sizeof(am_real)));
    EXPECT(status >= AM_OK && status <= AM_ERR_SINGULAR, "kinematic: a documented status");
    if (!finite) {
        EXPECT(status == AM_ERR_NONFINITE, "kinematic: non-finite input -> AM_ERR_NONFINITE");
    }
    if (status != AM_OK) {
        EXPECT(memcmp(mu_K, keep_K, sizeof mu_K) == 0 && memcmp(mu_h, keep_h, sizeof mu_h) == 0,
               "kinematic: rejected input leaves the outputs untouched");
        return;
    }
    EXPECT(finite_n(mu_K, NQ), "kinematic: accepted input gives a finite mu_K");
    EXPECT(!use_h || finite_n(mu_h, NQ), "kinematic: accepted input gives a finite mu_h");
    EXPECT(use_h || memcmp(mu_h, keep_h, sizeof mu_h) == 0, "kinematic: NULL mu_h not written");
    EXPECT(AMR(kinematic_control)(&pp, &gains, q, xi_d, v_d, 0, 0) == AM_ERR_ARGUMENT, "kinematic: NULL");
    EXPECT(AMR(kinematic_control_at)(&pp, &gains, q, 0, xi_d, v_d, at_K, 0) == AM_ERR_ARGUMENT, "kinematic: NULL xi");
    EXPECT(AMR(kinematic_control_at)(&pp, &gains, 0, xi, xi_d, v_d, at_K, 0) == AM_ERR_ARGUMENT, "kinematic: NULL q");
    EXPECT(AMR(kinematic_control_sc)(&pp, &gains, q, 0, xi, xi_d, v_d, at_K, 0) == AM_ERR_ARGUMENT, "kinematic: NULL sc");
    ++accepted;
}

/* ---- dynamic compensation -------------------------------------------------------------------- */

static void check_compensation(source *s)
{
    AMR(prepared) pp;
    AMR(compensation_gains) gains;
    AMR(compensation_state) state, before, state_sc;
    am_real q[NQ], mu[NQ], mu_K[NQ], mu_D[NQ], keep[NQ], sc[2 * NQ], sc_D[NQ];
    int status;
    default_prepared(&pp);
    take_n(s, gains.Omega, NQ);
    take_n(s, gains.sigma, NQ);
    gains.T0 = take(s);
    gains.current_error = take_byte(s) & 1;
    memset(&state, 0, sizeof state);
    take_n(s, state.mu_K_prev, NQ);
    take_n(s, state.mu_prev, NQ);
    state.started = take_byte(s) & 1;
    take_n(s, q, NQ);
    take_n(s, mu, NQ);
    take_n(s, mu_K, NQ);
    take_n(s, mu_D, NQ);
    memcpy(keep, mu_D, sizeof keep);
    memcpy(&before, &state, sizeof state);
    memcpy(&state_sc, &state, sizeof state);
    memcpy(sc_D, mu_D, sizeof sc_D);
    status = AMR(dynamic_compensation)(&pp, &gains, &state, q, mu, mu_K, mu_D);
    AMR(angle_trig)(q, sc);
    EXPECT(AMR(dynamic_compensation_sc)(&pp, &gains, &state_sc, q, sc, mu, mu_K, sc_D) == status
               && memcmp(sc_D, mu_D, sizeof sc_D) == 0 && memcmp(&state_sc, &state, sizeof state) == 0,
           "compensation: _sc at angle_trig(q) is dynamic_compensation, status, bits and state");
    EXPECT(AMR(dynamic_compensation)(&pp, &gains, &state_sc, 0, mu, mu_K, sc_D) == AM_ERR_ARGUMENT,
           "compensation: NULL q");
    EXPECT(AMR(dynamic_compensation_sc)(&pp, &gains, &state_sc, q, 0, mu, mu_K, sc_D) == AM_ERR_ARGUMENT,
           "compensation: NULL sc");
    if (status != AM_OK) {
        EXPECT(memcmp(mu_D, keep, sizeof keep) == 0 && memcmp(&state, &before, sizeof state) == 0,
               "compensation: rejected input leaves mu_D and the state untouched");
        EXPECT(status == AM_ERR_NONFINITE, "compensation: the only rejection is a non-finite value");
        return;
    }
    EXPECT(finite_n(q, NQ) && finite_n(mu, NQ) && finite_n(mu_K, NQ), "compensation: accepted inputs finite");
    EXPECT(finite_n(mu_D, NQ), "compensation: finite mu_D");
    EXPECT(state.started == 1 && memcmp(state.mu_K_prev, mu_K, sizeof mu_K) == 0 &&
               memcmp(state.mu_prev, mu, sizeof mu) == 0, "compensation: state = (mu_K, mu)");
    ++accepted;
}

/* ---- saturation ------------------------------------------------------------------------------ */

static void check_saturate(source *s)
{
    am_real lower[NQ], upper[NQ], in[NQ], out[NQ], keep[NQ];
    int i, mask;
    take_n(s, lower, NQ);
    take_n(s, upper, NQ);
    take_n(s, in, NQ);
    take_n(s, out, NQ);
    memcpy(keep, out, sizeof out);
    mask = AMR(saturate)(lower, upper, in, out);
    if (!finite_n(in, NQ)) {
        EXPECT(mask == -AM_ERR_NONFINITE && memcmp(out, keep, sizeof out) == 0,
               "saturate: non-finite input rejected, out untouched");
        return;
    }
    EXPECT(mask >= 0, "saturate: finite input accepted");
    for (i = 0; i < NQ; ++i) {
        am_real v = in[i] < lower[i] ? lower[i] : in[i] > upper[i] ? upper[i] : in[i];
        EXPECT(memcmp(&out[i], &v, sizeof v) == 0 || (out[i] == v), "saturate: out = clamp(in)");
        EXPECT(((mask >> i) & 1) == (v != in[i]), "saturate: mask bit i iff channel i clamped");
        if (isfinite(lower[i]) && isfinite(upper[i])) {
            EXPECT(isfinite(out[i]), "saturate: finite limits give a finite command");
        }
    }
    ++accepted;
}

/* ---- plant step --------------------------------------------------------------------------------- */

static void check_plant(source *s)
{
    AMR(prepared) pp;
    am_real mu_ref[NQ], delta[NQ], q[NQ], mu[NQ], q0[NQ], mu0[NQ], T0;
    int status, substeps;
    default_prepared(&pp);
    take_n(s, mu_ref, NQ);
    take_n(s, delta, NQ);
    take_n(s, q, NQ);
    take_n(s, mu, NQ);
    T0 = take(s);
    substeps = (int)(take_byte(s) % 12) - 1; /* -1 .. 10 */
    memcpy(q0, q, sizeof q);
    memcpy(mu0, mu, sizeof mu);
    status = AMR(plant_step)(&pp, mu_ref, delta, T0, substeps, q, mu);
    if (status != AM_OK) {
        EXPECT(memcmp(q, q0, sizeof q) == 0 && memcmp(mu, mu0, sizeof mu) == 0,
               "plant: rejected input leaves q and mu untouched");
        if (substeps < 1 || !(T0 > 0)) {
            EXPECT(status == AM_ERR_ARGUMENT, "plant: bad T0 or substeps -> AM_ERR_ARGUMENT");
        }
        return;
    }
    EXPECT(substeps >= 1 && T0 > 0, "plant: accepted T0 and substeps are valid");
    EXPECT(finite_n(q, NQ) && finite_n(mu, NQ), "plant: accepted step gives a finite state");
    ++accepted;
}

/* ---- firmware control step -------------------------------------------------------------------- */

#ifdef AM_LOOP_HEADER
#include AM_LOOP_HEADER

static void take_step_config(source *s, AMS(config) *config, uint8_t how)
{
    if (how & 1) {
        take_n(s, config->lower, NQ);
        take_n(s, config->upper, NQ);
    }
    if (how & 2) {
        config->kinematic.damping = take(s);
        config->compensation.T0 = take(s);
        config->switch_on = take(s);
    }
    config->compensation_on = (how >> 2) & 1;
}

static void take_step_state(source *s, AMS(state) *state)
{
    take_n(s, state->compensation.mu_K_prev, NQ);
    take_n(s, state->compensation.mu_prev, NQ);
    state->compensation.started = take_byte(s) & 1;
    state->reference.s = take(s);
    state->reference.started = take_byte(s) & 1;
}

static void check_step(source *s)
{
    AMR(prepared) pp;
    AMS(config) config = AMSU(CONFIG);
    AMS(state) state = AMSU(STATE_INIT), before;
    AMS(output) out, keep;
    am_real q[NQ], mu[NQ], t;
    uint8_t how = take_byte(s);
    int i, status;
    default_prepared(&pp);
    take_step_config(s, &config, how);
    if (how & 8) {
        take_step_state(s, &state);
    }
    t = take(s);
    take_n(s, q, NQ);
    take_n(s, mu, NQ);
    memset(&out, 0x5a, sizeof out);
    memcpy(&keep, &out, sizeof out);
    memcpy(&before, &state, sizeof state);
    status = AMS(control_step)(&pp, &config, &state, t, q, mu, &out);
    EXPECT(status >= AM_OK && status <= AM_ERR_SINGULAR, "step: a documented status");
    if (!finite_n(q, NQ) || !finite_n(mu, NQ)) { /* with the scenario's gains; else a gain may decide */
        EXPECT(how & 2 ? status != AM_OK : status == AM_ERR_NONFINITE,
               "step: non-finite measurement -> AM_ERR_NONFINITE");
    }
    if (status != AM_OK) {
        EXPECT(memcmp(&out, &keep, sizeof out) == 0 && memcmp(&state, &before, sizeof state) == 0,
               "step: rejected input leaves *out and *state untouched");
        return;
    }
    EXPECT(finite_n(out.xi_d, 4) && finite_n(out.v_d, 4) && finite_n(out.mu_K, NQ) && finite_n(out.mu_ref, NQ),
           "step: accepted input gives a finite reference and command");
    for (i = 0; i < NQ; ++i) {
        if (config.lower[i] <= config.upper[i]) {
            EXPECT(out.mu_ref[i] >= config.lower[i] && out.mu_ref[i] <= config.upper[i],
                   "step: the command within the limits");
        }
    }
    EXPECT(out.saturated >= 0 && out.saturated < (1 << NQ), "step: the mask names channels");
    EXPECT(state.compensation.started == 1 && memcmp(state.compensation.mu_K_prev, out.mu_K, sizeof out.mu_K) == 0
               && memcmp(state.compensation.mu_prev, mu, sizeof mu) == 0,
           "step: compensation state = (mu_K, mu)");
    EXPECT(AMS(control_step)(&pp, &config, &state, t, q, mu, 0) == AM_ERR_ARGUMENT, "step: NULL out");
    ++accepted;
}
#define AM_FUZZ_STEP_FAMILY , {"step", check_step}
#else
#define AM_FUZZ_STEP_FAMILY /* no scenario: no step family */
#endif

typedef void (*family_fn)(source *);

static const struct {
    const char *name;
    family_fn check;
} families[] = {{"prepare", check_prepare},           {"model", check_model},
                {"regressor", check_regressor},       {"kinematic", check_kinematic},
                {"compensation", check_compensation}, {"saturate", check_saturate},
                {"plant", check_plant} AM_FUZZ_STEP_FAMILY};

#define N_FAMILIES ((int)(sizeof families / sizeof families[0]))

#endif /* AM_FUZZ_CONTRACT_H */
