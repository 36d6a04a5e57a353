#include "user_system.hpp"

#include <pybind11/eigen.h>

#include <Eigen/Eigenvalues>
#include <Eigen/QR>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "ccmkit/offline/synthesis.hpp"

namespace py = pybind11;

namespace ccmkit::python {
namespace {

Eigen::VectorXd call_f(const py::object& f, const std::string& name, int nx, const Eigen::VectorXd& x) {
  py::gil_scoped_acquire gil;
  Eigen::VectorXd y;
  try {
    y = f(x).cast<Eigen::VectorXd>();
  } catch (const py::cast_error&) {
    throw std::invalid_argument(name + ": f(x) did not return a vector of floats");
  }
  if (y.size() != nx)
    throw std::invalid_argument(name + ": f(x) returned " + std::to_string(y.size()) + " values, expected nx = " +
                                std::to_string(nx));
  if (!y.allFinite()) throw std::invalid_argument(name + ": f(x) returned non-finite values");
  return y;
}

Eigen::MatrixXd call_A(const py::object& A, const std::string& name, int nx, const Eigen::VectorXd& x) {
  py::gil_scoped_acquire gil;
  Eigen::MatrixXd J;
  try {
    J = A(x).cast<Eigen::MatrixXd>();
  } catch (const py::cast_error&) {
    throw std::invalid_argument(name + ": A(x) did not return a matrix of floats");
  }
  if (J.rows() != nx || J.cols() != nx)
    throw std::invalid_argument(name + ": A(x) returned a " + std::to_string(J.rows()) + " x " + std::to_string(J.cols()) +
                                " matrix, expected nx x nx = " + std::to_string(nx) + " x " + std::to_string(nx));
  if (!J.allFinite()) throw std::invalid_argument(name + ": A(x) returned non-finite values");
  return J;
}

/// A number for messages: 6 significant digits (std::to_string prints 1e300 with 300 digits).
std::string format_number(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

void require(const Eigen::VectorXd& v, int n, const std::string& what) {
  if (v.size() != n)
    throw std::invalid_argument(what + " has " + std::to_string(v.size()) + " entries, expected " + std::to_string(n));
  if (!v.allFinite()) throw std::invalid_argument(what + " has non-finite entries");
}

}  // namespace

UserSystem make_user_system(const std::string& name, int nx, int nu, py::object f, const Eigen::MatrixXd& B,
                            const Eigen::VectorXd& state_lower, const Eigen::VectorXd& state_upper, py::object A,
                            const Eigen::VectorXd& control_lower, const Eigen::VectorXd& control_upper, double fd_step) {
  if (name.empty()) throw std::invalid_argument("UserSystem: name is empty");
  if (nx < 1 || nx > 16) throw std::invalid_argument("UserSystem: nx = " + std::to_string(nx) + ", expected 1..16");
  if (nu < 1 || nu >= nx)
    throw std::invalid_argument("UserSystem: nu = " + std::to_string(nu) + ", expected 1..nx-1 = " + std::to_string(nx - 1));
  if (!PyCallable_Check(f.ptr())) throw std::invalid_argument("UserSystem: f is not callable");
  if (!A.is_none() && !PyCallable_Check(A.ptr())) throw std::invalid_argument("UserSystem: A is neither None nor callable");
  if (B.rows() != nx || B.cols() != nu)
    throw std::invalid_argument("UserSystem: B is " + std::to_string(B.rows()) + " x " + std::to_string(B.cols()) +
                                ", expected nx x nu = " + std::to_string(nx) + " x " + std::to_string(nu));
  if (!B.allFinite()) throw std::invalid_argument("UserSystem: B has non-finite entries");
  require(state_lower, nx, "UserSystem: state_lower");
  require(state_upper, nx, "UserSystem: state_upper");
  for (int i = 0; i < nx; ++i)
    if (!(state_lower(i) < state_upper(i)))
      throw std::invalid_argument("UserSystem: state_lower[" + std::to_string(i) + "] = " + format_number(state_lower(i)) +
                                  " is not below state_upper[" + std::to_string(i) + "] = " + format_number(state_upper(i)));
  if (!(fd_step > 0) || !std::isfinite(fd_step))
    throw std::invalid_argument("UserSystem: fd_step = " + format_number(fd_step) + ", expected a finite value > 0");

  UserSystem u;
  u.fd_step = fd_step;
  u.analytic_jacobian = !A.is_none();
  u.control_lower = control_lower.size() ? control_lower : Eigen::VectorXd::Constant(nu, -INFINITY);
  u.control_upper = control_upper.size() ? control_upper : Eigen::VectorXd::Constant(nu, INFINITY);
  if (u.control_lower.size() != nu || u.control_upper.size() != nu)
    throw std::invalid_argument("UserSystem: control_lower/control_upper need nu = " + std::to_string(nu) + " entries");
  auto& m = u.model;
  m.name = name;
  m.nx = nx;
  m.nu = nu;
  m.B = B;
  m.lower = state_lower;
  m.upper = state_upper;
  // B_perp: orthonormal basis of the null space of B^T (the last nx - nu columns of B's full QR).
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(B);
  const Eigen::MatrixXd Qfull = qr.householderQ() * Eigen::MatrixXd::Identity(nx, nx);
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(B);
  if (svd.singularValues().minCoeff() <= 1e-12 * (1.0 + svd.singularValues().maxCoeff()))
    throw std::invalid_argument("UserSystem: B does not have full column rank nu = " + std::to_string(nu));
  m.B_perp = Qfull.rightCols(nx - nu);

  const std::string label = "UserSystem '" + name + "'";
  // The callables live as long as the model (copies of py::object are reference counted; the
  // std::function copies are destroyed with the GIL held by pybind11 when the wrapper dies).
  auto fobj = std::make_shared<py::object>(f);
  m.f = [fobj, label, nx](const Eigen::VectorXd& x) { return call_f(*fobj, label, nx, x); };
  if (u.analytic_jacobian) {
    auto aobj = std::make_shared<py::object>(A);
    m.A = [aobj, label, nx](const Eigen::VectorXd& x) { return call_A(*aobj, label, nx, x); };
  } else {
    m.A = [fobj, label, nx, fd_step](const Eigen::VectorXd& x) {
      Eigen::MatrixXd J(nx, nx);
      for (int j = 0; j < nx; ++j) {
        const double h = fd_step * (1.0 + std::abs(x(j)));
        Eigen::VectorXd xp = x, xm = x;
        xp(j) += h;
        xm(j) -= h;
        J.col(j) = (call_f(*fobj, label, nx, xp) - call_f(*fobj, label, nx, xm)) / (2 * h);
      }
      return J;
    };
  }
  const Eigen::VectorXd centre = 0.5 * (state_lower + state_upper);
  (void)m.f(centre);
  (void)m.A(centre);
  return u;
}

ccm::SystemFingerprint fingerprint_of(const UserSystem& system, const std::vector<Eigen::VectorXd>& points) {
  ccm::SystemFingerprint fp;
  fp.state_lower = system.model.lower;
  fp.state_upper = system.model.upper;
  fp.points = points;
  for (const auto& x : points) {
    fp.f.push_back(system.model.f(x));
    fp.B.push_back(system.model.B);
  }
  return fp;
}

ccm::SystemFingerprint fingerprint_of(const UserSystem& system, const ccm::MetricFileData&) {
  return fingerprint_of(system, ccm::fingerprint_points(system.model.lower, system.model.upper));
}

void check_builtin_name(const UserSystem& system) {
  const auto& m = system.model;
  const auto builtin = ccm::builtin_fingerprint(m.name);
  if (!builtin) return;
  const std::string intro = "UserSystem: the name '" + m.name + "' is a built-in system's, ";
  const std::string outro = "; choose another name (a metric file names its system, and a metric for these dynamics "
                            "must not be taken for the built-in one's)";
  const int nx = static_cast<int>(builtin->state_lower.size()), nu = static_cast<int>(builtin->B[0].cols());
  if (m.nx != nx || m.nu != nu)
    throw std::invalid_argument(intro + "which has nx = " + std::to_string(nx) + ", nu = " + std::to_string(nu) +
                                ", but this system has nx = " + std::to_string(m.nx) + ", nu = " + std::to_string(m.nu) + outro);
  for (std::size_t k = 0; k < builtin->points.size(); ++k) {
    const Eigen::VectorXd& x = builtin->points[k];
    const Eigen::VectorXd fx = m.f(x);
    const double df = (fx - builtin->f[k]).cwiseAbs().maxCoeff(), scale = 1.0 + builtin->f[k].cwiseAbs().maxCoeff();
    const double dB = (m.B - builtin->B[k]).cwiseAbs().maxCoeff(), scaleB = 1.0 + builtin->B[k].cwiseAbs().maxCoeff();
    if (!(df <= 1e-6 * scale))
      throw std::invalid_argument(intro + "but its f differs from the built-in's at a probe state (max difference " +
                                  format_number(df) + ")" + outro);
    if (!(dB <= 1e-6 * scaleB))
      throw std::invalid_argument(intro + "but its B differs from the built-in's (max difference " + format_number(dB) +
                                  ")" + outro);
  }
}

void check_fingerprint(const ccm::MetricFileData& data, const UserSystem& system) {
  if (!data.fingerprint) return;
  ccm::check_fingerprint(*data.fingerprint, fingerprint_of(system, data.fingerprint->points),
                         "UserSystem '" + system.model.name + "'");
}

offline::CertificateResult verify_metric_for(const ccm::MetricFileData& data, const UserSystem& system,
                                             const offline::CertifySettings& settings) {
  const auto& model = system.model;
  ccm::validate_metric_data(data, ccm::SystemSignature{model.name, model.nx, model.nu});
  const int nx = model.nx;
  // W(x) = sum_i C_i m_i(x) and dW/dx_j, with m_i = prod_a x_{dep[a]}^{e_ia}.
  auto monomials = [](const std::vector<int>& dep, const std::vector<std::vector<int>>& ex, const Eigen::VectorXd& x,
                      Eigen::VectorXd& m, Eigen::MatrixXd* dm) {
    const int n = static_cast<int>(ex.size());
    m.resize(n);
    if (dm) dm->setZero(n, x.size());
    for (int i = 0; i < n; ++i) {
      double v = 1;
      for (std::size_t a = 0; a < dep.size(); ++a) v *= std::pow(x(dep[a]), ex[i][a]);
      m(i) = v;
      if (!dm) continue;
      for (std::size_t a = 0; a < dep.size(); ++a) {
        const int e = ex[i][a];
        if (e == 0) continue;
        double d = e * std::pow(x(dep[a]), e - 1);
        for (std::size_t b = 0; b < dep.size(); ++b)
          if (b != a) d *= std::pow(x(dep[b]), ex[i][b]);
        (*dm)(i, dep[a]) = d;
      }
    }
  };
  const double lambda = data.lambda, eps = data.eps;
  offline::PointEvaluator ev = [&data, &model, nx, lambda, eps, monomials](const Eigen::VectorXd& x) {
    Eigen::VectorXd m;
    Eigen::MatrixXd dm;
    monomials(data.depends_on, data.exponents, x, m, &dm);
    Eigen::MatrixXd W = Eigen::MatrixXd::Zero(nx, nx), dfW = Eigen::MatrixXd::Zero(nx, nx);
    const Eigen::VectorXd fx = model.f(x);
    const Eigen::MatrixXd A = model.A(x);
    for (std::size_t i = 0; i < data.coefficients.size(); ++i) {
      W += data.coefficients[i] * m(static_cast<Eigen::Index>(i));
      dfW += data.coefficients[i] * dm.row(static_cast<Eigen::Index>(i)).dot(fx);
    }
    Eigen::MatrixXd C = -dfW + A * W + W * A.transpose() + 2 * lambda * W;
    C = 0.5 * (C + C.transpose()).eval();
    const Eigen::MatrixXd C1 = model.B_perp.transpose() * C * model.B_perp;
    offline::PointConditions pc;
    pc.condition_max_eig = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(C1, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
    if (data.rho) {
      Eigen::VectorXd r;
      monomials(data.rho->depends_on, data.rho->exponents, x, r, nullptr);
      double rho = 0;
      for (std::size_t i = 0; i < data.rho->coefficients.size(); ++i) rho += data.rho->coefficients[i] * r(static_cast<Eigen::Index>(i));
      const Eigen::MatrixXd R = C - rho * model.B * model.B.transpose();
      const double rho_max =
          Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(R, Eigen::EigenvaluesOnly).eigenvalues().maxCoeff();
      pc.condition_max_eig = std::max(pc.condition_max_eig, rho_max - eps);
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ew(0.5 * (W + W.transpose()), Eigen::EigenvaluesOnly);
    pc.w_min_eig = ew.eigenvalues().minCoeff();
    pc.w_max_eig = ew.eigenvalues().maxCoeff();
    return pc;
  };
  offline::CertifySettings s = settings;
  if (s.grid_dims.empty()) {
    s.grid_dims = offline::relevant_states(model, data.depends_on, data.region_lower, data.region_upper);
    if (s.grid_dims.empty()) s.grid_budget = 1;
  }
  return offline::certify_region(ev, data.region_lower, data.region_upper, data.eps, data.w_lower, data.w_upper, s);
}

}  // namespace ccmkit::python
