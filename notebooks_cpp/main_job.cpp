// ccmkit_main_job: runs every comparison program with its embedded defaults into one output folder
// and writes index.md linking their reports and figures. The programs with a GPU back end
// (controller_comparison, free_energy_bound, racing) get --backend (default auto: the GPU when this
// build has CUDA and a device is present, with the GPU's larger default sizes; else the CPU).
#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <string>

#include "ccmkit/systems/interrupt.hpp"
#include "contraction_validation/contraction_validation.hpp"
#include "controller_comparison/controller_comparison.hpp"
#include "free_energy_bound/free_energy_bound.hpp"
#include "ccmkit/racing/race.hpp"
#include "ilqg_tracking/ilqg_tracking.hpp"
#include "report.hpp"

int main(int argc, char** argv) {
  ccmkit::install_signal_interrupt();  // Ctrl-C: the running program stops at its next poll, exit 130
  std::string out = "out";
  CLI::App app{"ccmkit main job: all comparison programs with default settings"};
  app.add_option("--out", out, "output folder")->capture_default_str();
  std::string backend = "auto";
  app.add_option("--backend", backend,
                 "back end of controller_comparison, free_energy_bound and racing: auto (GPU when available, else CPU), "
                 "cpu or gpu")
      ->capture_default_str()
      ->check(CLI::IsMember({"auto", "cpu", "gpu"}));
  CLI11_PARSE(app, argc, argv);
  namespace nb = ccmkit::notebooks;
  std::vector<nb::ProgramSummary> results;
  bool ok = true;
  try {
    std::cerr << "[main job] 1/5 ilqg_tracking\n";
    results.push_back(nb::run_ilqg_tracking({}, std::filesystem::path(out) / "ilqg_tracking"));
    std::cerr << "[main job] 2/5 contraction_validation\n";
    results.push_back(nb::run_contraction_validation({}, std::filesystem::path(out) / "contraction_validation"));
    std::cerr << "[main job] 3/5 controller_comparison\n";
    nb::ControllerComparisonSettings comparison;
    comparison.backend = backend;
    results.push_back(nb::run_controller_comparison(comparison, std::filesystem::path(out) / "controller_comparison"));
    std::cerr << "[main job] 4/5 free_energy_bound\n";
    nb::FreeEnergyBoundSettings bound;
    bound.backend = backend;
    results.push_back(nb::run_free_energy_bound(bound, std::filesystem::path(out) / "free_energy_bound"));
    std::cerr << "[main job] 5/5 racing (a 12-seed campaign: about a minute on 2 cores)\n";
    ccmkit::racing::RacingSettings racing;
    racing.backend = backend;
    results.push_back(ccmkit::racing::run_racing(racing, std::filesystem::path(out) / "racing"));
  } catch (const ccmkit::Interrupted& e) {
    std::cerr << "ccmkit_main_job: " << e.what() << " (signal); the reports written so far are complete\n";
    return ccmkit::kExitInterrupted;
  } catch (const std::exception& e) {
    std::cerr << "ccmkit_main_job: " << e.what() << "\n";
    return 2;
  }
  nb::MarkdownReport index("ccmkit main job");
  index.paragraph("Each section links a program's own report (CSV, PNG and settings are next to it).");
  for (const auto& r : results) {
    ok = ok && r.ok;
    index.heading(r.name);
    std::string lines;
    for (const auto& h : r.headlines) lines += "- " + h + "\n";
    // Every program's report is linked; one that is not there (a program that wrote none) fails the job.
    const bool written = std::filesystem::is_regular_file(r.report);
    ok = ok && written;
    index.paragraph(lines + "\n[report](" + std::filesystem::relative(r.report, out).string() + ")" +
                    (written ? "" : " (NOT WRITTEN)"));
  }
  index.write(std::filesystem::path(out) / "index.md");
  std::cout << "ccmkit main job summary\n";
  for (const auto& r : results)
    for (const auto& h : r.headlines) std::cout << "  [" << r.name << "] " << h << "\n";
  std::cout << "index: " << (std::filesystem::path(out) / "index.md").string() << "\n";
  return ok ? 0 : 1;
}
