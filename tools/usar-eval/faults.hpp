#pragma once

#include <string>
#include <vector>

namespace usard::tools {

/// usar-eval faults: every fault mode on each motion sensor, one simulated
/// mission each, against the same mission without a fault.
struct FaultMatrixArgs {
  std::string usard;       ///< the daemon to run
  std::string source_dir;  ///< the checkout: config/ and config/scenarios/
  std::string out;         ///< keep each run's outputs and log here (empty: a temporary folder, removed)
  std::vector<std::string> scenarios{"room", "office-loop"};
  std::vector<std::string> devices{"laser", "imu", "wheel_encoders"};
  std::vector<std::string> modes{"off", "stuck", "garbage", "slow", "delayed", "intermittent"};
  double fault_at_fraction{0.3};  ///< the fault starts this far into the mission
  double fault_duration_s{5.0};
  std::uint64_t seed{42};
  bool without_loop_closure{true};  ///< also run every cell with loop closure off
};

int runFaultMatrix(const FaultMatrixArgs& args);

}  // namespace usard::tools
