#pragma once
// What one step of an MPPI-family controller reports (CPU and GPU alike): the applied control, the
// nominal state, the free-energy estimates and the measured inputs of Lemma 3. Plain data. The
// function that fills a report is complete_report() in controllers.hpp; Lemma 3's terms are
// computed from a report by the separate diagnostics object, Lemma3Diagnostics (lemma3.hpp), whose
// result is Lemma3Terms.

#include <limits>

#include "ccmkit/systems/config.hpp"

namespace ccmkit::rmppi {

/// Terms of Lemma 3's right-hand side for one step, a bound on F_MC(x_1) - F_MC(x_0):
/// rhs = (alpha - F_MC(x*_0)) + 2 E_M^V + c (L_phi gamma^T + L_q sum_{t=1}^{T} gamma^t) (D_F + D) + G_LR,
/// D_F = ||step(x_0, u) - x_0|| + ||x*_0 - x_0|| with u the applied control, and G_LR the measured
/// likelihood-ratio gap of the step that estimates F_MC(x_1) (the next report's
/// likelihood_ratio_gap; docs/lemma3.md, Step 4). E_M^V and G_LR belong to the next step's
/// estimates: lemma3_terms(settings, report, next) takes them from the next report; the one-report
/// form takes E_M^V from the same report and leaves G_LR = 0 (the part known at step 0).
/// The paper's statement has alpha - F_MC(x*_0) (rhs); its proof ends with F_MC(x_1) < alpha + 2 E_M^V
/// + growth (D_F + D) and subtracts the REAL state's estimate F_MC(x_0), which gives rhs_proof. The
/// two differ by F_MC(x_0) - F_MC(x*_0); the statement's form is not implied by the proof when
/// F_MC(x*_0) > F_MC(x_0). Both are reported so that either can be tested.
template <class S>
struct Lemma3Terms {
  S alpha_minus_free_energy_nominal = S(0);  ///< alpha - F_MC(x*_0) (the statement)
  S alpha_minus_free_energy_real = S(0);     ///< alpha - F_MC(x_0) (the proof)
  S mc_error_bound = S(0);  ///< E_M^V used
  S gamma = S(1);           ///< gamma used
  S growth_factor = S(0);   ///< c (L_phi gamma^T + L_q sum_{t=1}^{T} gamma^t)
  S d_f = S(0);             ///< D_F(x_0, x*_0, u)
  S likelihood_ratio_gap = S(0);  ///< G_LR used (0 in the one-report form)
  S rhs = S(0);        ///< the statement's right-hand side
  S rhs_proof = S(0);  ///< the proof's right-hand side (alpha - F_MC(x_0) in place of alpha - F_MC(x*_0))
};

/// What every controller step reports.
template <class S, int NX, int NU>
struct StepReport {
  Vec<S, NU> u_applied = Vec<S, NU>::Zero();
  Vec<S, NX> x_nominal = Vec<S, NX>::Zero();  ///< nominal state the sampler used (MPPI: the real)
  S free_energy_real = S(0);                  ///< F_MC at the real state
  S free_energy_nominal = S(0);               ///< F_MC at the nominal state
  S std_error_real = S(0), std_error_nominal = S(0);  ///< delta-method standard errors of F_MC
  S effective_samples = S(0);                 ///< ESS of the weights that updated U
  int candidate = -1;                         ///< RMPPI: chosen candidate (-1: not applicable)
  bool nominal_reset = false;                 ///< Tube-MPPI: x* reset to x; RMPPI: candidate R-1 (= x)
  // Lemma 3's measured inputs (Lemma3Diagnostics turns them into Lemma3Terms):
  S alpha = std::numeric_limits<S>::quiet_NaN();  ///< the controller's threshold (NaN: MPPI has none)
  int horizon = 0;                            ///< T of this step
  /// F_MC(x*_0) of the bound: the nominal estimate (the real one after a Tube-MPPI reset, where
  /// x* = x; MPPI: its single estimate).
  S free_energy_bound = S(0);
  /// Per-step contraction rate measured on this step's rollouts: RMPPI's running estimate (max over
  /// its AIS rollouts and t of (||x_t - x*_t|| / ||x_0 - x*_0||)^(1/t), kept from the previous step
  /// when x = x*); MPPI and Tube-MPPI, whose rollouts carry no feedback, report 1.
  S contraction_estimate = S(1);
  S step_distance = S(0);      ///< ||step(x, u_applied) - x||, the first term of D_F
  S tracking_distance = S(0);  ///< ||x*_0 - x_0||, the second term of D_F
  /// RMPPI: sum_n w*_n gap_n, the likelihood-ratio cost the real rollouts of this step carry beyond
  /// the nominal ones of the same noise, weighted as F_MC(x*) (weighted_likelihood_ratio_gap,
  /// sampling.hpp). Lemma 3 needs it for the step whose F_MC(x) it bounds, i.e. the NEXT report's
  /// value bounds this step's growth (lemma3_terms with two reports). 0 without feedback in the
  /// rollouts (MPPI, Tube-MPPI, RMPPI without feedback). NaN where the executor does not compute it
  /// per step (the GPU controller: GpuRmppi::last_likelihood_ratio_gap() computes it on demand).
  S likelihood_ratio_gap = S(0);
};

}  // namespace ccmkit::rmppi
