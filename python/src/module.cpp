// ccmkit._ccmkit: the Python bindings (pybind11). numpy arrays in and out (Eigen's dynamic types);
// every C++ exception becomes a Python exception with the same message (std::invalid_argument and
// ccm::MetricFileError: ValueError; other std::exception: RuntimeError). Long computations release
// the GIL; Python callbacks (a Python-defined system, progress) take it back.
#include <pybind11/eigen.h>
#include <pybind11/functional.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <nlohmann/json.hpp>
#include <atomic>
#include <regex>
#include <chrono>
#include <cmath>
#include <sstream>

#include "ccmkit/ccm/metric_file.hpp"
#include "ccmkit/offline/geodesic_tool.hpp"
#include "ccmkit/offline/metric_io.hpp"
#include "ccmkit/offline/presets.hpp"
#include "ccmkit/offline/synthesis.hpp"
#include "ccmkit/runtime/ccm_feedback.hpp"
#include "ccmkit/runtime/controller.hpp"
#include "ccmkit/runtime/defaults.hpp"
#include "ccmkit/runtime/ilqg.hpp"
#include "ccmkit/runtime/system.hpp"
#include "ccmkit/rmppi/thread_pool.hpp"
#include "ccmkit/systems/interrupt.hpp"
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

// ---- argument checks ------------------------------------------------------------------------
// Every entry point converts its array, system and metric arguments here, so that None or a wrong
// type is a TypeError naming the function and the argument, and a wrong size or a non-finite
// entry a ValueError naming them (pybind11's own conversion errors name neither).

std::string type_name(const py::handle& o) {
  if (o.is_none()) return "None";
  return py::str(py::type::handle_of(o).attr("__name__")).cast<std::string>();
}

[[noreturn]] void type_fail(const std::string& where, const std::string& arg, const std::string& expected,
                            const py::handle& got) {
  throw py::type_error(where + ": " + arg + " must be " + expected + ", got " + type_name(got));
}

/// A float64 array from an array-like of real numbers (None, strings, complex and object arrays refused).
py::array_t<double> real_array(const py::handle& obj, const std::string& where, const std::string& arg,
                               const std::string& expected) {
  if (obj.is_none() || py::isinstance<py::str>(obj) || py::isinstance<py::bytes>(obj) || py::isinstance<py::dict>(obj) ||
      PyCallable_Check(obj.ptr()) || PyComplex_Check(obj.ptr()))
    type_fail(where, arg, expected, obj);
  py::module_ np = py::module_::import("numpy");
  py::object a;
  try {
    a = np.attr("asarray")(obj);
  } catch (const py::error_already_set&) {
    type_fail(where, arg, expected, obj);
  }
  const std::string kind = py::str(a.attr("dtype").attr("kind")).cast<std::string>();
  if (kind != "f" && kind != "i" && kind != "u" && kind != "b") type_fail(where, arg, expected + " (real numbers)", obj);
  return py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
}

/// "where: arg[i] = nan is not finite" for the first non-finite entry (row-major for matrices).
[[noreturn]] void nonfinite_fail(const std::string& where, const std::string& arg, const Eigen::MatrixXd& M) {
  for (Eigen::Index i = 0; i < M.rows(); ++i)
    for (Eigen::Index j = 0; j < M.cols(); ++j)
      if (!std::isfinite(M(i, j))) {
        std::ostringstream os;
        os << where << ": " << arg << "[" << i;
        if (M.cols() > 1) os << ", " << j;
        os << "] = " << M(i, j) << " is not finite";
        throw std::invalid_argument(os.str());
      }
  throw std::invalid_argument(where + ": " + arg + " has non-finite entries");
}

/// A vector of n entries (n < 0: any length), finite unless allow_nonfinite.
VectorXd vector_arg(const py::handle& obj, const std::string& where, const std::string& arg, Eigen::Index n,
                    bool allow_nonfinite = false) {
  const std::string expected =
      n >= 0 ? "a 1-D array of " + std::to_string(n) + " floats" : std::string("a 1-D array of floats");
  if (PyFloat_Check(obj.ptr()) || PyLong_Check(obj.ptr())) {
    if (n != 1) type_fail(where, arg, expected, obj);
  }
  const auto a = real_array(obj, where, arg, expected);
  if (a.ndim() > 1) {
    // (n, 1) and (1, n) column / row vectors are accepted as vectors.
    if (!(a.ndim() == 2 && (a.shape(0) == 1 || a.shape(1) == 1)))
      throw std::invalid_argument(where + ": " + arg + " has " + std::to_string(a.ndim()) + " dimensions, expected " +
                                  expected);
  }
  VectorXd v(a.size());
  const double* d = a.data();
  for (py::ssize_t i = 0; i < a.size(); ++i) v(i) = d[i];
  if (n >= 0 && v.size() != n)
    throw std::invalid_argument(where + ": " + arg + " has " + std::to_string(v.size()) + " entries, expected " +
                                std::to_string(n));
  if (!allow_nonfinite && !v.allFinite()) nonfinite_fail(where, arg, v);
  return v;
}

/// A rows x cols matrix (a negative size: any), finite.
MatrixXd matrix_arg(const py::handle& obj, const std::string& where, const std::string& arg, Eigen::Index rows,
                    Eigen::Index cols) {
  auto size = [](Eigen::Index k) { return k >= 0 ? std::to_string(k) : std::string("n"); };
  const std::string expected = "a 2-D array (" + size(rows) + " x " + size(cols) + ") of floats";
  const auto a = real_array(obj, where, arg, expected);
  if (a.ndim() != 2)
    throw std::invalid_argument(where + ": " + arg + " has " + std::to_string(a.ndim()) + " dimensions, expected " +
                                expected);
  if ((rows >= 0 && a.shape(0) != rows) || (cols >= 0 && a.shape(1) != cols))
    throw std::invalid_argument(where + ": " + arg + " is " + std::to_string(a.shape(0)) + " x " +
                                std::to_string(a.shape(1)) + ", expected " + size(rows) + " x " + size(cols));
  MatrixXd M(a.shape(0), a.shape(1));
  const auto r = a.unchecked<2>();
  for (py::ssize_t i = 0; i < a.shape(0); ++i)
    for (py::ssize_t j = 0; j < a.shape(1); ++j) M(i, j) = r(i, j);
  if (!M.allFinite()) nonfinite_fail(where, arg, M);
  return M;
}

/// An optional square weight matrix (None: the library's default, an empty matrix).
MatrixXd optional_matrix_arg(const py::handle& obj, const std::string& where, const std::string& arg, Eigen::Index n) {
  return obj.is_none() ? MatrixXd() : matrix_arg(obj, where, arg, n, n);
}

/// A 2-D array (rows = time) as a vector of rows, each with `cols` entries; `what` is
/// "function: argument". None is an empty list when allow_empty.
std::vector<VectorXd> rows_of(const py::object& obj, Eigen::Index cols, const std::string& what, bool allow_empty = false) {
  std::vector<VectorXd> out;
  const auto colon = what.find(": ");
  const std::string where = colon == std::string::npos ? what : what.substr(0, colon);
  const std::string arg = colon == std::string::npos ? std::string("argument") : what.substr(colon + 2);
  if (obj.is_none() && allow_empty) return out;
  const auto a = real_array(obj, where, arg, "a 2-D array (rows x " + std::to_string(cols) + ") of floats");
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
    if (!v.allFinite())
      throw std::invalid_argument(what + " has non-finite entries (row " + std::to_string(i) + ")");
    out.push_back(v);
  }
  return out;
}

/// Dense-check points at most (offline::certify_region stores every point, about 100 bytes each).
constexpr long kMaxDensePoints = 20'000'000;

bool is_builtin(const std::string& name) {
  for (const auto& i : runtime::system_registry())
    if (i.name == name) return true;
  return false;
}

std::string builtin_names() {
  std::string names;
  for (const auto& i : runtime::system_registry()) names += (names.empty() ? "'" : ", '") + i.name + "'";
  return names;
}

/// A system argument: a name or a System.
SystemPtr as_system(const py::handle& obj, const std::string& where, const std::string& arg = "system") {
  if (py::isinstance<py::str>(obj)) return system_by_name(obj.cast<std::string>());
  if (py::isinstance<python::UserSystem>(obj))
    throw py::type_error(where + ": " + arg + " is a ccmkit.UserSystem; Python-defined systems are accepted by "
                         "synthesize, load_metric and Metric.verify only (the controllers, iLQG and the CCM feedback "
                         "are compiled for the built-in systems: " + builtin_names() + ")");
  if (!py::isinstance<runtime::System>(obj))
    type_fail(where, arg, "a built-in system name (" + builtin_names() + ") or a ccmkit.System", obj);
  auto sys = obj.cast<SystemPtr>();
  if (!sys) type_fail(where, arg, "a ccmkit.System", obj);
  return sys;
}

