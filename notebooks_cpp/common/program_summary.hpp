#pragma once
// What a comparison program tells the main job: its report and the headline lines for the index.

#include <filesystem>
#include <string>
#include <vector>

namespace ccmkit::notebooks {

struct ProgramSummary {
  std::string name;
  std::filesystem::path report;
  std::vector<std::string> headlines;
  bool ok = true;
};

}  // namespace ccmkit::notebooks
