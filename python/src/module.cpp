// ccmkit._ccmkit: the Python bindings (pybind11). numpy arrays in and out (Eigen's dynamic types);
// every C++ exception becomes a Python exception with the same message (std::invalid_argument and
// ccm::MetricFileError: ValueError; other std::exception: RuntimeError). Long computations release
// the GIL; Python callbacks (a Python-defined system, progress) take it back.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <nlohmann/json.hpp>
#include <sstream>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/geodesic_tool.hpp"
#include "ccmkit/offline/metric_io.hpp"
#include "ccmkit/offline/presets.hpp"
#include "ccmkit/offline/synthesis.hpp"
#include "ccmkit/runtime/ccm_feedback.hpp"
#include "ccmkit/runtime/controller.hpp"
#include "ccmkit/runtime/ilqg.hpp"
#include "ccmkit/runtime/system.hpp"
#include "user_system.hpp"

namespace py = pybind11;
using namespace ccmkit;
using Eigen::MatrixXd;
using Eigen::VectorXd;

namespace {

using SystemPtr = std::shared_ptr<runtime::System>;  // pybind11 holders cannot be shared_ptr<const T>

SystemPtr system_by_name(const std::string& name) { return std::const_pointer_cast<runtime::System>(runtime::make_system(name)); }

/// A numpy copy of an Eigen object. Needed wherever an Eigen lvalue goes into a dict or list:
/// pybind11 would otherwise make a numpy view of memory that dies with the C++ object.
template <class E>
py::object copy_array(const E& e) {
  return py::cast(typename E::PlainObject(e));
}

/// A 2-D array (rows = time) as a vector of rows, each with `cols` entries.
std::vector<VectorXd> rows_of(const py::object& obj, Eigen::Index cols, const std::string& what, bool allow_empty = false) {
  std::vector<VectorXd> out;
  if (obj.is_none()) {
    if (allow_empty) return out;
    throw std::invalid_argument(what + " is None, expected a 2-D array");
  }
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a) throw py::type_error(what + ": expected an array of floats");
  if (a.ndim() != 2)
    throw std::invalid_argument(what + " has " + std::to_string(a.ndim()) + " dimensions, expected 2 (rows x " +
                                std::to_string(cols) + ")");
  if (a.shape(1) != cols)
    throw std::invalid_argument(what + " has " + std::to_string(a.shape(1)) + " columns, expected " + std::to_string(cols));
  if (a.shape(0) == 0 && !allow_empty) throw std::invalid_argument(what + " has no rows");
  const auto r = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i) {
    VectorXd v(cols);
    for (Eigen::Index j = 0; j < cols; ++j) v(j) = r(i, j);
    out.push_back(v);
  }
  return out;
}

MatrixXd stack(const std::vector<VectorXd>& rows, Eigen::Index cols) {
  MatrixXd M(static_cast<Eigen::Index>(rows.size()), cols);
  for (std::size_t i = 0; i < rows.size(); ++i) M.row(static_cast<Eigen::Index>(i)) = rows[i].transpose();
  return M;
}

/// T x rows x cols array of matrices.
py::array_t<double> stack3(const std::vector<MatrixXd>& Ms, Eigen::Index rows, Eigen::Index cols) {
  py::array_t<double> out({static_cast<py::ssize_t>(Ms.size()), static_cast<py::ssize_t>(rows), static_cast<py::ssize_t>(cols)});
  auto w = out.mutable_unchecked<3>();
  for (std::size_t t = 0; t < Ms.size(); ++t)
    for (Eigen::Index i = 0; i < rows; ++i)
      for (Eigen::Index j = 0; j < cols; ++j) w(static_cast<py::ssize_t>(t), i, j) = Ms[t](i, j);
  return out;
}

/// A system argument: a name or a System.
SystemPtr as_system(const py::object& obj) {
  if (py::isinstance<py::str>(obj)) return system_by_name(obj.cast<std::string>());
  try {
    return obj.cast<SystemPtr>();
  } catch (const py::cast_error&) {
    throw py::type_error("expected a built-in system (its name or a ccmkit.System); Python-defined systems "
                         "(ccmkit.UserSystem) are accepted by synthesize and Metric.verify only");
  }
}

/// The progress callback as a std::function that takes the GIL.
std::function<void(const std::string&)> progress_function(const py::object& progress) {
  if (progress.is_none()) return {};
  if (!PyCallable_Check(progress.ptr())) throw std::invalid_argument("progress is neither None nor callable");
  auto p = std::make_shared<py::object>(progress);
  return [p](const std::string& line) {
    py::gil_scoped_acquire gil;
    (*p)(line);
  };
}

py::dict certificate_dict(const offline::CertificateResult& c) {
  py::dict d;
  d["points_checked"] = c.points_checked;
  d["worst_margin"] = c.worst_margin;
  d["worst_point"] = copy_array(c.worst_point);
  d["worst_condition_margin"] = c.worst_condition_margin;
  d["worst_lower_margin"] = c.worst_lower_margin;
  d["worst_upper_margin"] = c.worst_upper_margin;
  d["w_min"] = c.w_min;
  d["w_max"] = c.w_max;
  d["passed"] = c.passed();
  return d;
}

