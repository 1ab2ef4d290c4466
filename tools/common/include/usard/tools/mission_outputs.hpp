// Reading a simulated run's output folder back, for usar-eval and the
// functional tests alike.
#pragma once

#include <cstddef>
#include <optional>
#include <string>

#include "usard/core/slam/trajectory_metrics.hpp"

namespace usard::tools {

/// trajectory.csv against truth.json in a run's folder.
struct TruthComparison {
  slam::AbsoluteTrajectoryError ate;
  std::size_t pairs{0};  ///< poses paired by time (to the 10 ms)
};

/// The run's trajectory against the simulator's truth, poses paired by
/// time, after a rigid fit. Nullopt when a file is missing or unreadable,
/// or fewer than 3 poses pair.
[[nodiscard]] std::optional<TruthComparison> compareWithTruth(const std::string& run_dir);

/// Occupied cells of the run's saved map (map.yaml and its map.pgm, read as
/// map_server does): a second copy of a wall adds many. Nullopt without a
/// readable map.
[[nodiscard]] std::optional<std::size_t> occupiedMapCells(const std::string& run_dir);

}  // namespace usard::tools
