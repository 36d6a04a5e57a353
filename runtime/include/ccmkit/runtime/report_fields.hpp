#pragma once
// The run-time step report's scalar fields, declared once. Each entry X(type, name, doc) is
//   - a field of rmppi::StepReport (or, for the Lemma 3 list, rmppi::Lemma3Terms) of the same name,
//     which report_of (runtime/src/controller_impl.hpp) copies;
//   - a field of runtime::StepReport / runtime::Lemma3Report (controller.hpp), declared from this list;
//   - a read-only property of the Python StepReport and an entry of its to_dict() / lemma3 dict
//     (python/src/module.cpp), with `doc` as the docstring.
// A new reported quantity is one line here (plus the field in rmppi's report that computes it, and
// its line in python/ccmkit/_ccmkit.pyi, which the stub test compares with the module).
// Units: free energies, standard errors and Lemma 3 terms are in cost units (costs summed over the
// horizon, lambda = temperature); distances are Euclidean norms of the state.

#define CCMKIT_RUNTIME_STEP_REPORT_SCALARS(X)                                                                  \
  X(double, free_energy_real, 0.0, "free energy F_MC of the samples from the measured state (cost units)")       \
  X(double, free_energy_nominal, 0.0, "free energy F_MC of the samples from the nominal state (cost units)")     \
  X(double, std_error_real, 0.0, "delta-method standard error of free_energy_real (cost units)")                 \
  X(double, std_error_nominal, 0.0, "delta-method standard error of free_energy_nominal (cost units)")           \
  X(double, effective_samples, 0.0, "effective sample size of the weights that updated U (1..N)")               \
  X(int, candidate, -1, "RMPPI: index of the chosen candidate nominal state (-1: none)")                         \
  X(bool, nominal_reset, false, "the nominal state was reset to the measured one this step")                    \
  X(double, contraction_estimate, 1.0,                                                                          \
    "RMPPI: per-step contraction rate measured on this step's rollouts (MPPI, Tube-MPPI: 1)")                   \
  X(double, step_distance, 0.0, "||step(x, u_applied) - x||, the first term of Lemma 3's D_F")                  \
  X(double, tracking_distance, 0.0, "||x*_0 - x_0||, the second term of Lemma 3's D_F")                         \
  X(double, likelihood_ratio_gap, 0.0,                                                                          \
    "RMPPI: G_LR = sum_n w*_n gap_n, the likelihood-ratio cost of the real rollouts beyond the nominal ones "   \
    "(cost units; it bounds the previous step's growth, docs/lemma3.md Step 4; NaN on the GPU)")

#define CCMKIT_RUNTIME_LEMMA3_FIELDS(X)                                                                        \
  X(double, alpha_minus_free_energy_nominal, 0.0, "alpha - F_MC(x*_0): the paper's statement")                  \
  X(double, alpha_minus_free_energy_real, 0.0, "alpha - F_MC(x_0): the proof's form")                           \
  X(double, mc_error_bound, 0.0, "E_M^V used (cost units)")                                                     \
  X(double, gamma, 1.0, "per-step contraction factor gamma used")                                               \
  X(double, growth_factor, 0.0, "c (L_phi gamma^T + L_q sum_{t=1}^{T} gamma^t)")                                \
  X(double, d_f, 0.0, "D_F(x_0, x*_0, u)")                                                                      \
  X(double, likelihood_ratio_gap, 0.0, "G_LR used (0 in the one-report form)")                                 \
  X(double, rhs, 0.0, "the statement's right-hand side")                                                        \
  X(double, rhs_proof, 0.0, "the proof's right-hand side")