/// A metric argument: a ccmkit.Metric, or a path (str or os.PathLike) loaded and checked for `sys`.
ccm::MetricFileData as_metric(const py::handle& obj, const std::string& where, const runtime::System* sys,
                              const std::string& arg = "metric") {
  if (py::isinstance<ccm::MetricFileData>(obj)) return obj.cast<ccm::MetricFileData>();
  if (py::isinstance<py::str>(obj) || py::hasattr(obj, "__fspath__")) {
    const std::string path = py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
    if (sys) return ccm::load_metric_file(path, ccm::SystemSignature{sys->name(), sys->nx(), sys->nu()});
    return ccm::load_metric_file(path);
  }
  type_fail(where, arg, "a ccmkit.Metric (from load_metric or synthesize) or the path of a metric file", obj);
}

/// The result of a model evaluation, refused when not finite (an overflow at an extreme x), so that
/// every call either returns finite numbers or raises.
template <class M>
M finite_result(M value, const std::string& where) {
  if (!value.allFinite())
    throw std::invalid_argument(where + ": the result is not finite at this x (overflow or a singularity of the "
                                "model; the state is far outside the system's box)");
  return value;
}

/// Long decimal expansions in library messages (std::to_string of 1e300) shortened to 6
/// significant digits.
std::string shorten_numbers(const std::string& msg) {
  static const std::regex long_number(R"(-?\d{16,}(\.\d+)?)");
  std::string out;
  auto begin = std::sregex_iterator(msg.begin(), msg.end(), long_number);
  std::size_t last = 0;
  for (auto it = begin; it != std::sregex_iterator(); ++it) {
    out += msg.substr(last, static_cast<std::size_t>(it->position()) - last);
    std::ostringstream os;
    os.precision(6);
    os << std::strtod(it->str().c_str(), nullptr);
    out += os.str();
    last = static_cast<std::size_t>(it->position() + it->length());
  }
  return out + msg.substr(last);
}

/// A non-negative count that fits the library's integer type.
template <class Int>
Int count_arg(const py::handle& obj, const std::string& where, const std::string& arg, long long lo, long long hi) {
  if (obj.is_none() || PyBool_Check(obj.ptr()) || !PyIndex_Check(obj.ptr())) {
    if (PyFloat_Check(obj.ptr())) {
      const double v = obj.cast<double>();
      if (std::isfinite(v) && v == std::floor(v) && v >= double(lo) && v <= double(hi)) return static_cast<Int>(v);
      throw std::invalid_argument(where + ": " + arg + " = " + py::repr(obj).cast<std::string>() + ", expected an integer in " +
                                  std::to_string(lo) + ".." + std::to_string(hi));
    }
    type_fail(where, arg, "an integer", obj);
  }
  const py::int_ i = py::reinterpret_borrow<py::object>(obj);
  long long v;
  try {
    v = i.cast<long long>();
  } catch (const py::cast_error&) {
    throw std::invalid_argument(where + ": " + arg + " is out of range, expected " + std::to_string(lo) + ".." +
                                std::to_string(hi));
  }
  if (v < lo || v > hi)
    throw std::invalid_argument(where + ": " + arg + " = " + std::to_string(v) + ", expected " + std::to_string(lo) +
                                ".." + std::to_string(hi));
  return static_cast<Int>(v);
}

// ---- interruption -----------------------------------------------------------------------------
// The library polls ccmkit::interrupt_requested() (systems/interrupt.hpp). The hook below runs
// Python's signal handlers (PyErr_CheckSignals, with the GIL) when asked on the main thread, at
// most every kSignalCheckInterval; a raised exception (KeyboardInterrupt for Ctrl-C) is kept and
// re-raised when the library's ccmkit::Interrupted reaches the binding. Other threads see the
// request through the flag.

std::atomic<bool> g_interrupt_flag{false};
std::atomic<long long> g_last_signal_check_ns{0};
unsigned long g_main_thread_ident = 0;
PyObject *g_saved_type = nullptr, *g_saved_value = nullptr, *g_saved_traceback = nullptr;  // guarded by the GIL
constexpr long long kSignalCheckIntervalNs = 5'000'000;                                      // 5 ms

bool python_interrupt_hook() {
  if (g_interrupt_flag.load(std::memory_order_relaxed)) return true;
  if (PyThread_get_thread_ident() != g_main_thread_ident) return false;
  const long long now =
      std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch()).count();
  if (now - g_last_signal_check_ns.load(std::memory_order_relaxed) < kSignalCheckIntervalNs) return false;
  g_last_signal_check_ns.store(now, std::memory_order_relaxed);
  if (!Py_IsInitialized()) return false;
  const PyGILState_STATE gil = PyGILState_Ensure();
  bool stop = false;
  if (PyErr_CheckSignals() != 0) {
    Py_XDECREF(g_saved_type);
    Py_XDECREF(g_saved_value);
    Py_XDECREF(g_saved_traceback);
    PyErr_Fetch(&g_saved_type, &g_saved_value, &g_saved_traceback);
    g_interrupt_flag.store(true);
    stop = true;
  }
  PyGILState_Release(gil);
  return stop;
}

/// Set at the start of every long call (with the GIL): forgets an earlier interruption.
struct InterruptScope {
  InterruptScope() {
    g_interrupt_flag.store(false);
    g_last_signal_check_ns.store(0);
    Py_CLEAR(g_saved_type);
    Py_CLEAR(g_saved_value);
    Py_CLEAR(g_saved_traceback);
  }
};

/// The progress callback as a std::function that takes the GIL. Synthesis calls it between NLP
/// solves; it also runs Python's signal handlers there, so Ctrl-C stops a synthesis at the next
/// progress line even when the callback itself does nothing. None: lines are dropped, the signal
/// check still runs.
std::function<void(const std::string&)> progress_function(const py::object& progress, const std::string& where) {
  if (!progress.is_none() && !PyCallable_Check(progress.ptr())) type_fail(where, "progress", "None or a callable", progress);
  auto p = std::make_shared<py::object>(progress);
  return [p](const std::string& line) {
    py::gil_scoped_acquire gil;
    if (!p->is_none()) (*p)(line);
    if (PyErr_CheckSignals() != 0) throw py::error_already_set();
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
    const SystemPtr sys = as_system(system, "Metric.verify");
    ccm::validate_metric_data(data, ccm::SystemSignature{sys->name(), sys->nx(), sys->nu()});
  }
  py::gil_scoped_release release;
  return offline::verify_metric(data, settings);
}

/// Evaluates W(x) of file data (raw coordinates).
MatrixXd metric_W(const ccm::MetricFileData& d, const VectorXd& x) {  // x checked by the caller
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
#define CCMKIT_PY_DICT_ENTRY(type, name, init, doc) d[#name] = r.name;
    CCMKIT_RUNTIME_STEP_REPORT_SCALARS(CCMKIT_PY_DICT_ENTRY)
#undef CCMKIT_PY_DICT_ENTRY
#define CCMKIT_PY_DICT_ENTRY(type, name, init, doc) l[#name] = r.lemma3.name;
    CCMKIT_RUNTIME_LEMMA3_FIELDS(CCMKIT_PY_DICT_ENTRY)
#undef CCMKIT_PY_DICT_ENTRY
    d["lemma3"] = l;
    return d;
  }
};

}  // namespace

