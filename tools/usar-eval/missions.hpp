#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace usard::tools {

/// usar-eval missions: whole simulated missions on each scenario and seed,
/// with the world model taking the visual camera only, the thermal camera
/// only, or both (implicit fusion), each with negative evidence on and
/// off, scored by usar-eval victims' rule.
struct MissionsArgs {
  std::string usard;       ///< the daemon to run
  std::string source_dir;  ///< the checkout: config/ and config/scenarios/
  std::string out;         ///< keep every run here (empty: a temporary folder, removed)
  std::vector<std::string> scenarios{"office-loop", "rescue-arena"};
  /// Seeds no setting was chosen on (the world model was developed on
  /// dev-ward, seeds 11 to 13).
  std::vector<std::uint64_t> seeds{101, 102, 103};
  int jobs{1};            ///< missions at once
  double threshold{0.8};  ///< the operating point
  /// Score the runs already under `out` again instead of running them.
  bool rescore{false};
};

int runMissions(const MissionsArgs& args);

}  // namespace usard::tools
