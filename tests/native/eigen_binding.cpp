// A C ABI over a robot's generated C++/Eigen header (compiled once per robot with
// -DAM_ROBOT_HEADER="am_<robot>.hpp" -DAM_ROBOT=<robot>), for the backend-agreement tests.
// am_eigen_evaluate writes every quantity, in the order of OUTPUTS in amgen/backends.py.
#include AM_ROBOT_HEADER

#include <exception>

namespace model = am::AM_ROBOT;

namespace {

template <typename Derived>
double* put(const Eigen::MatrixBase<Derived>& m, double* out) {
    for (int i = 0; i < m.rows(); ++i) {
        for (int j = 0; j < m.cols(); ++j) {
            *out++ = m(i, j);  // row-major, like the C arrays
        }
    }
    return out;
}

}  // namespace

extern "C" int am_eigen_evaluate(const double* params, const double* q_in, const double* mu_in,
                                 const double* qdot_in, double* out) {
    try {
        const model::Prepared<double> pp = model::prepare(model::params_from_array(params));
        const model::Vector<double> q = Eigen::Map<const model::Vector<double>>(q_in);
        const model::Vector<double> mu = Eigen::Map<const model::Vector<double>>(mu_in);
        const model::Vector<double> qdot = Eigen::Map<const model::Vector<double>>(qdot_in);
        model::TaskVector<double> xi;
        model::TaskJacobian<double> J;
        model::Matrix<double> T, T_dot, Mbar, Cbar, M, C;
        model::Vector<double> gbar, g, q_dot, Cbar_qdot, C_mu;
        model::task_pose(q, pp, xi);
        model::task_jacobian(q, pp, J);
        model::velocity_transform(q, pp, T);
        model::velocity_transform_dot(q, mu, pp, T_dot);
        model::coordinate_rates(q, mu, pp, q_dot);
        model::mass_matrix_bar(q, pp, Mbar);
        model::coriolis_matrix_bar(q, qdot, pp, Cbar);
        model::coriolis_bar_qdot(q, qdot, pp, Cbar_qdot);
        model::gravity_bar(q, pp, gbar);
        model::mass_matrix(q, pp, M);
        model::coriolis_matrix(q, mu, pp, C);
        model::coriolis_mu(q, mu, pp, C_mu);
        model::gravity(q, pp, g);
        out = put(xi, out);
        out = put(J, out);
        out = put(T, out);
        out = put(T_dot, out);
        out = put(q_dot, out);
        out = put(Mbar, out);
        out = put(Cbar, out);
        out = put(Cbar_qdot, out);
        out = put(gbar, out);
        out = put(M, out);
        out = put(C, out);
        out = put(C_mu, out);
        out = put(g, out);
        model::TaskVector<double> f_xi;
        model::TaskJacobian<double> f_J;
        model::Matrix<double> f_M;
        model::Vector<double> f_C_mu, f_g, f_q_dot;
        model::fused_terms(q, mu, pp, f_xi, f_J, f_M, f_C_mu, f_g, f_q_dot);
        out = put(f_xi, out);
        out = put(f_J, out);
        out = put(f_M, out);
        out = put(f_C_mu, out);
        out = put(f_g, out);
        put(f_q_dot, out);
        return 0;
    } catch (const std::exception&) {
        return 1;
    }
}
