#pragma once
// iLQG tracking feedback for Tube-MPPI and RMPPI: the gains are recomputed along the nominal
// trajectory before every sampling pass (Algorithm 1's first line), with the ilqg module's
// time-varying LQR (ilqg::compute_tracking_gains). The rollouts evaluate the non-owning
// ilqg::GainScheduleFeedback view, u = u_nom + K_t (x - x_nom) (K contains the minus sign).
//
// gamma for Lemma 3 with iLQG: there is no contraction guarantee (the paper says so). Two estimates
// are offered: the controllers' empirical estimate from the AIS rollouts (Lemma3Settings::gamma <= 0,
// see settings.hpp), and linearised_gamma() = max_t ||A_t + B_t K_t||_2, the one-step Euclidean
// contraction factor of the closed loop linearised along the nominal trajectory (exact for linear
// models, local otherwise). Pass the latter as Lemma3Settings::gamma if preferred.

#include <Eigen/SVD>
#include <vector>

#include "ccmkit/ilqg/tracking_gains.hpp"
#include "ccmkit/rmppi/model.hpp"

namespace ccmkit::rmppi {

template <DiscreteModel Model>
struct IlqgTrackingFeedback {
  using S = typename Model::Scalar;
  using State = typename Model::State;
  using Control = typename Model::Control;

  Model model{};
  Mat<S, Model::kNX, Model::kNX> Q = Mat<S, Model::kNX, Model::kNX>::Identity();   ///< state weight
  Mat<S, Model::kNU, Model::kNU> R = Mat<S, Model::kNU, Model::kNU>::Identity();   ///< control weight
  Mat<S, Model::kNX, Model::kNX> Qf = Mat<S, Model::kNX, Model::kNX>::Identity();  ///< terminal weight
  ilqg::TrackingGains<Model> gains{};
  std::vector<State> xs;
  std::vector<Control> us;

  void update(const State* xs_nom, const Control* us_nom, int T) {
    xs.assign(xs_nom, xs_nom + T + 1);
    us.assign(us_nom, us_nom + T);
    gains = ilqg::compute_tracking_gains(model, xs, us, Q, R, Qf);
  }
  ilqg::GainScheduleFeedback<Model> feedback() const { return gains.feedback(); }

  /// The same provider in scalar To (scalar_cast, systems/scalar_cast.hpp): model and weights. The
  /// gains are not copied: they are recomputed along the next nominal trajectory anyway.
  template <class To>
    requires requires(const Model& m) { m.template cast<To>(); }
  auto cast() const {
    using ToModel = decltype(model.template cast<To>());
    IlqgTrackingFeedback<ToModel> r;
    r.model = model.template cast<To>();
    r.Q = Q.template cast<To>();
    r.R = R.template cast<To>();
    r.Qf = Qf.template cast<To>();
    return r;
  }

  /// max_t ||A_t + B_t K_t||_2 along the last nominal trajectory (0 before the first update).
  S linearised_gamma() const {
    S g = S(0);
    for (std::size_t t = 0; t < us.size() && t < gains.K.size(); ++t) {
      const auto J = model.jacobians(xs[t], us[t]);
      const Mat<S, Model::kNX, Model::kNX> Acl = J.A + J.B * gains.K[t];
      const Eigen::JacobiSVD<Mat<S, Model::kNX, Model::kNX>> svd(Acl);
      g = std::max(g, svd.singularValues()(0));
    }
    return g;
  }
};

}  // namespace ccmkit::rmppi
