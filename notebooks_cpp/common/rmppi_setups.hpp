#pragma once
// Set-ups shared by the RMPPI comparison programs (controller_comparison, free_energy_bound): the
// tracking feedbacks of the paper's two systems (double integrator, Manchester-3), the CCM inputs of
// Lemma 3, the circle task's initial sequence, the sampler settings (metrics.hpp: the committed
// metrics and the CCM feedback) and the bridge from the programs' double closed loops to a
// controller of either back end (double on the CPU, float on the GPU). Header-only; a program that
// includes it links ccmkit::rmppi and ccmkit::ccm.

#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "ccmkit/rmppi/ilqg_feedback.hpp"
#include "ccmkit/rmppi/lemma3.hpp"
#include "ccmkit/rmppi/settings.hpp"
#include "ccmkit/systems/small_linalg.hpp"
#include "metrics.hpp"

namespace ccmkit::notebooks {

/// Lemma 3 inputs of a certified metric (gamma = exp(-lambda dt), c = sqrt(w_upper / w_lower)),
/// written into s.lemma3; returns them for the report.
template <int NU, class Metric>
rmppi::CcmContractionInputs set_ccm_lemma3(rmppi::Settings<double, NU>& s, const Metric& metric, double dt) {
  const auto ci = rmppi::ccm_contraction_inputs(double(metric.w_lower), double(metric.w_upper), double(metric.lambda), dt);
  s.lemma3.gamma = ci.gamma;
  s.lemma3.tracking_constant = ci.tracking_constant;
  return ci;
}

/// iLQG tracking gains for the double-integrator circle task: Q = diag(20, 20, 2, 2), R = 0.2 I, Qf = Q.
template <class Model>
rmppi::IlqgTrackingFeedback<Model> double_integrator_ilqg(const Model& model) {
  rmppi::IlqgTrackingFeedback<Model> fb;
  fb.model = model;
  fb.Q = Vec<double, 4>(20.0, 20.0, 2.0, 2.0).asDiagonal();
  fb.R = 0.2 * Mat<double, 2, 2>::Identity();
  fb.Qf = fb.Q;
  return fb;
}

/// iLQG tracking gains for Manchester-3 regulation: Q = 10 I, R = 1, Qf = Q.
template <class Model>
rmppi::IlqgTrackingFeedback<Model> manchester3_ilqg(const Model& model) {
  rmppi::IlqgTrackingFeedback<Model> fb;
  fb.model = model;
  fb.Q = 10 * Mat<double, 3, 3>::Identity();
  fb.R = Mat<double, 1, 1>::Identity();
  fb.Qf = fb.Q;
  return fb;
}

/// Initial control sequence of the circle task (radius 2 m, 2 m/s counter-clockwise from (2, 0)):
/// the reference circle's centripetal acceleration, omega = 1 rad/s, so that runs start on the task.
inline std::vector<Vec<double, 2>> circle_initial_sequence(int horizon, double dt) {
  std::vector<Vec<double, 2>> U(static_cast<std::size_t>(horizon > 0 ? horizon : 0));
  for (std::size_t t = 0; t < U.size(); ++t) {
    const double th = double(t) * dt;
    U[t] = -2.0 * Vec<double, 2>(std::cos(th), std::sin(th));
  }
  return U;
}

/// Sampler settings of the comparison programs: Sigma = sigma2 I, beta = 0.1, |u_i| <= u_max.
template <int NU>
rmppi::Settings<double, NU> sampler_settings(int samples, int horizon, int candidate_samples, double lambda, double sigma2,
                                             double u_max, int threads) {
  rmppi::Settings<double, NU> s;
  s.samples = samples;
  s.horizon = horizon;
  s.candidates = 9;
  s.candidate_samples = candidate_samples;
  s.lambda = lambda;
  s.sigma = sigma2 * Mat<double, NU, NU>::Identity();
  s.beta = 0.1;
  s.control_lower = Vec<double, NU>::Constant(-u_max);
  s.control_upper = Vec<double, NU>::Constant(u_max);
  s.threads = threads;
  return s;
}

/// The factor L (L L^T = ratio * sigma) that draws the plant's control noise L n, n ~ N(0, I): zero
/// for ratio = 0. The project's device-safe factorisation (linalg::cholesky), because the closed
/// loops are compiled by nvcc as well, which rejects Eigen's LLT in host code.
template <int NU>
Mat<double, NU, NU> plant_noise_factor(double ratio, const Mat<double, NU, NU>& sigma) {
  Mat<double, NU, NU> L = Mat<double, NU, NU>::Zero();
  if (ratio == 0) return L;
  if (!linalg::cholesky<double, NU>(Mat<double, NU, NU>(ratio * sigma), L))
    throw std::invalid_argument("plant noise: ratio * sigma is not positive definite (ratio = " + std::to_string(ratio) + ")");
  return L;
}

/// The closed loops simulate the plant in double; a controller runs in its own scalar Ctrl::S
/// (double: rmppi's CPU controllers here; float: rmppi::cuda's GPU controllers). The state handed to
/// step(), in that scalar (a plain copy for double).
template <class Ctrl, class S, int NX>
typename Ctrl::State controller_state(const Vec<S, NX>& x) {
  return typename Ctrl::State(x.template cast<typename Ctrl::S>());
}

/// set_control_sequence with controls given in double.
template <class Ctrl, int NU>
void set_control_sequence_from(Ctrl& ctrl, const std::vector<Vec<double, NU>>& U) {
  std::vector<typename Ctrl::Control> u(U.size());
  for (std::size_t t = 0; t < U.size(); ++t) u[t] = U[t].template cast<typename Ctrl::S>();
  ctrl.set_control_sequence(u);
}

}  // namespace ccmkit::notebooks
