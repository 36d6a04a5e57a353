#pragma once
// The campaign flags every campaign program's command line shares (header-only, CLI11; the
// program executables include it, the libraries do not): --seeds N, --seed-range a:b, --shard i/n,
// --merge, --resume, -q, and --report-only DIR (re-render a finished or merged campaign from its
// spec.txt and records, running nothing). See docs/campaigns.md.
#include <CLI/CLI.hpp>

#include <optional>
#include <string>

#include "campaign.hpp"

namespace ccmkit::notebooks::campaign {

class CampaignOptions {
 public:
  /// Adds the flags to `app`; `seeds` (count) is bound directly, the rest is read by apply().
  /// `seeds_names`: the option's names (a program may keep an older name beside --seeds).
  CampaignOptions(CLI::App& app, int& seeds, long long& /*first_seed*/, const std::string& seeds_names = "--seeds") {
    seeds_opt_ = app.add_option(seeds_names, seeds, "seeds 0 .. N-1 (per cell, the same seeds for every controller)")
                     ->capture_default_str();
    range_opt_ = app.add_option("--seed-range", range_, "seeds a .. b-1 (a:b; instead of --seeds)")->excludes(seeds_opt_);
    app.add_option("--shard", shard_, "job arrays: run part i of n (i/n) of the seeds and write only its record file");
    app.add_flag("--merge", merge_, "run nothing: merge the record files in <out>/campaign into the outputs");
    app.add_flag("--resume", resume_, "skip the seeds that already have records in <out>/campaign");
    app.add_flag("-q,--quiet", quiet_, "no progress line on stderr");
    app.add_option("--report-only", report_only_,
                   "run nothing: re-render the report and tables of the finished or merged campaign in DIR from its "
                   "spec.txt and campaign/ records (the other settings are ignored)");
  }
  /// The folder given to --report-only (empty: run the campaign).
  const std::string& report_only() const { return report_only_; }
  /// Applies the parsed flags (std::invalid_argument for a malformed --seed-range or --shard).
  void apply(int& seeds, long long& first_seed, RunControl& run) const {
    if (range_opt_->count()) {
      const SeedRange r = parse_seed_range(range_);
      first_seed = r.begin;
      seeds = static_cast<int>(r.size());
    }
    if (!shard_.empty()) run.shard = parse_shard(shard_);
    run.merge = merge_;
    run.resume = resume_;
    run.quiet = quiet_;
  }

 private:
  CLI::Option* seeds_opt_ = nullptr;
  CLI::Option* range_opt_ = nullptr;
  std::string range_, shard_, report_only_;
  bool merge_ = false, resume_ = false, quiet_ = false;
};

}  // namespace ccmkit::notebooks::campaign