/// Fills the file's certificate block from a dense check (as offline::certify_file_data does for
/// built-in systems, including raising w_upper to the largest eigenvalue found when only that fails).
template <class Verify>
offline::CertificateResult certify_into(ccm::MetricFileData& data, Verify verify, const std::string& command) {
  offline::CertificateResult c = verify(data);
  if (c.worst_upper_margin < 0.0) {
    data.w_upper = c.w_max * (1.0 + 1e-6);
    c = verify(data);
  }
  data.certificate.points_checked = c.points_checked;
  data.certificate.worst_margin = c.worst_margin;
  data.certificate.worst_point = c.worst_point;
  data.certificate.condition_number = data.w_upper / data.w_lower;
  data.certificate.date = offline::utc_now_iso8601();
  data.certificate.command = command;
  data.certificate.checker = "ccmkit-dense-check v1";
  return c;
}

offline::CertificateResult verify_data(const ccm::MetricFileData& data, const py::object& system,
                                       offline::CertifySettings settings) {
  if (!system.is_none() && py::isinstance<python::UserSystem>(system)) {
    const auto& us = system.cast<const python::UserSystem&>();
    settings.threads = 1;  // Python callbacks: the GIL serialises them anyway, and errors propagate
    py::gil_scoped_release release;
    return python::verify_metric_for(data, us, settings);
  }
  if (!system.is_none()) {
    const SystemPtr sys = as_system(system);
    ccm::validate_metric_data(data, ccm::SystemSignature{sys->name(), sys->nx(), sys->nu()});
  }
  py::gil_scoped_release release;
  return offline::verify_metric(data, settings);
}

/// Evaluates W(x) of file data (raw coordinates).
MatrixXd metric_W(const ccm::MetricFileData& d, const VectorXd& x) {
  if (x.size() != d.nx)
    throw std::invalid_argument("Metric.W: x has " + std::to_string(x.size()) + " entries, expected nx = " + std::to_string(d.nx));
  if (!x.allFinite()) throw std::invalid_argument("Metric.W: x has non-finite entries");
  MatrixXd W = MatrixXd::Zero(d.nx, d.nx);
  for (std::size_t i = 0; i < d.exponents.size(); ++i) {
    double m = 1;
    for (std::size_t a = 0; a < d.depends_on.size(); ++a) m *= std::pow(x(d.depends_on[a]), d.exponents[i][a]);
    W += m * d.coefficients[i];
  }
  return W;
}

struct PyStepReport {
  runtime::StepReport r;
  py::dict to_dict() const {
    py::dict d, l;
    d["u_applied"] = copy_array(r.u_applied);
    d["x_nominal"] = copy_array(r.x_nominal);
    d["u_nominal"] = copy_array(r.u_nominal);
    d["free_energy_real"] = r.free_energy_real;
    d["free_energy_nominal"] = r.free_energy_nominal;
    d["std_error_real"] = r.std_error_real;
    d["std_error_nominal"] = r.std_error_nominal;
    d["effective_samples"] = r.effective_samples;
    d["candidate"] = r.candidate;
    d["nominal_reset"] = r.nominal_reset;
    l["alpha_minus_free_energy_nominal"] = r.lemma3.alpha_minus_free_energy_nominal;
    l["alpha_minus_free_energy_real"] = r.lemma3.alpha_minus_free_energy_real;
    l["mc_error_bound"] = r.lemma3.mc_error_bound;
    l["gamma"] = r.lemma3.gamma;
    l["growth_factor"] = r.lemma3.growth_factor;
    l["d_f"] = r.lemma3.d_f;
    l["rhs"] = r.lemma3.rhs;
    l["rhs_proof"] = r.lemma3.rhs_proof;
    d["lemma3"] = l;
    return d;
  }
};

}  // namespace