PYBIND11_MODULE(_ccmkit, m) {
  m.doc() = "ccmkit: control contraction metrics, iLQG and Robust MPPI (C++ core, pybind11 bindings)";
  g_main_thread_ident = py::module_::import("threading").attr("main_thread")().attr("ident").cast<unsigned long>();
  set_interrupt_hook(&python_interrupt_hook);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const Interrupted& e) {
      // The exception Python's signal handler raised (KeyboardInterrupt for Ctrl-C), else a
      // KeyboardInterrupt naming where the work stopped.
      if (g_saved_type != nullptr) {
        PyErr_Restore(g_saved_type, g_saved_value, g_saved_traceback);
        g_saved_type = g_saved_value = g_saved_traceback = nullptr;
      } else {
        PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
      }
    } catch (const std::invalid_argument& e) {
      PyErr_SetString(PyExc_ValueError, shorten_numbers(e.what()).c_str());
    } catch (const std::out_of_range& e) {
      PyErr_SetString(PyExc_ValueError, shorten_numbers(e.what()).c_str());
    } catch (const std::bad_alloc&) {
      throw;  // pybind11's MemoryError
    } catch (const py::builtin_exception&) {
      throw;  // pybind11's own (type_error, value_error, ...)
    } catch (const py::error_already_set&) {
      throw;  // a Python exception (from a callback) passes through unchanged
    } catch (const std::exception& e) {
      PyErr_SetString(PyExc_RuntimeError, shorten_numbers(e.what()).c_str());
    }
  });
  m.attr("__version__") = CCMKIT_VERSION;
  m.attr("max_threads") = rmppi::ThreadPool::kMaxThreads;
  m.attr("geodesic_state_dimensions") = std::vector<int>{2, 3, 4, 6};

  // ---- systems -------------------------------------------------------------------------------
  py::class_<runtime::SystemInfo>(m, "SystemInfo", "Registry entry of a built-in system (read-only)")
      .def_readonly("name", &runtime::SystemInfo::name, "registry name, e.g. 'manchester3' (str)")
      .def_readonly("nx", &runtime::SystemInfo::nx, "state dimension (int)")
      .def_readonly("nu", &runtime::SystemInfo::nu, "control dimension (int)")
      .def_readonly("description", &runtime::SystemInfo::description, "one line: what the state and control are")
      .def_readonly("state_lower", &runtime::SystemInfo::state_lower,
                    "lower corner of the state box (nx,), raw state units; the default metric region")
      .def_readonly("state_upper", &runtime::SystemInfo::state_upper, "upper corner of the state box (nx,)")
      .def_readonly("control_lower", &runtime::SystemInfo::control_lower,
                    "lower control limits (nu,), raw control units; controllers clamp to them")
      .def_readonly("control_upper", &runtime::SystemInfo::control_upper, "upper control limits (nu,)")
      .def("__repr__", [](const runtime::SystemInfo& i) {
        return "SystemInfo('" + i.name + "', nx=" + std::to_string(i.nx) + ", nu=" + std::to_string(i.nu) + ")";
      });
  m.def("systems", &runtime::system_registry, "The built-in systems' registry entries (list of SystemInfo, registry order)");

  py::class_<runtime::System, SystemPtr>(m, "System",
                                         "A built-in system, continuous time: xdot = f(x) + B(x) u (B constant for "
                                         "every built-in system). System(name) with a name from ccmkit.system_names().")
      .def(py::init([](const py::object& name) {
             if (!py::isinstance<py::str>(name)) type_fail("System", "name", "a built-in system name (" + builtin_names() + ")", name);
             return system_by_name(name.cast<std::string>());
           }),
           py::arg("name"), "The built-in system called `name` (ValueError for an unknown name)")
      .def_property_readonly("name", &runtime::System::name, "registry name (str)")
      .def_property_readonly("nx", &runtime::System::nx, "state dimension (int)")
      .def_property_readonly("nu", &runtime::System::nu, "control dimension (int)")
      .def_property_readonly("info", &runtime::System::info, "the registry entry (SystemInfo)")
      .def_property_readonly("description", [](const runtime::System& s) { return s.info().description; },
                             "one line: what the state and control are")
      .def_property_readonly("state_lower", [](const runtime::System& s) { return s.info().state_lower; },
                             "lower corner of the state box (nx,)")
      .def_property_readonly("state_upper", [](const runtime::System& s) { return s.info().state_upper; },
                             "upper corner of the state box (nx,)")
      .def_property_readonly("control_lower", [](const runtime::System& s) { return s.info().control_lower; },
                             "lower control limits (nu,)")
      .def_property_readonly("control_upper", [](const runtime::System& s) { return s.info().control_upper; },
                             "upper control limits (nu,)")
      .def(
          "f", [](const runtime::System& s, const py::object& x) { return finite_result(s.f(vector_arg(x, "System.f", "x", s.nx())), "System.f"); },
          py::arg("x"), "Drift f(x), (nx,): xdot with u = 0, state units per second")
      .def(
          "B", [](const runtime::System& s, const py::object& x) { return finite_result(s.B(vector_arg(x, "System.B", "x", s.nx())), "System.B"); },
          py::arg("x"), "Input matrix B(x), (nx, nu)")
      .def(
          "A", [](const runtime::System& s, const py::object& x) { return finite_result(s.A(vector_arg(x, "System.A", "x", s.nx())), "System.A"); },
          py::arg("x"), "Jacobian A(x) = df/dx, (nx, nx)")
      .def("B_perp", &runtime::System::B_perp,
           "Annihilator of B, (nx, nx - nu): B_perp^T B = 0, orthonormal columns")
      .def(
          "dynamics",
          [](const runtime::System& s, const py::object& x, const py::object& u) {
            return finite_result(s.dynamics(vector_arg(x, "System.dynamics", "x", s.nx()), vector_arg(u, "System.dynamics", "u", s.nu())), "System.dynamics");
          },
          py::arg("x"), py::arg("u"), "xdot = f(x) + B(x) u, (nx,)")
      .def(
          "step",
          [](const runtime::System& s, const py::object& x, const py::object& u, double dt, const std::string& integ) {
            if (!(dt > 0) || !std::isfinite(dt)) {
              std::ostringstream os;
              os << "System.step: dt = " << dt << ", expected a finite value > 0 [s]";
              throw std::invalid_argument(os.str());
            }
            return finite_result(s.step(vector_arg(x, "System.step", "x", s.nx()), vector_arg(u, "System.step", "u", s.nu()),
                                        dt, runtime::parse_integrator(integ)),
                                 "System.step");
          },
          py::arg("x"), py::arg("u"), py::arg("dt"), py::arg("integrator") = "euler",
          "x after dt seconds with u held constant (integrator 'euler' or 'rk4'), (nx,)")
      .def("__repr__", [](const runtime::System& s) { return "System('" + s.name() + "')"; });

  py::class_<python::UserSystem>(
      m, "UserSystem",
      "A system defined in Python for synthesis and verification: xdot = f(x) + B u with a CONSTANT input matrix B "
      "(nx x nu, full column rank). f(x) -> (nx,) and the optional A(x) = df/dx -> (nx, nx) are Python callables; "
      "without A, A(x) is the central finite difference of f with step fd_step * (1 + |x_j|). state_lower/upper: the "
      "box the metric is synthesised and certified on (raw units). A UserSystem named like a built-in system must "
      "have that system's dynamics (checked at a few points; ValueError otherwise). Not accepted by the controllers, "
      "iLQG or CcmFeedback (compiled for the built-in systems); see the README's Python section.")
      .def(py::init([](const py::object& name, const py::object& nx, const py::object& nu, const py::object& f,
                       const py::object& B, const py::object& state_lower, const py::object& state_upper,
                       const py::object& A, const py::object& control_lower, const py::object& control_upper,
                       const py::object& fd_step) {
             const std::string w = "UserSystem";
             if (!py::isinstance<py::str>(name)) type_fail(w, "name", "a str", name);
             const int n = count_arg<int>(nx, w, "nx", 1, 16);
             const int k = count_arg<int>(nu, w, "nu", 1, 16);
             if (!PyCallable_Check(f.ptr())) type_fail(w, "f", "a callable f(x) -> (nx,) array", f);
             if (!A.is_none() && !PyCallable_Check(A.ptr())) type_fail(w, "A", "None or a callable A(x) -> (nx, nx)", A);
             if (PyCallable_Check(B.ptr()) && !py::hasattr(B, "__array__"))
               throw py::type_error("UserSystem: B must be a constant nx x nu matrix, got a callable: a state-dependent "
                                    "input matrix B(x) is not supported (the synthesis and the certificate assume B "
                                    "constant; freezing B(x) at one state would certify the wrong system)");
             if (PyFloat_Check(fd_step.ptr()) == 0 && PyLong_Check(fd_step.ptr()) == 0) type_fail(w, "fd_step", "a float", fd_step);
             const MatrixXd Bm = matrix_arg(B, w, "B", n, k);
             const VectorXd lo = vector_arg(state_lower, w, "state_lower", n), hi = vector_arg(state_upper, w, "state_upper", n);
             const VectorXd clo = control_lower.is_none() ? VectorXd() : vector_arg(control_lower, w, "control_lower", k, true);
             const VectorXd chi = control_upper.is_none() ? VectorXd() : vector_arg(control_upper, w, "control_upper", k, true);
             auto u = python::make_user_system(name.cast<std::string>(), n, k, f, Bm, lo, hi, A, clo, chi, fd_step.cast<double>());
             python::check_builtin_name(u);
             return u;
           }),
           py::arg("name"), py::arg("nx"), py::arg("nu"), py::arg("f"), py::arg("B"), py::arg("state_lower"),
           py::arg("state_upper"), py::arg("A") = py::none(), py::arg("control_lower") = py::none(),
           py::arg("control_upper") = py::none(), py::arg("fd_step") = 1e-6,
           "f(x) -> (nx,); B constant (nx, nu); A(x) -> (nx, nx) or None for central finite differences of f")
      .def_property_readonly("name", [](const python::UserSystem& u) { return u.model.name; }, "name (str); metric files carry it")
      .def_property_readonly("nx", [](const python::UserSystem& u) { return u.model.nx; }, "state dimension (int)")
      .def_property_readonly("nu", [](const python::UserSystem& u) { return u.model.nu; }, "control dimension (int)")
      .def_property_readonly("B_perp", [](const python::UserSystem& u) { return u.model.B_perp; },
                             "annihilator of B, (nx, nx - nu), orthonormal columns")
      .def_property_readonly("state_lower", [](const python::UserSystem& u) { return u.model.lower; }, "lower corner of the state box (nx,)")
      .def_property_readonly("state_upper", [](const python::UserSystem& u) { return u.model.upper; }, "upper corner of the state box (nx,)")
      .def_property_readonly("analytic_jacobian", [](const python::UserSystem& u) { return u.analytic_jacobian; },
                             "True when A was given (else finite differences of f)")
      .def(
          "f", [](const python::UserSystem& u, const py::object& x) { return u.model.f(vector_arg(x, "UserSystem.f", "x", u.model.nx)); },
          py::arg("x"), "f(x), (nx,), checked for size and finiteness")
      .def(
          "A", [](const python::UserSystem& u, const py::object& x) { return u.model.A(vector_arg(x, "UserSystem.A", "x", u.model.nx)); },
          py::arg("x"), "A(x) = df/dx, (nx, nx): the given A or finite differences of f")
      .def("B", [](const python::UserSystem& u) { return u.model.B; }, "the constant input matrix, (nx, nu)")
      .def("__repr__", [](const python::UserSystem& u) {
        return "UserSystem('" + u.model.name + "', nx=" + std::to_string(u.model.nx) + ", nu=" + std::to_string(u.model.nu) + ")";
      });

  // ---- metric files ---------------------------------------------------------------------------
  py::class_<offline::CertifySettings>(m, "CertifySettings",
                                       "Dense certificate: a tensor grid, Halton points and the box's vertices")
      .def(py::init<>())
      .def_readwrite("quasi_random_points", &offline::CertifySettings::quasi_random_points,
                     "Halton points in the box (int >= 0; at least 1e5 for a certificate)")
      .def_readwrite("grid_budget", &offline::CertifySettings::grid_budget,
                     "tensor grid: the largest g with g^d <= budget per grid dimension (int >= 1)")
      .def_readwrite("vertices", &offline::CertifySettings::vertices, "also check all 2^nx vertices (bool)")
      .def_readwrite("threads", &offline::CertifySettings::threads,
                     "worker threads (int, 1..ccmkit.max_threads; 1 for a UserSystem, whose callbacks hold the GIL)")
      .def_readwrite("keep_worst", &offline::CertifySettings::keep_worst, "worst points of each kind kept (int >= 0)")
      .def_readwrite("grid_dims", &offline::CertifySettings::grid_dims,
                     "state indices of the tensor grid (list of int); empty: the states the conditions depend on");

  py::class_<ccm::MetricFileData>(
      m, "Metric",
      "A dual metric W(x) = sum_i C_i m_i(x) (monomials m_i of the states depends_on) with its certificate: the "
      "contraction condition at rate contraction_rate [1/s] with margin eps and w_lower <= eig W(x) <= w_upper hold "
      "at every checked point of the region (metric file format v1, docs/metric_format.md). Read-only.")
      .def_readonly("system_name", &ccm::MetricFileData::system_name, "name of the system the metric is for (str)")
      .def_readonly("nx", &ccm::MetricFileData::nx, "state dimension (int)")
      .def_readonly("nu", &ccm::MetricFileData::nu, "control dimension (int)")
      .def_readonly("depends_on", &ccm::MetricFileData::depends_on, "state indices W depends on (list of int)")
      .def_readonly("exponents", &ccm::MetricFileData::exponents,
                    "one row per monomial: the exponents of the states in depends_on (list of lists of int)")
      .def_readonly("coefficients", &ccm::MetricFileData::coefficients,
                    "one symmetric (nx, nx) matrix per monomial (list of arrays)")
      .def_property_readonly("has_rho", [](const ccm::MetricFileData& d) { return d.rho.has_value(); },
                             "True when the file has rho(x) for the integral (rho-form) law")
      .def_readonly("contraction_rate", &ccm::MetricFileData::lambda,
                    "certified contraction rate lambda [1/s]: geodesic energy decays like exp(-2 lambda t)")
      .def_readonly("eps", &ccm::MetricFileData::eps, "certified margin on the contraction condition (float >= 0)")
      .def_readonly("w_lower", &ccm::MetricFileData::w_lower, "certified lower bound on the eigenvalues of W(x)")
      .def_readonly("w_upper", &ccm::MetricFileData::w_upper, "certified upper bound on the eigenvalues of W(x)")
      .def_readonly("region_lower", &ccm::MetricFileData::region_lower, "lower corner of the certified region (nx,)")
      .def_readonly("region_upper", &ccm::MetricFileData::region_upper, "upper corner of the certified region (nx,)")
      .def_property_readonly("has_fingerprint", [](const ccm::MetricFileData& d) { return d.fingerprint.has_value(); },
                             "True when the file carries its system's fingerprint (dimensions, box, f and B at probe points)")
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
                               c["digest"] = d.certificate.digest;
                               return c;
                             },
                             "the file's certificate block (dict: points_checked, worst_margin, worst_point, "
                             "condition_number, date, command, checker, digest)")
      .def(
          "W", [](const ccm::MetricFileData& d, const py::object& x) { return finite_result(metric_W(d, vector_arg(x, "Metric.W", "x", d.nx)), "Metric.W"); },
          py::arg("x"), "W(x), (nx, nx), at a state x (raw coordinates)")
      .def(
          "save",
          [](const ccm::MetricFileData& d, const py::object& path) {
            if (!py::isinstance<py::str>(path) && !py::hasattr(path, "__fspath__")) type_fail("Metric.save", "path", "a str or os.PathLike", path);
            ccm::save_metric_file(d, py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>());
          },
          py::arg("path"), "Validates, then writes the metric file (JSON, atomically), with its content digest")
      .def("to_json", [](const ccm::MetricFileData& d) { return ccm::to_metric_json(d).dump(2); },
           "The metric file's JSON text (str)")
      .def(
          "verify",
          [](const ccm::MetricFileData& d, const py::object& system, const py::object& points, const py::object& threads) {
            offline::CertifySettings s;
            s.quasi_random_points = count_arg<long>(points, "Metric.verify", "points", 0, kMaxDensePoints);
            s.threads = count_arg<int>(threads, "Metric.verify", "threads", 1, rmppi::ThreadPool::kMaxThreads);
            InterruptScope scope;
            return certificate_dict(verify_data(d, system, s));
          },
          py::arg("system") = py::none(), py::arg("points") = 100000, py::arg("threads") = 2,
          "Dense certificate at the file's contraction rate, eps, bounds and region, for the built-in system of the "
          "file or the given UserSystem; points: Halton points (0..2e7; the points are stored, about 100 bytes each), threads: 1..ccmkit.max_threads. Returns a "
          "dict with 'passed' and the worst margins. Ctrl-C raises KeyboardInterrupt within a few milliseconds.")
      .def(
          "geodesic",
          [](const ccm::MetricFileData& d, const py::object& from, const py::object& to, const py::object& degree,
             const py::object& nodes, const py::object& samples, const std::string& backend) {
            const std::string w = "Metric.geodesic";
            ccm::GeodesicSettings g;
            g.degree = count_arg<int>(degree, w, "degree", 1, 64);
            g.nodes = count_arg<int>(nodes, w, "nodes", 2, 256);
            const int ns = count_arg<int>(samples, w, "samples", 2, 10000);
            const VectorXd a = vector_arg(from, w, "x_from", d.nx), b = vector_arg(to, w, "x_to", d.nx);
            if (d.nx != 2 && d.nx != 3 && d.nx != 4 && d.nx != 6)
              throw std::invalid_argument(w + ": the geodesic solvers are compiled for state dimensions 2, 3, 4 and 6 "
                                          "(ccmkit.geodesic_state_dimensions, the built-in systems' sizes); this metric "
                                          "has nx = " + std::to_string(d.nx));
            const auto r = offline::compute_geodesic(d, a, b, g, offline::parse_geodesic_backend(backend), ns);
            if (!std::isfinite(r.energy) || !std::isfinite(r.straight_line_energy))
              throw std::invalid_argument(w + ": the energy is not finite (W is not positive definite along the curve: "
                                          "x_from or x_to far outside the metric's region?)");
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
          "Geodesic from x_from (s = 0) to x_to (s = 1) under the metric M = W^-1: a dict with 'energy' (Riemannian "
          "energy = squared length), 'straight_line_energy', 'converged', 's' (samples,) and the curve 'gamma' and its "
          "derivative 'gamma_s' (samples, nx). degree: Chebyshev degree, nodes: quadrature nodes, backend: 'builtin', "
          "'nlopt' or 'ceres'. nx must be one of ccmkit.geodesic_state_dimensions.")
      .def("__repr__", [](const ccm::MetricFileData& d) {
        std::ostringstream os;
        os << "Metric('" << d.system_name << "', contraction_rate=" << d.lambda << ", terms=" << d.exponents.size() << ")";
        return os.str();
      });
  m.def(
      "load_metric",
      [](const py::object& path, const py::object& system, bool trust, const py::object& verify_points) {
        const std::string w = "load_metric";
        if (!py::isinstance<py::str>(path) && !py::hasattr(path, "__fspath__")) type_fail(w, "path", "a str or os.PathLike", path);
        const std::string p = py::str(py::module_::import("os").attr("fspath")(path)).cast<std::string>();
        long points = verify_points.is_none() ? -1 : count_arg<long>(verify_points, w, "verify_points", 0, kMaxDensePoints);
        const ccm::MetricLoadChecks checks = trust ? ccm::MetricLoadChecks::Trust : ccm::MetricLoadChecks::Digest;
        ccm::MetricFileData d;
        if (system.is_none()) {
          d = ccm::load_metric_file(p, std::nullopt, checks);
        } else if (py::isinstance<python::UserSystem>(system)) {
          const auto& u = system.cast<const python::UserSystem&>();
          d = ccm::load_metric_file(p, ccm::SystemSignature{u.model.name, u.model.nx, u.model.nu}, checks);
          if (!trust) python::check_fingerprint(d, u);
        } else {
          const SystemPtr s = as_system(system, w);
          d = ccm::load_metric_file(p, ccm::SystemSignature{s->name(), s->nx(), s->nu()}, checks);
        }
        // Files without a digest (written before format 1.1) get a quick dense re-check of their
        // claims when the system is known (built-in, or the UserSystem given).
        const bool known = !system.is_none() || is_builtin(d.system_name);
        if (points < 0 && !trust && d.certificate.digest.empty() && known) points = 2000;
        if (points > 0 && known) {
          // The first Halton points and the vertices: a subset of the points a certificate of the
          // default settings covered (a coarser grid would add points it did not check).
          offline::CertifySettings s;
          s.quasi_random_points = points;
          s.grid_budget = 1;
          InterruptScope scope;
          const auto c = verify_data(d, system, s);
          if (!c.passed()) {
            std::ostringstream os;
            os << w << ": the certificate of '" << p << "' does not hold: worst margin " << c.worst_margin
               << " (condition " << c.worst_condition_margin << ", w_lower " << c.worst_lower_margin << ", w_upper "
               << c.worst_upper_margin << ") at " << c.points_checked << " points; the file's contraction_rate / eps / "
               << "w_lower / w_upper claim more than the metric gives (edited, or for other dynamics). Re-synthesise, or "
               << "pass trust=True to load it anyway";
            throw ccm::MetricFileError(os.str());
          }
        }
        return d;
      },
      py::arg("path"), py::arg("system") = py::none(), py::kw_only(), py::arg("trust") = false,
      py::arg("verify_points") = py::none(),
      "Loads and validates a metric file (ValueError naming the field). With `system` (a name, System or "
      "UserSystem) it must be for that system: name, dimensions and, when the file has one, the fingerprint of the "
      "dynamics. The certificate's content digest is checked (files that have one); a file without a digest is "
      "re-checked on 2000 dense points when its system is known. verify_points=n re-runs the dense check on n points; "
      "trust=True skips digest, fingerprint and re-check.");
  m.def(
      "parse_metric",
      [](const py::object& text, bool trust) {
        if (!py::isinstance<py::str>(text)) type_fail("parse_metric", "text", "a str (the JSON of a metric file)", text);
        return ccm::parse_metric_string(text.cast<std::string>(), std::nullopt,
                                        trust ? ccm::MetricLoadChecks::Trust : ccm::MetricLoadChecks::Digest);
      },
      py::arg("text"), py::kw_only(), py::arg("trust") = false,
      "A Metric from the JSON text of a metric file (validated; digest and built-in fingerprint checked unless trust=True)");

  // ---- synthesis ------------------------------------------------------------------------------
  py::class_<offline::SynthesisSettings>(m, "SynthesisSettings",
                                         "Offline CCM synthesis settings (defaults per system: default_synthesis_settings)")
      .def(py::init<>())
      .def_readwrite("solver", &offline::SynthesisSettings::solver,
                     "back end: 'sdp' (= 'sdpa', the default: sampled LMIs, SDPA), 'dsdp' (LMIs, DSDP) or 'ipopt' (NLP "
                     "with Cholesky slacks); every back end polls Ctrl-C between solves, Ipopt also per iteration")
      .def_readwrite("time_limit_s", &offline::SynthesisSettings::time_limit_s,
                     "> 0: no new solve starts after this many seconds, the best certified result is kept [s]; 0: none")
      .def_readwrite("killing_samples", &offline::SynthesisSettings::killing_samples,
                     "points where the Killing condition C2 is imposed (SDP back ends, W on actuated states); 0 automatic")
      .def_readwrite("symmetry", &offline::SynthesisSettings::symmetry,
                     "a reflection symmetry of the model, one sign +1/-1 per state (list of int; empty: none): W is "
                     "kept mirror-symmetric and mirrored samples are dropped (SDP back ends); checked against the model")
      .def_readwrite("violators_per_round", &offline::SynthesisSettings::violators_per_round,
                     "worst dense violators (of each kind) added to the samples after a failed check")
      .def_readwrite("local_search_starts", &offline::SynthesisSettings::local_search_starts,
                     "the certificate's local maximisation of the violation starts from this many worst points")
      .def_readwrite("metric_states", &offline::SynthesisSettings::metric_states,
                     "state indices W may depend on (list of int, unactuated states); required unless degree = 0")
      .def_readwrite("degree", &offline::SynthesisSettings::degree, "total degree of W's monomials (0..8)")
      .def_readwrite("rho_form", &offline::SynthesisSettings::rho_form,
                     "also find rho(x) for the rho-form condition (integral law) (bool)")
      .def_readwrite("rho_degree", &offline::SynthesisSettings::rho_degree, "total degree of rho's monomials")
      .def_readwrite("region_lower", &offline::SynthesisSettings::region_lower,
                     "lower corner of the box the certificate is for (nx,), raw coordinates (required)")
      .def_readwrite("region_upper", &offline::SynthesisSettings::region_upper, "upper corner of that box (nx,)")
      .def_readwrite("contraction_rate", &offline::SynthesisSettings::lambda,
                     "contraction rate lambda [1/s]: > 0 fixed; 0 bisection in [contraction_rate_min, contraction_rate_max]")
      .def_readwrite("contraction_rate_min", &offline::SynthesisSettings::lambda_min, "bisection: lowest rate tried [1/s]")
      .def_readwrite("contraction_rate_max", &offline::SynthesisSettings::lambda_max, "bisection: highest rate tried [1/s]")
      .def_readwrite("bisection_steps", &offline::SynthesisSettings::bisection_steps,
                     "bisection steps after contraction_rate_min was certified")
      .def_readwrite("condition_cap", &offline::SynthesisSettings::condition_cap, "largest w_upper / w_lower allowed")
      .def_readwrite("eps", &offline::SynthesisSettings::eps, "certified margin on the condition matrix")
      .def_readwrite("w_lower", &offline::SynthesisSettings::w_lower, "lower bound imposed on the eigenvalues of W")
      .def_readwrite("initial_grid", &offline::SynthesisSettings::initial_grid,
                     "initial condition samples per relevant state (tensor grid)")
      .def_readwrite("bound_grid", &offline::SynthesisSettings::bound_grid, "W-bound samples per metric state")
      .def_readwrite("max_exchange_rounds", &offline::SynthesisSettings::max_exchange_rounds, "NLP solves per rate")
      .def_readwrite("ipopt_max_iterations", &offline::SynthesisSettings::ipopt_max_iterations, "Ipopt iterations per solve")
      .def_readwrite("certify", &offline::SynthesisSettings::certify, "the dense check (CertifySettings)")
      .def_readwrite("verbosity", &offline::SynthesisSettings::verbosity,
                     "0 silent, 1 progress lines (to progress= or stderr), 2 also Ipopt output");
  m.def(
      "default_synthesis_settings",
      [](const py::object& system) {
        if (!py::isinstance<py::str>(system)) type_fail("default_synthesis_settings", "system", "a built-in system name", system);
        return offline::default_synthesis_settings(system.cast<std::string>());
      },
      py::arg("system"), "The command line's default synthesis settings for a built-in system (by name)");

  py::class_<offline::SynthesisResult>(m, "SynthesisResult", "Outcome of synthesize (read-only)")
      .def_readonly("certified", &offline::SynthesisResult::certified, "a rate was certified on the dense set (bool)")
      .def_readonly("message", &offline::SynthesisResult::message, "why not, when not certified (str)")
      .def_readonly("contraction_rate", &offline::SynthesisResult::lambda, "certified contraction rate [1/s]")
      .def_readonly("w_upper", &offline::SynthesisResult::w_upper, "largest eigenvalue of W on the dense set (rounded up)")
      .def_readonly("nlp_solves", &offline::SynthesisResult::nlp_solves, "NLP solves done (int)")
      .def_readonly("solver", &offline::SynthesisResult::solver, "back end that ran: 'sdpa', 'dsdp' or 'ipopt' (str)")
      .def_readonly("solver_iterations", &offline::SynthesisResult::solver_iterations,
                    "interior-point iterations summed over the solves (int)")
      .def_readonly("seconds", &offline::SynthesisResult::seconds, "wall time [s]")
      .def_property_readonly("certificate",
                             [](const offline::SynthesisResult& r) { return certificate_dict(r.certificate); },
                             "the synthesis' own dense check (dict, as Metric.verify returns)");

  m.def(
      "synthesize",
      [](const py::object& system, const py::object& settings_obj, const py::object& progress, const std::string& command) {
        const std::string w = "synthesize";
        if (!py::isinstance<offline::SynthesisSettings>(settings_obj))
          type_fail(w, "settings", "a ccmkit.SynthesisSettings (e.g. default_synthesis_settings(name))", settings_obj);
        offline::SynthesisSettings settings = settings_obj.cast<offline::SynthesisSettings>();
        settings.progress = progress_function(progress, w);
        if (settings.verbosity < 1) settings.verbosity = 1;  // progress lines are where Ctrl-C is noticed
        const bool user = py::isinstance<python::UserSystem>(system);
        offline::SystemModel model;
        if (user) {
          model = system.cast<const python::UserSystem&>().model;
          settings.certify.threads = 1;  // Python callbacks (see verify)
        } else {
          model = offline::system_model_by_name(as_system(system, w)->name());
          if (settings.certify.threads < 1 || settings.certify.threads > rmppi::ThreadPool::kMaxThreads)
            throw std::invalid_argument(w + ": settings.certify.threads = " + std::to_string(settings.certify.threads) +
                                        ", expected 1.." + std::to_string(rmppi::ThreadPool::kMaxThreads));
        }
        offline::SynthesisResult r;
        ccm::MetricFileData data;
        offline::CertificateResult file_cert;
        InterruptScope scope;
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
              // A UserSystem named like a built-in one has its dynamics (checked at construction): the
              // writer then adds the built-in fingerprint.
              if (!is_builtin(us.model.name)) data.fingerprint = python::fingerprint_of(us, data);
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
      "Synthesises and certifies a metric for a built-in system (name or System) or a UserSystem; returns a dict "
      "{'result': SynthesisResult, 'metric': Metric or None unless certified, 'file_certificate': dict or None}. "
      "progress(line) receives each progress line. Ctrl-C raises KeyboardInterrupt at the next progress line or "
      "during the dense checks.");

  // ---- iLQG -----------------------------------------------------------------------------------
  py::class_<ilqg::IlqgSettings>(m, "IlqgSettings", "iLQG solver settings")
      .def(py::init<>())
      .def_readwrite("max_iterations", &ilqg::IlqgSettings::max_iterations, "iterations at most (int >= 1)")
      .def_readwrite("tolerance", &ilqg::IlqgSettings::tolerance,
                     "stop when the expected decrease < tolerance * (1 + |J|)")
      .def_readwrite("regularization_init", &ilqg::IlqgSettings::regularization_init,
                     "initial Levenberg-Marquardt term mu added to Quu (0: none)");
  m.def(
      "ilqg_solve",
      [](const py::object& system, const py::object& x0, const py::object& us_init, const py::object& Q,
         const py::object& R, const py::object& Qf, const py::object& x_ref, const py::object& u_ref, double dt,
         const std::string& integrator, bool control_limits, const py::object& settings) {
        const std::string w = "ilqg_solve";
        const SystemPtr sys = as_system(system, w);
        if (!py::isinstance<ilqg::IlqgSettings>(settings)) type_fail(w, "settings", "a ccmkit.IlqgSettings", settings);
        runtime::IlqgProblem p;
        p.dt = dt;
        p.integrator = runtime::parse_integrator(integrator);
        p.Q = optional_matrix_arg(Q, w, "Q", sys->nx());
        p.R = optional_matrix_arg(R, w, "R", sys->nu());
        p.Qf = optional_matrix_arg(Qf, w, "Qf", sys->nx());
        p.x_ref = rows_of(x_ref, sys->nx(), "ilqg_solve: x_ref", true);
        p.u_ref = rows_of(u_ref, sys->nu(), "ilqg_solve: u_ref", true);
        p.control_limits = control_limits;
        p.settings = settings.cast<ilqg::IlqgSettings>();
        const VectorXd x = vector_arg(x0, w, "x0", sys->nx());
        const auto us = rows_of(us_init, sys->nu(), "ilqg_solve: us_init");
        runtime::IlqgSolution s;
        {
          InterruptScope scope;
          py::gil_scoped_release release;
          s = runtime::ilqg_solve(*sys, x, us, p);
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
      "iLQG on a built-in system from x0 (nx,) with the initial controls us_init (T, nu); cost sum_t 1/2 (x_t - "
      "x_ref_t)^T Q (x_t - x_ref_t) + 1/2 (u_t - u_ref_t)^T R (u_t - u_ref_t), Qf at the end (None: identity); "
      "x_ref/u_ref: rows per step (last one held, None: zero); dt [s]. Returns a dict with 'xs' (T+1, nx), 'us' (T, "
      "nu), 'K' (T, nu, nx), 'cost', 'cost_history', 'iterations', 'stop_reason', 'converged'.");
  m.def(
      "tracking_gains",
      [](const py::object& system, const py::object& xs, const py::object& us, const py::object& Q, const py::object& R,
         const py::object& Qf, double dt, const std::string& integrator) {
        const std::string w = "tracking_gains";
        const SystemPtr sys = as_system(system, w);
        const MatrixXd Qm = optional_matrix_arg(Q, w, "Q", sys->nx());
        const MatrixXd Rm = optional_matrix_arg(R, w, "R", sys->nu());
        const MatrixXd Qfm = optional_matrix_arg(Qf, w, "Qf", sys->nx());
        const auto K = runtime::tracking_gains(*sys, rows_of(xs, sys->nx(), "tracking_gains: xs"),
                                               rows_of(us, sys->nu(), "tracking_gains: us"), Qm, Rm, Qfm, dt,
                                               runtime::parse_integrator(integrator));
        return stack3(K, sys->nu(), sys->nx());
      },
      py::arg("system"), py::arg("xs"), py::arg("us"), py::arg("Q") = py::none(), py::arg("R") = py::none(),
      py::arg("Qf") = py::none(), py::arg("dt") = 0.02, py::arg("integrator") = "euler",
      "Time-varying LQR gains K_t, (T, nu, nx) with du = K_t dx, along xs (T+1, nx) and us (T, nu); Q, R, Qf as in "
      "ilqg_solve (None: identity); dt [s]");

  // ---- CCM feedback ---------------------------------------------------------------------------
  py::class_<runtime::CcmFeedbackReport>(m, "CcmFeedbackReport", "What one CcmFeedback.compute reports (read-only)")
      .def_readonly("k", &runtime::CcmFeedbackReport::k, "feedback k (nu,): u = u_nom + k (saturated when saturate=True)")
      .def_readonly("k_unsaturated", &runtime::CcmFeedbackReport::k_unsaturated, "k before saturation (nu,)")
      .def_readonly("energy", &runtime::CcmFeedbackReport::energy, "Riemannian energy E of the geodesic (squared distance)")
      .def_readonly("rate_without_feedback", &runtime::CcmFeedbackReport::rate_without_feedback,
                    "a in dE/dt + 2 lambda E = a + b^T k")
      .def_readonly("rate_gradient", &runtime::CcmFeedbackReport::rate_gradient, "b in dE/dt + 2 lambda E = a + b^T k (nu,)")
      .def_readonly("energy_rate", &runtime::CcmFeedbackReport::energy_rate,
                    "a + b^T k_unsaturated (<= 0: the contraction rate is achieved)")
      .def_readonly("validity", &runtime::CcmFeedbackReport::validity, "geodesic optimality measure (small is good)")
      .def_readonly("geodesic_iterations", &runtime::CcmFeedbackReport::geodesic_iterations, "solver iterations (int)")
      .def_readonly("geodesic_converged", &runtime::CcmFeedbackReport::geodesic_converged, "the geodesic solve converged")
      .def_readonly("saturated", &runtime::CcmFeedbackReport::saturated, "k was saturated")
      .def_readonly("out_of_region", &runtime::CcmFeedbackReport::out_of_region, "x or x_nom is outside the certified region")
      .def_readonly("valid", &runtime::CcmFeedbackReport::valid, "the report is usable (finite, converged)");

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
  auto deprecated_rate = [](double rate, const py::object& old, const char* old_name, const char* new_name) {
    if (old.is_none()) return rate;
    const std::string msg = std::string(old_name) + " is deprecated; use " + new_name;
    if (PyErr_WarnEx(PyExc_DeprecationWarning, msg.c_str(), 2) != 0) throw py::error_already_set();
    if (!PyFloat_Check(old.ptr()) && !PyLong_Check(old.ptr())) type_fail("CcmFeedback", old_name, "a float", old);
    return old.cast<double>();
  };
  py::class_<runtime::CcmFeedback>(
      m, "CcmFeedback",
      "CCM tracking feedback u = u_nom + k(x, x_nom, u_nom) of a built-in system from a metric (its monomial capacity "
      "follows the metric). law: 'min_norm' (pointwise minimum-norm) or 'integral' (needs rho); contraction_rate: the "
      "rate the law enforces [1/s] (0: the metric's certified rate); geodesic_degree / geodesic_nodes: the geodesic "
      "solver's Chebyshev degree and quadrature nodes.")
      .def(py::init([ccm_options, deprecated_rate](const py::object& system, const py::object& metric,
                                                   const std::string& law, bool saturate, double rate,
                                                   const py::object& lambda_old, int degree, int nodes) {
             const SystemPtr sys = as_system(system, "CcmFeedback");
             const auto data = as_metric(metric, "CcmFeedback", sys.get());
             rate = deprecated_rate(rate, lambda_old, "CcmFeedback(lambda_=...)", "contraction_rate=");
             return runtime::CcmFeedback(*sys, data, ccm_options(law, saturate, rate, degree, nodes));
           }),
           py::arg("system"), py::arg("metric"), py::arg("law") = "min_norm", py::arg("saturate") = true,
           py::arg("contraction_rate") = 0.0, py::arg("lambda_") = py::none(), py::arg("geodesic_degree") = 3,
           py::arg("geodesic_nodes") = 8)
      .def(
          "compute",
          [](runtime::CcmFeedback& c, const py::object& x, const py::object& x_nom, const py::object& u_nom) {
            const auto& d = c.metric();
            const std::string w = "CcmFeedback.compute";
            return c.compute(vector_arg(x, w, "x", d.nx), vector_arg(x_nom, w, "x_nom", d.nx), vector_arg(u_nom, w, "u_nom", d.nu));
          },
          py::arg("x"), py::arg("x_nom"), py::arg("u_nom"),
          "The feedback at the measured state x (nx,), the nominal state x_nom (nx,) and control u_nom (nu,): a CcmFeedbackReport")
      .def(
          "geodesic_energy",
          [](runtime::CcmFeedback& c, const py::object& x_nom, const py::object& x) {
            const auto& d = c.metric();
            const std::string w = "CcmFeedback.geodesic_energy";
            return c.geodesic_energy(vector_arg(x_nom, w, "x_nom", d.nx), vector_arg(x, w, "x", d.nx));
          },
          py::arg("x_nom"), py::arg("x"), "Riemannian energy (squared distance) of the geodesic from x_nom to x")
      .def_property_readonly("capacity", &runtime::CcmFeedback::capacity, "compiled monomial capacity in use (int)")
      .def_property_readonly("contraction_rate", &runtime::CcmFeedback::lambda, "the rate the law enforces [1/s]")
      .def_property_readonly("metric", &runtime::CcmFeedback::metric, "the Metric in use");
  m.attr("ccm_capacities") = std::vector<int>(runtime::kCcmCapacities.begin(), runtime::kCcmCapacities.end());
  m.attr("gpu_ccm_capacity") = runtime::kGpuCcmCapacity;

  // ---- controllers ----------------------------------------------------------------------------
  py::class_<runtime::ControllerSettings>(
      m, "ControllerSettings",
      "MPPI / Tube-MPPI / RMPPI settings (plain fields; keyword construction, repr, copy and pickle from the Python "
      "package). Defaults per built-in system: ccmkit.default_controller_settings(system).")
      .def(py::init<>())
      .def_readwrite("dt", &runtime::ControllerSettings::dt, "model step [s] (> 0)")
      .def_readwrite("samples", &runtime::ControllerSettings::samples, "N, sampled control sequences per step (>= 1)")
      .def_readwrite("horizon", &runtime::ControllerSettings::horizon, "T, steps of the planning horizon (>= 2)")
      .def_readwrite("temperature", &runtime::ControllerSettings::lambda,
                     "MPPI temperature lambda (> 0, cost units): weights exp(-cost / temperature)")
      .def_readwrite("sigma", &runtime::ControllerSettings::sigma,
                     "noise covariance (nu, nu), control units squared; empty: identity")
      .def_readwrite("beta", &runtime::ControllerSettings::beta, "control-cost mixing in [0, 1) (0: none)")
      .def_readwrite("alpha", &runtime::ControllerSettings::alpha,
                     "free-energy threshold (Tube-MPPI, RMPPI; cost units): the nominal state is reset to the measured "
                     "one when the nominal free energy exceeds the real one by more than alpha")
      .def_readwrite("candidates", &runtime::ControllerSettings::candidates, "RMPPI: candidate nominal states R (>= 1)")
      .def_readwrite("candidate_samples", &runtime::ControllerSettings::candidate_samples,
                     "RMPPI: samples per candidate (>= 1)")
      .def_readwrite("control_lower", &runtime::ControllerSettings::control_lower,
                     "lower control limits (nu,); empty: the system's box (always intersected with it)")
      .def_readwrite("control_upper", &runtime::ControllerSettings::control_upper, "upper control limits (nu,); empty: the system's")
      .def_readwrite("shift_fill", &runtime::ControllerSettings::shift_fill,
                     "control appended when the sequence shifts (nu,); empty: zero")
      .def_readwrite("seed", &runtime::ControllerSettings::seed, "noise seed (int >= 0); equal seeds give equal runs")
      .def_readwrite("threads", &runtime::ControllerSettings::threads,
                     "CPU worker threads, caller included (1..ccmkit.max_threads = 256)")
      .def_readwrite("gpu_ccm_group_size", &runtime::ControllerSettings::gpu_ccm_group_size,
                     "GPU, RMPPI with CCM: lanes per sample (1, 4, 8, 16); 0: the back end's default")
      .def_readwrite("lipschitz_running", &runtime::ControllerSettings::lipschitz_running,
                     "Lemma 3: Lipschitz constant of the running cost")
      .def_readwrite("lipschitz_terminal", &runtime::ControllerSettings::lipschitz_terminal,
                     "Lemma 3: Lipschitz constant of the terminal cost")
      .def_readwrite("gamma", &runtime::ControllerSettings::gamma, "Lemma 3: contraction factor per step (0: from the metric)")
      .def_readwrite("tracking_constant", &runtime::ControllerSettings::tracking_constant, "Lemma 3: tracking constant")
      .def_readwrite("mc_error_bound", &runtime::ControllerSettings::mc_error_bound,
                     "Lemma 3: Monte Carlo error bound (< 0: estimated from the samples)")
      .def_readwrite("mc_error_sigmas", &runtime::ControllerSettings::mc_error_sigmas,
                     "Lemma 3: standard errors in the estimated Monte Carlo bound")
      .def_readwrite("disturbance_bound", &runtime::ControllerSettings::disturbance_bound, "Lemma 3: disturbance bound");

  py::class_<PyStepReport>(m, "StepReport", "What one controller step reports (attributes, or to_dict())")
      .def_property_readonly("u_applied", [](const PyStepReport& s) { return s.r.u_applied; }, "control to apply now (nu,)")
      .def_property_readonly("x_nominal", [](const PyStepReport& s) { return s.r.x_nominal; },
                             "nominal state of the step (nx,) (Tube-MPPI / RMPPI; MPPI: the measured state)")
      .def_property_readonly("u_nominal", [](const PyStepReport& s) { return s.r.u_nominal; },
                             "RMPPI: nominal control at x_nominal; MPPI: u_applied; Tube-MPPI: empty")
#define CCMKIT_PY_REPORT_PROPERTY(type, name, init, doc) \
  .def_property_readonly(#name, [](const PyStepReport& s) { return s.r.name; }, doc)
      // every scalar field of runtime::StepReport (runtime/report_fields.hpp)
      CCMKIT_RUNTIME_STEP_REPORT_SCALARS(CCMKIT_PY_REPORT_PROPERTY)
#undef CCMKIT_PY_REPORT_PROPERTY
      .def_property_readonly("lemma3", [](const PyStepReport& s) { return py::object(s.to_dict()["lemma3"]); },
                             "Lemma 3 terms (dict)")
      .def("to_dict", &PyStepReport::to_dict, "All fields as a dict")
      .def("__repr__", [](const PyStepReport& s) {
        std::ostringstream os;
        os << "StepReport(u_applied=" << s.r.u_applied.transpose() << ", free_energy_real=" << s.r.free_energy_real
           << ", nominal_reset=" << (s.r.nominal_reset ? "True" : "False") << ")";
        return os.str();
      });

  py::class_<runtime::Controller>(m, "Controller", "A run-time controller (make_controller)")
      .def(
          "step",
          [](runtime::Controller& c, const py::object& x) {
            const VectorXd xm = vector_arg(x, "Controller.step", "x", c.info().nx);
            PyStepReport r;
            InterruptScope scope;
            py::gil_scoped_release release;
            r.r = c.step(xm);
            return r;
          },
          py::arg("x"),
          "One control step at the measured state x (nx,): a StepReport. Ctrl-C raises KeyboardInterrupt within "
          "milliseconds (CPU back end); the controller is then in an unspecified but valid state: call reset().")
      .def("reset", &runtime::Controller::reset, "Forgets the control sequence and nominal state (as constructed)")
      .def(
          "set_nominal_state",
          [](runtime::Controller& c, const py::object& x) {
            c.set_nominal_state(vector_arg(x, "Controller.set_nominal_state", "x", c.info().nx));
          },
          py::arg("x"), "Sets the nominal state (nx,) (Tube-MPPI, RMPPI)")
      .def_property_readonly("nominal_state", &runtime::Controller::nominal_state, "the nominal state (nx,)")
      .def_property_readonly("control_sequence", &runtime::Controller::control_sequence,
                             "the planned control sequence (horizon, nu)")
      .def(
          "set_control_sequence",
          [](runtime::Controller& c, const py::object& U) {
            c.set_control_sequence(matrix_arg(U, "Controller.set_control_sequence", "U", c.info().horizon, c.info().nu));
          },
          py::arg("U"), "Replaces the planned control sequence (horizon, nu)")
      .def(
          "set_reference",
          [](runtime::Controller& c, const py::object& ref) {
            c.set_reference(rows_of(ref, c.info().nx, "set_reference: reference", true));
          },
          py::arg("reference"), "Reference states r_t, (rows, nx), from the current step on (last row held; None: x_ref)")
      .def_property_readonly("iteration", &runtime::Controller::iteration, "steps taken (int)")
      .def_property_readonly("algorithm", [](const runtime::Controller& c) { return runtime::to_string(c.info().algorithm); },
                             "'mppi', 'tube_mppi' or 'rmppi'")
      .def_property_readonly("backend", [](const runtime::Controller& c) { return runtime::to_string(c.info().backend); },
                             "'cpu' or 'gpu'")
      .def_property_readonly("feedback", [](const runtime::Controller& c) { return runtime::to_string(c.info().feedback); },
                             "'none', 'ilqg' or 'ccm'")
      .def_property_readonly("system", [](const runtime::Controller& c) { return c.info().system; }, "system name (str)")
      .def_property_readonly("horizon", [](const runtime::Controller& c) { return c.info().horizon; }, "T (int)")
      .def_property_readonly("ccm_capacity", [](const runtime::Controller& c) { return c.info().ccm_capacity; },
                             "compiled metric capacity in use (CCM feedback), else 0");

  m.def(
      "make_controller",
      [](const py::object& algorithm, const std::string& backend, const py::object& system, const py::object& Q,
         const py::object& Qf, const py::object& x_ref, const py::object& reference, const std::string& feedback,
         const py::object& feedback_Q, const py::object& feedback_R, const py::object& feedback_Qf,
         const py::object& metric, const std::string& law, bool saturate, double ccm_rate, const py::object& ccm_lambda,
         int geodesic_degree, int geodesic_nodes, const py::object& settings_obj) {
        const std::string w = "make_controller";
        if (!py::isinstance<py::str>(algorithm)) type_fail(w, "algorithm", "'mppi', 'tube_mppi' or 'rmppi'", algorithm);
        if (system.is_none())
          throw py::type_error(w + ": system is None; pass system= a built-in system name (" + builtin_names() +
                               ") or a ccmkit.System");
        const SystemPtr sys = as_system(system, w);
        runtime::ControllerSettings settings;
        if (settings_obj.is_none()) {
          settings = runtime::default_controller_settings(sys->name());
        } else if (py::isinstance<runtime::ControllerSettings>(settings_obj)) {
          settings = settings_obj.cast<runtime::ControllerSettings>();
        } else {
          type_fail(w, "settings", "None (the system's defaults) or a ccmkit.ControllerSettings", settings_obj);
        }
        if (settings.threads < 1 || settings.threads > rmppi::ThreadPool::kMaxThreads)
          throw std::invalid_argument(w + ": settings.threads = " + std::to_string(settings.threads) + ", expected 1.." +
                                      std::to_string(rmppi::ThreadPool::kMaxThreads) + " (ccmkit.max_threads)");
        if (!ccm_lambda.is_none()) {
          if (PyErr_WarnEx(PyExc_DeprecationWarning, "make_controller(ccm_lambda=...) is deprecated; use ccm_contraction_rate=", 1) != 0)
            throw py::error_already_set();
          ccm_rate = ccm_lambda.cast<double>();
        }
        runtime::QuadraticCost cost;
        cost.Q = optional_matrix_arg(Q, w, "Q", sys->nx());
        cost.Qf = optional_matrix_arg(Qf, w, "Qf", sys->nx());
        if (!x_ref.is_none()) cost.x_ref = vector_arg(x_ref, w, "x_ref", sys->nx());
        cost.reference = rows_of(reference, sys->nx(), "make_controller: reference", true);
        runtime::FeedbackSpec fb;
        fb.type = runtime::parse_feedback_type(feedback);
        fb.Q = optional_matrix_arg(feedback_Q, w, "feedback_Q", sys->nx());
        fb.R = optional_matrix_arg(feedback_R, w, "feedback_R", sys->nu());
        fb.Qf = optional_matrix_arg(feedback_Qf, w, "feedback_Qf", sys->nx());
        if (fb.type == runtime::FeedbackType::Ccm) {
          if (metric.is_none()) throw std::invalid_argument(w + ": feedback 'ccm' needs metric= (a Metric or a file path)");
          fb.metric = std::make_shared<const ccm::MetricFileData>(as_metric(metric, w, sys.get()));
          fb.ccm.law = runtime::parse_ccm_law(law);
          fb.ccm.saturate = saturate;
          fb.ccm.lambda = ccm_rate;
          fb.ccm.geodesic.degree = geodesic_degree;
          fb.ccm.geodesic.nodes = geodesic_nodes;
        } else if (!metric.is_none()) {
          throw std::invalid_argument(w + ": metric= is given but feedback is '" + feedback + "' (use feedback='ccm')");
        }
        return runtime::make_controller(runtime::parse_algorithm(algorithm.cast<std::string>()), runtime::parse_backend(backend),
                                        *sys, cost, fb, settings);
      },
      py::arg("algorithm"), py::arg("backend") = "cpu", py::arg("system") = py::none(), py::arg("Q") = py::none(),
      py::arg("Qf") = py::none(), py::arg("x_ref") = py::none(), py::arg("reference") = py::none(),
      py::arg("feedback") = "none", py::arg("feedback_Q") = py::none(), py::arg("feedback_R") = py::none(),
      py::arg("feedback_Qf") = py::none(), py::arg("metric") = py::none(), py::arg("law") = "min_norm",
      py::arg("saturate") = true, py::arg("ccm_contraction_rate") = 0.0, py::arg("ccm_lambda") = py::none(),
      py::arg("geodesic_degree") = 3, py::arg("geodesic_nodes") = 8, py::arg("settings") = py::none(),
      "MPPI / Tube-MPPI / RMPPI ('mppi', 'tube_mppi', 'rmppi') on a built-in system (required) with tracking feedback "
      "'none', 'ilqg' (gains from feedback_Q/R/Qf) or 'ccm' (metric= a Metric or a file path; law, "
      "ccm_contraction_rate [1/s], 0: the metric's). Cost per step 1/2 (x - r_t)^T Q (x - r_t) (Q None: identity; "
      "r_t: reference rows, else x_ref, else 0), Qf at the end. settings None: the system's defaults "
      "(default_controller_settings).");
  m.def(
      "default_controller_settings",
      [](const py::object& system) { return runtime::default_controller_settings(as_system(system, "default_controller_settings")->name()); },
      py::arg("system"),
      "The measured defaults for a built-in system (name or System): the settings make_controller uses when "
      "settings=None (docs/benchmarks.md, 'Python defaults')");
  m.def(
      "backend_available", [](const std::string& b) { return runtime::backend_available(runtime::parse_backend(b)); },
      py::arg("backend"), "Whether this build has the back end ('cpu'; 'gpu': a CUDA build)");
  m.def(
      "gpu_device_available",
      [] {
        std::string why;
        const bool ok = runtime::gpu_device_available(&why);
        return py::make_tuple(ok, why);
      },
      "(available, reason): whether a GPU controller can be constructed now, and why not");
}
