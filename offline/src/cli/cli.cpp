// The `ccmkit` command line as a function (cli.hpp): main.cpp wraps it, tests and the fuzzer call it
// in-process.
//   ccmkit synthesize --system manchester3 --output m.json [options]
//   ccmkit verify m.json [--points N]
//   ccmkit geodesic m.json --from x0,... --to x1,... [--json out.json]
// Exit codes: see exit_codes.hpp (0 ok, 2 bad input, 3 infeasible, 4 verify failed, 5 no convergence, 1 internal).

#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "ccmkit/offline/geodesic_tool.hpp"
#include "ccmkit/offline/metric_io.hpp"
#include "ccmkit/offline/presets.hpp"
#include "ccmkit/systems/atomic_file.hpp"
#include "ccmkit/systems/builtin_systems.hpp"
#include "ccmkit/systems/interrupt.hpp"
#include "cli.hpp"
#include "exit_codes.hpp"

namespace {

using namespace ccmkit::offline;
using namespace ccmkit::offline::cli;
namespace ccm = ccmkit::ccm;

struct SynthOptions {
  std::string system, output;
  std::vector<int> metric_states;
  bool metric_states_given = false;
  int degree = -1;
  double lambda = 0.0, lambda_min = -1, lambda_max = -1;
  int bisection_steps = -1;
  std::vector<double> region_lower, region_upper;
  double condition_cap = -1, eps = -1;
  bool rho_form = false;
  int rho_degree = -1;
  int initial_grid = -1, bound_grid = -1, max_rounds = -1;
  double slack_delta = -1;
  long points = 100000;
  int threads = 2;
  int ipopt_max_iterations = -1;
  bool quiet = false, ipopt_verbose = false;
  std::string solver = "sdp", dump_sdp;
  double time_limit = 0.0;
  double sample_eps_factor = -1, sample_w_lower_factor = -1;
  std::vector<int> symmetry;
  bool no_symmetry = false;
  int violators_per_round = -1;
};

std::string join_args(const std::vector<std::string>& args) {
  std::string s = "ccmkit";
  for (const auto& a : args) s += " " + a;
  return s;
}

Eigen::VectorXd to_eigen(const std::vector<double>& v) {
  Eigen::VectorXd e(static_cast<Eigen::Index>(v.size()));
  for (std::size_t i = 0; i < v.size(); ++i) e(static_cast<Eigen::Index>(i)) = v[i];
  return e;
}

int run_synthesize(const SynthOptions& o, const std::string& command, std::ostream& out, std::ostream& err) {
  const SystemModel model = system_model_by_name(o.system);
  SynthesisSettings s = default_synthesis_settings(o.system);
  if (o.metric_states_given) s.metric_states = o.metric_states;
  if (o.degree >= 0) s.degree = o.degree;
  if (o.degree < -1) throw std::invalid_argument("--degree " + std::to_string(o.degree) + ": expected 0..8");
  s.lambda = o.lambda;
  if (o.lambda_min > 0) s.lambda_min = o.lambda_min;
  if (o.lambda_max > 0) s.lambda_max = o.lambda_max;
  if (o.bisection_steps >= 0) s.bisection_steps = o.bisection_steps;
  if (!o.region_lower.empty()) s.region_lower = to_eigen(o.region_lower);
  if (!o.region_upper.empty()) s.region_upper = to_eigen(o.region_upper);
  if (o.condition_cap > 0) s.condition_cap = o.condition_cap;
  if (o.eps >= 0) s.eps = o.eps;
  s.rho_form = o.rho_form;
  if (o.rho_degree >= 0) s.rho_degree = o.rho_degree;
  if (o.initial_grid > 0) s.initial_grid = o.initial_grid;
  if (o.bound_grid > 0) s.bound_grid = o.bound_grid;
  if (o.max_rounds > 0) s.max_exchange_rounds = o.max_rounds;
  if (o.slack_delta >= 0) s.slack_diagonal_min = o.slack_delta;
  s.certify.quasi_random_points = o.points;
  s.certify.threads = o.threads;
  s.verbosity = o.quiet ? 0 : (o.ipopt_verbose ? 2 : 1);
  if (o.ipopt_max_iterations >= 0) s.ipopt_max_iterations = o.ipopt_max_iterations;
  s.solver = o.solver;
  s.time_limit_s = o.time_limit;
  s.sdp_dump_path = o.dump_sdp;
  if (o.sample_eps_factor > 0) s.nlp_eps_factor = o.sample_eps_factor;
  if (o.sample_w_lower_factor > 0) s.nlp_w_lower_factor = o.sample_w_lower_factor;
  if (!o.symmetry.empty()) s.symmetry = o.symmetry;
  if (o.no_symmetry) s.symmetry.clear();
  if (o.violators_per_round > 0) s.violators_per_round = o.violators_per_round;
  // Fail fast on an unwritable output (missing or read-only directory) before hours of synthesis.
  { ccmkit::AtomicOutputFile probe(o.output); }

  // Every newly certified best metric is re-checked with ccm's conditions and written at once
  // (temporary file + rename), so an interrupted run (time limit, Ctrl-C) keeps the best so far.
  CertifySettings cs = s.certify;
  cs.grid_dims.clear();
  cs.progress = false;
  int written = 0;
  double written_lambda = 0.0, written_condition = 0.0, written_margin = 0.0;
  long written_points = 0;
  std::string last_failure;
  s.on_certified = [&](const SynthesisResult& r) {
    ccm::MetricFileData data = to_metric_file_data(r, model);
    const CertificateResult c = certify_file_data(data, cs, command);
    if (!c.passed()) {
      last_failure = "the independent re-check of the file data at lambda " + std::to_string(r.lambda) +
                     " failed (worst margin " + std::to_string(c.worst_margin) + ")";
      if (!o.quiet) err << "[synthesize] " << last_failure << "; not written\n";
      return;
    }
    ccm::save_metric_file(data, o.output);
    ++written;
    written_lambda = data.lambda;
    written_condition = data.certificate.condition_number;
    written_margin = c.worst_margin;
    written_points = c.points_checked;
    if (!o.quiet)
      err << "[synthesize] wrote certified lambda " << data.lambda << ", condition " << written_condition << " to "
          << o.output << "\n";
  };

  const SynthesisResult r = synthesize(model, s);
  if (written == 0) {
    err << "ccmkit synthesize: no certified metric: " << (r.certified ? last_failure : r.message) << "\n";
    return kExitInfeasible;
  }
  out << "certified lambda " << written_lambda << ", condition number " << written_condition << ", worst margin "
      << written_margin << " over " << written_points << " points, " << r.nlp_solves << " " << r.solver << " solves ("
      << r.solver_iterations << " iterations), " << r.seconds << " s; wrote " << o.output << "\n";
  return kExitOk;
}

int run_verify(const std::string& path, const std::string& system, long points, int threads, bool quiet, int local_starts,
               std::ostream& out) {
  std::optional<ccm::SystemSignature> expected;
  if (!system.empty()) {
    const SystemModel m = system_model_by_name(system);
    expected = ccm::SystemSignature{m.name, m.nx, m.nu};
  }
  const ccm::MetricFileData data = ccm::load_metric_file(path, expected);
  CertifySettings cs;
  cs.quasi_random_points = points;
  cs.threads = threads;
  cs.progress = !quiet;
  cs.local_search_starts = local_starts;
  const CertificateResult c = verify_metric(data, cs);
  out << "system " << data.system_name << ", lambda " << data.lambda << ", eps " << data.eps << ", W in ["
            << data.w_lower << ", " << data.w_upper << "] (condition " << data.w_upper / data.w_lower << ")\n";
  out << "points checked " << c.points_checked << ", worst margin " << c.worst_margin << " at (";
  for (Eigen::Index i = 0; i < c.worst_point.size(); ++i) out << (i ? ", " : "") << c.worst_point(i);
  out << ")\n  C1 margin " << c.worst_condition_margin << ", lower-bound margin " << c.worst_lower_margin
            << ", upper-bound margin " << c.worst_upper_margin << "\n";
  if (local_starts > 0) {
    out << "local search (BOBYQA from the " << local_starts << " worst points, " << c.local_evaluations
        << " evaluations): lowest margin " << c.local_worst_margin << " at (";
    for (Eigen::Index i = 0; i < c.local_worst_point.size(); ++i) out << (i ? ", " : "") << c.local_worst_point(i);
    out << ")\n";
  }
  out << (c.passed() ? "PASS" : "FAIL") << "\n";
  return c.passed() ? kExitOk : kExitNotCertified;
}

struct GeoOptions {
  std::string path, json_path, backend = "builtin";
  std::vector<double> from, to;
  int degree = 3, nodes = 8, max_iterations = 20, samples = 21;
};

int run_geodesic(const GeoOptions& o, std::ostream& out, std::ostream& err) {
  const ccm::MetricFileData data = ccm::load_metric_file(o.path);
  ccm::GeodesicSettings gs;
  gs.degree = o.degree;
  gs.nodes = o.nodes;
  gs.max_iterations = o.max_iterations;
  const ccm::GeodesicBackend backend = parse_geodesic_backend(o.backend);
  const Eigen::VectorXd from = to_eigen(o.from), to = to_eigen(o.to);
  const GeodesicReport r = compute_geodesic(data, from, to, gs, backend, o.samples);
  const nlohmann::json j = geodesic_report_json(r, data, from, to, gs, backend);
  if (o.json_path == "-") {
    out << j.dump(2) << "\n";
  } else {
    out << "energy " << r.energy << " (straight line " << r.straight_line_energy << "), validity " << r.validity
              << ", " << r.iterations << " iterations, " << (r.converged ? "converged" : "NOT converged") << "\n";
    if (!o.json_path.empty()) {
      ccmkit::write_file_atomically(o.json_path, j.dump(2) + "\n");  // temporary file + rename
    }
  }
  if (!r.metric_positive_definite) {
    err << "ccmkit geodesic: W is not positive definite on the curve (outside the metric's region?)\n";
    return kExitNoConvergence;
  }
  return r.converged ? kExitOk : kExitNoConvergence;
}

}  // namespace