PYBIND11_MODULE(_ccmkit, m) {
  m.doc() = "ccmkit: control contraction metrics, iLQG and Robust MPPI (C++ core, pybind11 bindings)";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const std::out_of_range& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  // ---- systems -------------------------------------------------------------------------------
  py::class_<runtime::SystemInfo>(m, "SystemInfo", "Registry entry of a built-in system")
      .def_readonly("name", &runtime::SystemInfo::name)
      .def_readonly("nx", &runtime::SystemInfo::nx)
      .def_readonly("nu", &runtime::SystemInfo::nu)
      .def_readonly("description", &runtime::SystemInfo::description)
      .def_readonly("state_lower", &runtime::SystemInfo::state_lower)
      .def_readonly("state_upper", &runtime::SystemInfo::state_upper)
      .def_readonly("control_lower", &runtime::SystemInfo::control_lower)
      .def_readonly("control_upper", &runtime::SystemInfo::control_upper)
      .def("__repr__", [](const runtime::SystemInfo& i) {
        return "SystemInfo('" + i.name + "', nx=" + std::to_string(i.nx) + ", nu=" + std::to_string(i.nu) + ")";
      });
  m.def("systems", &runtime::system_registry, "The built-in systems (registry order)");

  py::class_<runtime::System, SystemPtr>(m, "System", "A built-in system: xdot = f(x) + B(x) u")
      .def(py::init(&system_by_name), py::arg("name"))
      .def_property_readonly("name", &runtime::System::name)
      .def_property_readonly("nx", &runtime::System::nx)
      .def_property_readonly("nu", &runtime::System::nu)
      .def_property_readonly("info", &runtime::System::info)
      .def_property_readonly("description", [](const runtime::System& s) { return s.info().description; })
      .def_property_readonly("state_lower", [](const runtime::System& s) { return s.info().state_lower; })
      .def_property_readonly("state_upper", [](const runtime::System& s) { return s.info().state_upper; })
      .def_property_readonly("control_lower", [](const runtime::System& s) { return s.info().control_lower; })
      .def_property_readonly("control_upper", [](const runtime::System& s) { return s.info().control_upper; })
      .def("f", &runtime::System::f, py::arg("x"), "Drift f(x)")
      .def("B", &runtime::System::B, py::arg("x"), "Input matrix B(x), nx x nu")
      .def("A", &runtime::System::A, py::arg("x"), "A(x) = df/dx, nx x nx")
      .def("B_perp", &runtime::System::B_perp, "Annihilator of B: B_perp^T B = 0, orthonormal columns")
      .def("dynamics", &runtime::System::dynamics, py::arg("x"), py::arg("u"), "f(x) + B(x) u")
      .def(
          "step",
          [](const runtime::System& s, const VectorXd& x, const VectorXd& u, double dt, const std::string& integ) {
            return s.step(x, u, dt, runtime::parse_integrator(integ));
          },
          py::arg("x"), py::arg("u"), py::arg("dt"), py::arg("integrator") = "euler",
          "x_{t+1} with u held over dt (integrator 'euler' or 'rk4')")
      .def("__repr__", [](const runtime::System& s) { return "System('" + s.name() + "')"; });

  py::class_<python::UserSystem>(m, "UserSystem",
                                 "A system defined in Python for synthesis and verification: xdot = f(x) + B u, B constant")
      .def(py::init(&python::make_user_system), py::arg("name"), py::arg("nx"), py::arg("nu"), py::arg("f"), py::arg("B"),
           py::arg("state_lower"), py::arg("state_upper"), py::arg("A") = py::none(),
           py::arg("control_lower") = VectorXd(), py::arg("control_upper") = VectorXd(), py::arg("fd_step") = 1e-6,
           "f(x) -> (nx,), A(x) -> (nx, nx) or None for central finite differences of f")
      .def_property_readonly("name", [](const python::UserSystem& u) { return u.model.name; })
      .def_property_readonly("nx", [](const python::UserSystem& u) { return u.model.nx; })
      .def_property_readonly("nu", [](const python::UserSystem& u) { return u.model.nu; })
      .def_property_readonly("B_perp", [](const python::UserSystem& u) { return u.model.B_perp; })
      .def_property_readonly("state_lower", [](const python::UserSystem& u) { return u.model.lower; })
      .def_property_readonly("state_upper", [](const python::UserSystem& u) { return u.model.upper; })
      .def_property_readonly("analytic_jacobian", [](const python::UserSystem& u) { return u.analytic_jacobian; })
      .def("f", [](const python::UserSystem& u, const VectorXd& x) { return u.model.f(x); }, py::arg("x"))
      .def("A", [](const python::UserSystem& u, const VectorXd& x) { return u.model.A(x); }, py::arg("x"))
      .def("B", [](const python::UserSystem& u) { return u.model.B; })
      .def("__repr__", [](const python::UserSystem& u) { return "UserSystem('" + u.model.name + "')"; });

  // ---- metric files ---------------------------------------------------------------------------
  py::class_<offline::CertifySettings>(m, "CertifySettings", "Dense certificate: grid, Halton points and vertices")
      .def(py::init<>())
      .def_readwrite("quasi_random_points", &offline::CertifySettings::quasi_random_points)
      .def_readwrite("grid_budget", &offline::CertifySettings::grid_budget)
      .def_readwrite("vertices", &offline::CertifySettings::vertices)
      .def_readwrite("threads", &offline::CertifySettings::threads)
      .def_readwrite("keep_worst", &offline::CertifySettings::keep_worst)
      .def_readwrite("grid_dims", &offline::CertifySettings::grid_dims);

  py::class_<ccm::MetricFileData>(m, "Metric", "A dual metric W(x) with its certificate (metric file format v1)")
      .def_readwrite("system_name", &ccm::MetricFileData::system_name)
      .def_readonly("nx", &ccm::MetricFileData::nx)
      .def_readonly("nu", &ccm::MetricFileData::nu)
      .def_readonly("depends_on", &ccm::MetricFileData::depends_on)
      .def_readonly("exponents", &ccm::MetricFileData::exponents)
      .def_readonly("coefficients", &ccm::MetricFileData::coefficients)
      .def_property_readonly("has_rho", [](const ccm::MetricFileData& d) { return d.rho.has_value(); })
      .def_readonly("lambda_", &ccm::MetricFileData::lambda, "certified contraction rate [1/s]")
      .def_readonly("eps", &ccm::MetricFileData::eps)
      .def_readonly("w_lower", &ccm::MetricFileData::w_lower)
      .def_readonly("w_upper", &ccm::MetricFileData::w_upper)
      .def_readonly("region_lower", &ccm::MetricFileData::region_lower)
      .def_readonly("region_upper", &ccm::MetricFileData::region_upper)
      .def_property_readonly("certificate",
                             [](const ccm::MetricFileData& d) {
                               py::dict c;
                               c["points_checked"] = d.certificate.points_checked;
                               c["worst_margin"] = d.certificate.worst_margin;
                               c["worst_point"] = copy_array(d.certificate.worst_point);
                               c["condition_number"] = d.certificate.condition_number;
                               c["date"] = d.certificate.date;
                               c["command"] = d.certificate.command;
                               c["checker"] = d.certificate.checker;
                               return c;
                             })
      .def("W", &metric_W, py::arg("x"), "W(x), nx x nx")
      .def("save", &ccm::save_metric_file, py::arg("path"), "Validates, then writes the metric file (JSON)")
      .def("to_json", [](const ccm::MetricFileData& d) { return ccm::to_metric_json(d).dump(2); })
      .def(
          "verify",
          [](const ccm::MetricFileData& d, const py::object& system, long points, int threads) {
            offline::CertifySettings s;
            s.quasi_random_points = points;
            s.threads = threads;
            return certificate_dict(verify_data(d, system, s));
          },
          py::arg("system") = py::none(), py::arg("points") = 100000, py::arg("threads") = 2,
          "Dense certificate at the file's lambda, eps, bounds and region (built-in system of the file, or the "
          "given UserSystem); returns a dict with 'passed' and the worst margins")
      .def(
          "geodesic",
          [](const ccm::MetricFileData& d, const VectorXd& from, const VectorXd& to, int degree, int nodes, int samples,
             const std::string& backend) {
            ccm::GeodesicSettings g;
            g.degree = degree;
            g.nodes = nodes;
            const auto r = offline::compute_geodesic(d, from, to, g, offline::parse_geodesic_backend(backend), samples);
            py::dict out;
            out["energy"] = r.energy;
            out["straight_line_energy"] = r.straight_line_energy;
            out["validity"] = r.validity;
            out["converged"] = r.converged;
            out["metric_positive_definite"] = r.metric_positive_definite;
            out["iterations"] = r.iterations;
            out["s"] = VectorXd(Eigen::Map<const VectorXd>(r.s.data(), static_cast<Eigen::Index>(r.s.size())));
            out["gamma"] = stack(r.gamma, d.nx);
            out["gamma_s"] = stack(r.gamma_s, d.nx);
            return out;
          },
          py::arg("x_from"), py::arg("x_to"), py::arg("degree") = 3, py::arg("nodes") = 8, py::arg("samples") = 21,
          py::arg("backend") = "builtin",
          "Geodesic from x_from (s = 0) to x_to (s = 1): energy, straight-line energy and the curve (samples x nx)")
      .def("__repr__", [](const ccm::MetricFileData& d) {
        return "Metric('" + d.system_name + "', lambda=" + std::to_string(d.lambda) + ", terms=" +
               std::to_string(d.exponents.size()) + ")";
      });
  m.def(
      "load_metric",
      [](const std::string& path, const py::object& system) {
        if (system.is_none()) return ccm::load_metric_file(path);
        if (py::isinstance<python::UserSystem>(system)) {
          const auto& u = system.cast<const python::UserSystem&>().model;
          return ccm::load_metric_file(path, ccm::SystemSignature{u.name, u.nx, u.nu});
        }
        const SystemPtr s = as_system(system);
        return ccm::load_metric_file(path, ccm::SystemSignature{s->name(), s->nx(), s->nu()});
      },
      py::arg("path"), py::arg("system") = py::none(),
      "Loads and validates a metric file; with `system`, also checks it is for that system");
  m.def("parse_metric", [](const std::string& text) { return ccm::parse_metric_string(text); }, py::arg("text"));

  // ---- synthesis ------------------------------------------------------------------------------
  py::class_<offline::SynthesisSettings>(m, "SynthesisSettings", "Offline CCM synthesis settings (offline/synthesis.hpp)")
      .def(py::init<>())
      .def_readwrite("metric_states", &offline::SynthesisSettings::metric_states)
      .def_readwrite("degree", &offline::SynthesisSettings::degree)
      .def_readwrite("rho_form", &offline::SynthesisSettings::rho_form)
      .def_readwrite("rho_degree", &offline::SynthesisSettings::rho_degree)
      .def_readwrite("region_lower", &offline::SynthesisSettings::region_lower)
      .def_readwrite("region_upper", &offline::SynthesisSettings::region_upper)
      .def_readwrite("lambda_", &offline::SynthesisSettings::lambda, "> 0: fixed rate; 0: bisection")
      .def_readwrite("lambda_min", &offline::SynthesisSettings::lambda_min)
      .def_readwrite("lambda_max", &offline::SynthesisSettings::lambda_max)
      .def_readwrite("bisection_steps", &offline::SynthesisSettings::bisection_steps)
      .def_readwrite("condition_cap", &offline::SynthesisSettings::condition_cap)
      .def_readwrite("eps", &offline::SynthesisSettings::eps)
      .def_readwrite("w_lower", &offline::SynthesisSettings::w_lower)
      .def_readwrite("initial_grid", &offline::SynthesisSettings::initial_grid)
      .def_readwrite("bound_grid", &offline::SynthesisSettings::bound_grid)
      .def_readwrite("max_exchange_rounds", &offline::SynthesisSettings::max_exchange_rounds)
      .def_readwrite("ipopt_max_iterations", &offline::SynthesisSettings::ipopt_max_iterations)
      .def_readwrite("certify", &offline::SynthesisSettings::certify)
      .def_readwrite("verbosity", &offline::SynthesisSettings::verbosity);
  m.def("default_synthesis_settings", &offline::default_synthesis_settings, py::arg("system"),
        "The CLI's default settings for a built-in system");

  py::class_<offline::SynthesisResult>(m, "SynthesisResult")
      .def_readonly("certified", &offline::SynthesisResult::certified)
      .def_readonly("message", &offline::SynthesisResult::message)
      .def_readonly("lambda_", &offline::SynthesisResult::lambda)
      .def_readonly("w_upper", &offline::SynthesisResult::w_upper)
      .def_readonly("nlp_solves", &offline::SynthesisResult::nlp_solves)
      .def_readonly("seconds", &offline::SynthesisResult::seconds)
      .def_property_readonly("certificate",
                             [](const offline::SynthesisResult& r) { return certificate_dict(r.certificate); });

  m.def(
      "synthesize",
      [](const py::object& system, offline::SynthesisSettings settings, const py::object& progress,
         const std::string& command) {
        settings.progress = progress_function(progress);
        const bool user = py::isinstance<python::UserSystem>(system);
        offline::SystemModel model;
        if (user) {
          model = system.cast<const python::UserSystem&>().model;
          settings.certify.threads = 1;  // Python callbacks (see verify)
        } else {
          model = offline::system_model_by_name(as_system(system)->name());
        }
        offline::SynthesisResult r;
        ccm::MetricFileData data;
        offline::CertificateResult file_cert;
        {
          py::gil_scoped_release release;
          r = offline::synthesize(model, settings);
          if (r.certified) {
            data = offline::to_metric_file_data(r, model);
            if (user) {
              const auto& us = system.cast<const python::UserSystem&>();  // no Python API call: a C++ reference
              file_cert = certify_into(
                  data, [&](const ccm::MetricFileData& d) { return python::verify_metric_for(d, us, settings.certify); },
                  command);
            } else {
              file_cert = offline::certify_file_data(data, settings.certify, command);
            }
          }
        }
        py::dict out;
        out["result"] = r;
        out["metric"] = r.certified ? py::cast(data) : py::none();
        out["file_certificate"] = r.certified ? py::object(certificate_dict(file_cert)) : py::none();
        return out;
      },
      py::arg("system"), py::arg("settings"), py::arg("progress") = py::none(), py::arg("command") = "ccmkit.synthesize (Python)",
      "Synthesises and certifies a metric; returns {'result', 'metric' (None unless certified), 'file_certificate'}");

  // ---- iLQG -----------------------------------------------------------------------------------
  py::class_<ilqg::IlqgSettings>(m, "IlqgSettings")
      .def(py::init<>())
      .def_readwrite("max_iterations", &ilqg::IlqgSettings::max_iterations)
      .def_readwrite("tolerance", &ilqg::IlqgSettings::tolerance)
      .def_readwrite("regularization_init", &ilqg::IlqgSettings::regularization_init);
  m.def(
      "ilqg_solve",
      [](const py::object& system, const VectorXd& x0, const py::object& us_init, const py::object& Q,
         const py::object& R, const py::object& Qf, const py::object& x_ref, const py::object& u_ref, double dt,
         const std::string& integrator, bool control_limits, const ilqg::IlqgSettings& settings) {
        const SystemPtr sys = as_system(system);
        runtime::IlqgProblem p;
        p.dt = dt;
        p.integrator = runtime::parse_integrator(integrator);
        if (!Q.is_none()) p.Q = Q.cast<MatrixXd>();
        if (!R.is_none()) p.R = R.cast<MatrixXd>();
        if (!Qf.is_none()) p.Qf = Qf.cast<MatrixXd>();
        p.x_ref = rows_of(x_ref, sys->nx(), "ilqg_solve: x_ref", true);
        p.u_ref = rows_of(u_ref, sys->nu(), "ilqg_solve: u_ref", true);
        p.control_limits = control_limits;
        p.settings = settings;
        const auto us = rows_of(us_init, sys->nu(), "ilqg_solve: us_init");
        runtime::IlqgSolution s;
        {
          py::gil_scoped_release release;
          s = runtime::ilqg_solve(*sys, x0, us, p);
        }
        py::dict out;
        out["xs"] = stack(s.xs, sys->nx());
        out["us"] = stack(s.us, sys->nu());
        out["K"] = stack3(s.K, sys->nu(), sys->nx());
        out["cost"] = s.cost;
        out["cost_history"] = s.cost_history;
        out["iterations"] = s.iterations;
        out["stop_reason"] = s.stop_reason;
        out["converged"] = s.converged;
        return out;
      },
      py::arg("system"), py::arg("x0"), py::arg("us_init"), py::arg("Q") = py::none(), py::arg("R") = py::none(),
      py::arg("Qf") = py::none(), py::arg("x_ref") = py::none(), py::arg("u_ref") = py::none(), py::arg("dt") = 0.02,
      py::arg("integrator") = "euler", py::arg("control_limits") = true, py::arg("settings") = ilqg::IlqgSettings{},
      "iLQG from x0 with the initial controls us_init (T x nu); x_ref/u_ref: rows per step (last one held)");
  m.def(
      "tracking_gains",
      [](const py::object& system, const py::object& xs, const py::object& us, const py::object& Q, const py::object& R,
         const py::object& Qf, double dt, const std::string& integrator) {
        const SystemPtr sys = as_system(system);
        const MatrixXd Qm = Q.is_none() ? MatrixXd() : Q.cast<MatrixXd>();
        const MatrixXd Rm = R.is_none() ? MatrixXd() : R.cast<MatrixXd>();
        const MatrixXd Qfm = Qf.is_none() ? MatrixXd() : Qf.cast<MatrixXd>();
        const auto K = runtime::tracking_gains(*sys, rows_of(xs, sys->nx(), "tracking_gains: xs"),
                                               rows_of(us, sys->nu(), "tracking_gains: us"), Qm, Rm, Qfm, dt,
                                               runtime::parse_integrator(integrator));
        return stack3(K, sys->nu(), sys->nx());
      },
      py::arg("system"), py::arg("xs"), py::arg("us"), py::arg("Q") = py::none(), py::arg("R") = py::none(),
      py::arg("Qf") = py::none(), py::arg("dt") = 0.02, py::arg("integrator") = "euler",
      "Time-varying LQR gains K_t (T x nu x nx, du = K dx) along xs (T+1 x nx), us (T x nu)");

  // ---- CCM feedback ---------------------------------------------------------------------------
  py::class_<runtime::CcmFeedbackReport>(m, "CcmFeedbackReport")
      .def_readonly("k", &runtime::CcmFeedbackReport::k)
      .def_readonly("k_unsaturated", &runtime::CcmFeedbackReport::k_unsaturated)
      .def_readonly("energy", &runtime::CcmFeedbackReport::energy)
      .def_readonly("rate_without_feedback", &runtime::CcmFeedbackReport::rate_without_feedback)
      .def_readonly("rate_gradient", &runtime::CcmFeedbackReport::rate_gradient)
      .def_readonly("energy_rate", &runtime::CcmFeedbackReport::energy_rate)
      .def_readonly("validity", &runtime::CcmFeedbackReport::validity)
      .def_readonly("geodesic_iterations", &runtime::CcmFeedbackReport::geodesic_iterations)
      .def_readonly("geodesic_converged", &runtime::CcmFeedbackReport::geodesic_converged)
      .def_readonly("saturated", &runtime::CcmFeedbackReport::saturated)
      .def_readonly("out_of_region", &runtime::CcmFeedbackReport::out_of_region)
      .def_readonly("valid", &runtime::CcmFeedbackReport::valid);

  auto ccm_options = [](const std::string& law, bool saturate, double lambda, int degree, int nodes) {
    runtime::CcmFeedbackOptions o;
    o.law = runtime::parse_ccm_law(law);
    o.saturate = saturate;
    o.lambda = lambda;
    o.geodesic.degree = degree;
    o.geodesic.nodes = nodes;
    runtime::validate_ccm_options(o);
    return o;
  };
  py::class_<runtime::CcmFeedback>(m, "CcmFeedback", "CCM tracking feedback u = u_nom + k (capacity follows the metric)")
      .def(py::init([ccm_options](const py::object& system, const ccm::MetricFileData& metric, const std::string& law,
                                  bool saturate, double lambda, int degree, int nodes) {
             return runtime::CcmFeedback(*as_system(system), metric, ccm_options(law, saturate, lambda, degree, nodes));
           }),
           py::arg("system"), py::arg("metric"), py::arg("law") = "min_norm", py::arg("saturate") = true,
           py::arg("lambda_") = 0.0, py::arg("geodesic_degree") = 3, py::arg("geodesic_nodes") = 8)
      .def("compute", &runtime::CcmFeedback::compute, py::arg("x"), py::arg("x_nom"), py::arg("u_nom"))
      .def("geodesic_energy", &runtime::CcmFeedback::geodesic_energy, py::arg("x_nom"), py::arg("x"),
           "Riemannian energy (squared distance) of the geodesic from x_nom to x")
      .def_property_readonly("capacity", &runtime::CcmFeedback::capacity)
      .def_property_readonly("lambda_", &runtime::CcmFeedback::lambda)
      .def_property_readonly("metric", &runtime::CcmFeedback::metric);
  m.attr("ccm_capacities") = std::vector<int>(runtime::kCcmCapacities.begin(), runtime::kCcmCapacities.end());
  m.attr("gpu_ccm_capacity") = runtime::kGpuCcmCapacity;

  // ---- controllers ----------------------------------------------------------------------------
  py::class_<runtime::ControllerSettings>(m, "ControllerSettings", "MPPI / Tube-MPPI / RMPPI settings")
      .def(py::init<>())
      .def_readwrite("dt", &runtime::ControllerSettings::dt)
      .def_readwrite("samples", &runtime::ControllerSettings::samples)
      .def_readwrite("horizon", &runtime::ControllerSettings::horizon)
      .def_readwrite("lambda_", &runtime::ControllerSettings::lambda)
      .def_readwrite("sigma", &runtime::ControllerSettings::sigma)
      .def_readwrite("beta", &runtime::ControllerSettings::beta)
      .def_readwrite("alpha", &runtime::ControllerSettings::alpha)
      .def_readwrite("candidates", &runtime::ControllerSettings::candidates)
      .def_readwrite("candidate_samples", &runtime::ControllerSettings::candidate_samples)
      .def_readwrite("control_lower", &runtime::ControllerSettings::control_lower)
      .def_readwrite("control_upper", &runtime::ControllerSettings::control_upper)
      .def_readwrite("shift_fill", &runtime::ControllerSettings::shift_fill)
      .def_readwrite("seed", &runtime::ControllerSettings::seed)
      .def_readwrite("threads", &runtime::ControllerSettings::threads)
      .def_readwrite("gpu_ccm_group_size", &runtime::ControllerSettings::gpu_ccm_group_size)
      .def_readwrite("lipschitz_running", &runtime::ControllerSettings::lipschitz_running)
      .def_readwrite("lipschitz_terminal", &runtime::ControllerSettings::lipschitz_terminal)
      .def_readwrite("gamma", &runtime::ControllerSettings::gamma)
      .def_readwrite("tracking_constant", &runtime::ControllerSettings::tracking_constant)
      .def_readwrite("mc_error_bound", &runtime::ControllerSettings::mc_error_bound)
      .def_readwrite("mc_error_sigmas", &runtime::ControllerSettings::mc_error_sigmas)
      .def_readwrite("disturbance_bound", &runtime::ControllerSettings::disturbance_bound);

  py::class_<PyStepReport>(m, "StepReport", "What one controller step reports (attributes, or to_dict())")
      .def_property_readonly("u_applied", [](const PyStepReport& s) { return s.r.u_applied; })
      .def_property_readonly("x_nominal", [](const PyStepReport& s) { return s.r.x_nominal; })
      .def_property_readonly("u_nominal", [](const PyStepReport& s) { return s.r.u_nominal; })
      .def_property_readonly("free_energy_real", [](const PyStepReport& s) { return s.r.free_energy_real; })
      .def_property_readonly("free_energy_nominal", [](const PyStepReport& s) { return s.r.free_energy_nominal; })
      .def_property_readonly("std_error_real", [](const PyStepReport& s) { return s.r.std_error_real; })
      .def_property_readonly("std_error_nominal", [](const PyStepReport& s) { return s.r.std_error_nominal; })
      .def_property_readonly("effective_samples", [](const PyStepReport& s) { return s.r.effective_samples; })
      .def_property_readonly("candidate", [](const PyStepReport& s) { return s.r.candidate; })
      .def_property_readonly("nominal_reset", [](const PyStepReport& s) { return s.r.nominal_reset; })
      .def_property_readonly("lemma3", [](const PyStepReport& s) { return py::object(s.to_dict()["lemma3"]); })
      .def("to_dict", &PyStepReport::to_dict)
      .def("__repr__", [](const PyStepReport& s) {
        std::ostringstream os;
        os << "StepReport(u_applied=" << s.r.u_applied.transpose() << ", free_energy_real=" << s.r.free_energy_real
           << ", nominal_reset=" << (s.r.nominal_reset ? "True" : "False") << ")";
        return os.str();
      });

  py::class_<runtime::Controller>(m, "Controller", "A run-time controller (make_controller)")
      .def(
          "step",
          [](runtime::Controller& c, const VectorXd& x) {
            PyStepReport r;
            py::gil_scoped_release release;
            r.r = c.step(x);
            return r;
          },
          py::arg("x"), "One control step at the measured state x")
      .def("reset", &runtime::Controller::reset)
      .def("set_nominal_state", &runtime::Controller::set_nominal_state, py::arg("x"))
      .def_property_readonly("nominal_state", &runtime::Controller::nominal_state)
      .def_property_readonly("control_sequence", &runtime::Controller::control_sequence)
      .def("set_control_sequence", &runtime::Controller::set_control_sequence, py::arg("U"))
      .def(
          "set_reference",
          [](runtime::Controller& c, const py::object& ref) {
            c.set_reference(rows_of(ref, c.info().nx, "set_reference: reference", true));
          },
          py::arg("reference"))
      .def_property_readonly("iteration", &runtime::Controller::iteration)
      .def_property_readonly("algorithm", [](const runtime::Controller& c) { return runtime::to_string(c.info().algorithm); })
      .def_property_readonly("backend", [](const runtime::Controller& c) { return runtime::to_string(c.info().backend); })
      .def_property_readonly("feedback", [](const runtime::Controller& c) { return runtime::to_string(c.info().feedback); })
      .def_property_readonly("system", [](const runtime::Controller& c) { return c.info().system; })
      .def_property_readonly("horizon", [](const runtime::Controller& c) { return c.info().horizon; })
      .def_property_readonly("ccm_capacity", [](const runtime::Controller& c) { return c.info().ccm_capacity; });

  m.def(
      "make_controller",
      [](const std::string& algorithm, const std::string& backend, const py::object& system, const py::object& Q,
         const py::object& Qf, const py::object& x_ref, const py::object& reference, const std::string& feedback,
         const py::object& feedback_Q, const py::object& feedback_R, const py::object& feedback_Qf,
         const py::object& metric, const std::string& law, bool saturate, double ccm_lambda, int geodesic_degree,
         int geodesic_nodes, const runtime::ControllerSettings& settings) {
        const SystemPtr sys = as_system(system);
        runtime::QuadraticCost cost;
        if (!Q.is_none()) cost.Q = Q.cast<MatrixXd>();
        if (!Qf.is_none()) cost.Qf = Qf.cast<MatrixXd>();
        if (!x_ref.is_none()) cost.x_ref = x_ref.cast<VectorXd>();
        cost.reference = rows_of(reference, sys->nx(), "make_controller: reference", true);
        runtime::FeedbackSpec fb;
        fb.type = runtime::parse_feedback_type(feedback);
        if (!feedback_Q.is_none()) fb.Q = feedback_Q.cast<MatrixXd>();
        if (!feedback_R.is_none()) fb.R = feedback_R.cast<MatrixXd>();
        if (!feedback_Qf.is_none()) fb.Qf = feedback_Qf.cast<MatrixXd>();
        if (fb.type == runtime::FeedbackType::Ccm) {
          if (metric.is_none()) throw std::invalid_argument("make_controller: feedback 'ccm' needs metric=");
          fb.metric = std::make_shared<const ccm::MetricFileData>(metric.cast<ccm::MetricFileData>());
          fb.ccm.law = runtime::parse_ccm_law(law);
          fb.ccm.saturate = saturate;
          fb.ccm.lambda = ccm_lambda;
          fb.ccm.geodesic.degree = geodesic_degree;
          fb.ccm.geodesic.nodes = geodesic_nodes;
        } else if (!metric.is_none()) {
          throw std::invalid_argument("make_controller: metric= is given but feedback is '" + feedback + "' (use feedback='ccm')");
        }
        return runtime::make_controller(runtime::parse_algorithm(algorithm), runtime::parse_backend(backend), *sys, cost,
                                        fb, settings);
      },
      py::arg("algorithm"), py::arg("backend") = "cpu", py::arg("system") = py::none(), py::arg("Q") = py::none(),
      py::arg("Qf") = py::none(), py::arg("x_ref") = py::none(), py::arg("reference") = py::none(),
      py::arg("feedback") = "none", py::arg("feedback_Q") = py::none(), py::arg("feedback_R") = py::none(),
      py::arg("feedback_Qf") = py::none(), py::arg("metric") = py::none(), py::arg("law") = "min_norm",
      py::arg("saturate") = true, py::arg("ccm_lambda") = 0.0, py::arg("geodesic_degree") = 3,
      py::arg("geodesic_nodes") = 8, py::arg("settings") = runtime::ControllerSettings{},
      "MPPI / Tube-MPPI / RMPPI ('mppi', 'tube_mppi', 'rmppi') on a built-in system with feedback 'none', 'ilqg' "
      "or 'ccm' (metric=); cost 1/2 (x - r_t)^T Q (x - r_t) per step, Qf at the end");
  m.def("backend_available", [](const std::string& b) { return runtime::backend_available(runtime::parse_backend(b)); },
        py::arg("backend"), "Whether this build has the back end ('cpu', 'gpu': a CUDA build)");
  m.def(
      "gpu_device_available",
      [] {
        std::string why;
        const bool ok = runtime::gpu_device_available(&why);
        return py::make_tuple(ok, why);
      },
      "(available, reason): whether a GPU controller can be constructed now, and why not");
}
