// driver_eigen.cpp - the generated C++/Eigen interface (generated/cpp/am_<robot>.hpp) through the
// native binding (templates/cpp/binding.cpp.j2, rendered by amgen.runtime.build and included here)
// for the sanitizer builds (g++ and clang++, -fsanitize=address,undefined -fno-sanitize-recover=all).
//   driver_eigen RUNS PARAMS_FILE      (PARAMS_FILE: the NP default parameter values, text)
// Compile with -DAM_ROBOT_HEADER="am_<robot>.hpp" -DAM_ROBOT=<robot> -DAM_OUTPUTS=<doubles written
// by am_eigen_evaluate> (the output buffer is exactly that long, so ASan sees any overrun).
// Inputs from a xorshift generator: states a quarter raw bit patterns or special values (NaN,
// infinities, huge, subnormal), else moderate; parameters the defaults or, one run in four, one of
// them replaced by a hostile value. Contract (abort() when broken): status 0 or 1 (1: am::prepare
// rejected the parameters, the exception caught in the binding); default parameters and moderate
// states: status 0 and every output finite. Prints "<runs> <accepted>".
#include "eigen_binding.cpp"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <vector>

namespace {

std::uint64_t rng = 0x9E3779B97F4A7C15u;

std::uint64_t next() {
    rng ^= rng << 13;
    rng ^= rng >> 7;
    rng ^= rng << 17;
    return rng;
}

double moderate() { return (static_cast<double>(next() % 2000001) - 1000000.0) / 1000000.0 * 3.0; }

double hostile() {
    static const double special[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 1e150, 4.9e-324,
                                     2.2250738585072014e-308, -0.0, 1.7976931348623157e308};
    if (next() % 2 == 0) {
        std::uint64_t bits = next();
        double d;
        std::memcpy(&d, &bits, sizeof d);
        return d;
    }
    return special[next() % (sizeof special / sizeof special[0])];
}

void expect(bool cond, const char* what) {
    if (!cond) {
        std::fprintf(stderr, "contract broken: %s\n", what);
        std::abort();
    }
}

}  // namespace

int main(int argc, char** argv) {
    expect(argc == 3, "usage: driver_eigen RUNS PARAMS_FILE");
    const long runs = std::atol(argv[1]);
    std::vector<double> defaults;
    std::ifstream file(argv[2]);
    for (double v; file >> v;) defaults.push_back(v);
    expect(static_cast<int>(defaults.size()) == model::NP, "PARAMS_FILE holds NP values");
    long accepted = 0;
    for (long r = 0; r < runs; ++r) {
        std::vector<double> params = defaults;
        const bool hostile_state = next() % 4 == 0, hostile_params = next() % 4 == 0;
        if (hostile_params) params[next() % params.size()] = next() % 2 ? hostile() : -moderate();
        double q[model::NQ], mu[model::NQ], qdot[model::NQ], mu_ref[model::NQ];
        for (int i = 0; i < model::NQ; ++i) {
            q[i] = hostile_state && next() % 3 == 0 ? hostile() : moderate();
            mu[i] = hostile_state && next() % 3 == 0 ? hostile() : moderate();
            qdot[i] = hostile_state && next() % 3 == 0 ? hostile() : moderate();
            mu_ref[i] = hostile_state && next() % 3 == 0 ? hostile() : moderate();
        }
        double* out = new double[AM_OUTPUTS];
        const int status = am_eigen_evaluate(params.data(), q, mu, qdot, mu_ref, out);
        expect(status == 0 || status == 1, "status 0 or 1");
        if (!hostile_params && !hostile_state) {
            expect(status == 0, "the default parameters are accepted");
            for (int i = 0; i < AM_OUTPUTS; ++i) expect(std::isfinite(out[i]), "finite outputs");
            ++accepted;
        }
        delete[] out;
    }
    std::printf("%ld %ld\n", runs, accepted);
    return 0;
}