namespace ccmkit::offline::cli {

int run_cli(const std::vector<std::string>& args, std::ostream& out, std::ostream& err) {
  CLI::App app{"ccmkit: control contraction metric synthesis (DSDP or Ipopt), dense verification and geodesics.\n"
               "Exit codes: 0 ok, 1 internal error, 2 bad input, 3 infeasible (synthesize), "
               "4 not certified (verify), 5 no convergence (geodesic), 6 cannot write an output file."};
  app.require_subcommand(1);

  SynthOptions so;
  auto* syn = app.add_subcommand("synthesize", "Find and certify a CCM (dual metric W) with an SDP solver (DSDP) or Ipopt; writes a metric file");
  syn->add_option("--solver", so.solver,
                  "sdp (= sdpa, default) or dsdp: sampled LMIs with that SDP solver; ipopt: NLP with Cholesky slacks")
      ->check(CLI::IsMember({"sdp", "sdpa", "dsdp", "ipopt"}));
  syn->add_option("--time-limit", so.time_limit, "Seconds after which no new solve starts (the best certified metric is kept)")
      ->check(CLI::NonNegativeNumber);
  syn->add_option("--sample-eps-factor", so.sample_eps_factor,
                  "The solve imposes eps times this at the samples (room between samples; default 3)")
      ->check(CLI::Range(1.0, 100.0));
  syn->add_option("--sample-w-lower-factor", so.sample_w_lower_factor,
                  "The solve imposes W >= w_lower times this at the samples (default 1.02)")
      ->check(CLI::Range(1.0, 10.0));
  syn->add_option("--dump-sdp", so.dump_sdp, "Write each LMI problem to this file (SDPA sparse format; the last stays)");
  syn->add_option("--system", so.system, "System: " + known_system_names_joined())->required();
  syn->add_option("-o,--output", so.output, "Metric file to write (JSON, format ccmkit-metric v1)")->required();
  auto* ms = syn->add_option("--metric-states", so.metric_states, "0-based states W depends on (comma separated; unactuated only)")
                 ->delimiter(',');
  syn->add_option("--degree", so.degree, "Total degree of W's monomials (0..8)");
  syn->add_option("--lambda", so.lambda, "Fixed contraction rate [1/s]; omit for bisection")->check(CLI::PositiveNumber);
  syn->add_option("--lambda-min", so.lambda_min, "Bisection: lowest rate tried first (must certify)");
  syn->add_option("--lambda-max", so.lambda_max, "Bisection: upper end of the bracket");
  syn->add_option("--bisection-steps", so.bisection_steps, "Bisection steps after lambda-min certified");
  syn->add_option("--region-lower", so.region_lower, "Box lower corner, nx comma-separated values")->delimiter(',');
  syn->add_option("--region-upper", so.region_upper, "Box upper corner, nx comma-separated values")->delimiter(',');
  syn->add_option("--condition-cap", so.condition_cap, "Largest allowed w_upper / w_lower");
  syn->add_option("--eps", so.eps, "Certified margin: C1 matrix <= -eps I");
  syn->add_flag("--rho-form", so.rho_form, "Also synthesise rho(x) (rho-form condition, for the integral law)");
  syn->add_option("--rho-degree", so.rho_degree, "Total degree of rho's monomials");
  syn->add_option("--initial-grid", so.initial_grid, "Initial C1 samples per relevant state");
  syn->add_option("--bound-grid", so.bound_grid, "W-bound samples per metric state");
  syn->add_option("--max-rounds", so.max_rounds, "Exchange rounds (NLP solves) per lambda");
  syn->add_option("--symmetry", so.symmetry,
                  "Reflection symmetry of the model, one sign (+1/-1) per state (comma separated; checked): halves the "
                  "LMI problem (the pvtol preset has one)")
      ->delimiter(',');
  syn->add_flag("--no-symmetry", so.no_symmetry, "Do not use the preset's reflection symmetry");
  syn->add_option("--violators-per-round", so.violators_per_round,
                  "Worst dense-check violators added as samples per exchange round (default 40)")
      ->check(CLI::Range(1, 100000));
  syn->add_option("--slack-delta", so.slack_delta, "Lower bound on the diagonal of the Cholesky slacks (default 0.1)");
  syn->add_option("--points", so.points, "Halton points of the dense check (>= 1e5 for a certificate)");
  syn->add_option("--threads", so.threads, "Threads of the dense check")->check(CLI::Range(1, 64));
  syn->add_flag("-q,--quiet", so.quiet, "No progress output");
  syn->add_flag("--ipopt-verbose", so.ipopt_verbose, "Show Ipopt's iteration log");
  syn->add_option("--ipopt-max-iterations", so.ipopt_max_iterations, "Iteration limit per solve, Ipopt or DSDP (default 400)")
      ->check(CLI::Range(1, 100000));

  std::string vpath, vsystem;
  long vpoints = 100000;
  int vthreads = 2;
  bool vquiet = false;
  auto* ver = app.add_subcommand("verify", "Re-certify a metric file on a dense set (grid + Halton + vertices)");
  ver->add_option("file", vpath, "Metric file")->required();
  ver->add_option("--system", vsystem, "Require the file to be for this system");
  ver->add_option("--points", vpoints, "Halton points");
  ver->add_option("--threads", vthreads, "Threads")->check(CLI::Range(1, 64));
  ver->add_flag("-q,--quiet", vquiet, "No progress output");
  int vlocal = 0;
  ver->add_option("--local-search", vlocal,
                  "Also minimise the margin locally (NLopt BOBYQA) from this many worst points; reports where")
      ->check(CLI::Range(0, 10000));


  GeoOptions go;
  auto* geo = app.add_subcommand("geodesic", "Geodesic (energy and curve) between two states for a metric file");
  geo->add_option("file", go.path, "Metric file")->required();
  geo->add_option("--from", go.from, "Start state gamma(0) (nominal), nx comma-separated values")->delimiter(',')->required();
  geo->add_option("--to", go.to, "End state gamma(1) (actual), nx comma-separated values")->delimiter(',')->required();
  geo->add_option("--degree", go.degree, "Chebyshev degree of the curve (1..8)");
  geo->add_option("--nodes", go.nodes, "Chebyshev-Gauss-Lobatto nodes (degree+1..17)");
  geo->add_option("--max-iterations", go.max_iterations, "Solver iteration budget");
  geo->add_option("--backend", go.backend, "builtin, nlopt or ceres");
  geo->add_option("--samples", go.samples, "Curve points in the JSON output");
  geo->add_option("--json", go.json_path, "Write the JSON result to this file ('-': JSON on stdout)");

  try {
    // CLI11 parses the arguments in reverse order from a vector (its documented convention).
    std::vector<std::string> reversed(args.rbegin(), args.rend());
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e, out, err);
    return rc == 0 ? kExitOk : kExitBadInput;
  }
  so.metric_states_given = ms->count() > 0;
  const std::string command = join_args(args);
  try {
    if (syn->parsed()) return run_synthesize(so, command, out, err);
    if (ver->parsed()) return run_verify(vpath, vsystem, vpoints, vthreads, vquiet, vlocal, out);
    if (geo->parsed()) return run_geodesic(go, out, err);
  } catch (const ccmkit::OutputFileError& e) {
    err << "ccmkit: output error: " << e.what() << "\n";
    return kExitOutputError;
  } catch (const ccmkit::Interrupted& e) {
    // Every file this run wrote was written atomically (temporary file + rename): what exists is whole.
    err << "ccmkit: " << e.what() << " (signal); files written so far are complete\n";
    return kExitInterrupted;
  } catch (const std::invalid_argument& e) {  // includes ccm::MetricFileError
    err << "ccmkit: bad input: " << e.what() << "\n";
    return kExitBadInput;
  } catch (const std::exception& e) {
    err << "ccmkit: error: " << e.what() << "\n";
    return kExitInternal;
  }
  return kExitInternal;
}


}  // namespace ccmkit::offline::cli
