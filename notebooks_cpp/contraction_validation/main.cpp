// ccmkit_contraction_validation: exponential-tracking validation of CCM vs iLQG (see the header).
#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>

#include "ccmkit/systems/interrupt.hpp"
#include "campaign_options.hpp"
#include "contraction_validation/contraction_validation.hpp"
#include "process_communicator.hpp"

int main(int argc, char** argv) {
  // Ctrl-C / SIGTERM: the run stops at its next poll and exits 130; the finished seeds' records stay
  // (records are appended atomically), so --resume continues the campaign.
  ccmkit::install_signal_interrupt();
  std::unique_ptr<ccmkit::notebooks::campaign::ProcessRun> run;
  try {
    run = std::make_unique<ccmkit::notebooks::campaign::ProcessRun>(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_contraction_validation: " << e.what() << "\n";
    return 2;
  }
  ccmkit::notebooks::ContractionValidationSettings s;
  std::string out = "out/contraction_validation";
  CLI::App app{"Validating the contraction assumption: CCM vs iLQG tracking from random offsets"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  // --seeds N / --seed-range a:b select the trials (trial i: the seed index of the campaign).
  ccmkit::notebooks::campaign::CampaignOptions campaign_options(app, s.trials, s.first_trial, "--seeds,--trials");
  app.add_option("--duration", s.duration, "simulated time per trial [s]")->capture_default_str();
  app.add_option("--dt", s.dt, "control period [s]")->capture_default_str();
  app.add_option("--offset", s.offset, "initial offset range per coordinate")->capture_default_str();
  app.add_option("--disturbance", s.disturbance_std, "disturbance std per sqrt(s)")->capture_default_str();
  app.add_option("--saturation-margin", s.saturation_margin, "saturated box around the nominal controls")->capture_default_str();
  app.add_option("--tolerance", s.tolerance, "relative slack on the bounds")->capture_default_str();
  app.add_option("--metric", s.manchester_metric, "Manchester-3 metric file (default: the committed one)");
  app.add_option("--di-metric", s.double_integrator_metric, "double-integrator metric file (default: the committed one)");
  app.add_option("--seed", s.seed, "random seed")->capture_default_str();
  app.add_option("--threads", s.threads, "worker threads")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    campaign_options.apply(s.trials, s.first_trial, s.run);
    s.run.comm = &run->communicator();
    const auto summary = campaign_options.report_only().empty()
                             ? ccmkit::notebooks::run_contraction_validation(s, out)
                             : ccmkit::notebooks::render_contraction_validation_report(campaign_options.report_only());
    for (const auto& line : summary.headlines) std::cout << line << "\n";
    if (summary.report.extension() == ".md") std::cout << "report: " << summary.report.string() << "\n";
    return summary.ok ? 0 : 1;
  } catch (const ccmkit::Interrupted& e) {
    std::cerr << "ccmkit_contraction_validation: " << e.what() << " (signal); the finished seeds' records are kept: rerun with --resume\n";
    run->abort(ccmkit::kExitInterrupted);
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_contraction_validation: " << e.what() << "\n";
    run->abort(2);
  }
}
