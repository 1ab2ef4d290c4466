#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "usard/core/slam/carmen_log.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/tools/offline_slam.hpp"

namespace usard::tools {

/// A CARMEN log as the public ones were recorded: a 180-degree scanner with
/// few beams, a scan stored only after the robot moved or turned enough,
/// and odometry with the shared noisy-odometry recipe
/// (../shared/data/carmen/noisy-odometry/README.md): each step's increment
/// gets Gaussian noise of sigma_xy = 0.10 |dt| + 0.01 m and
/// sigma_theta = 0.10 |dtheta| + 0.02 rad/m |dt| + 0.005 rad.
struct SimulatedLogOptions {
  int beams{180};
  /// Readings beyond this are "no return" and written as the SICK's 81.83 m.
  double max_range_m{40.0};
  double range_noise_m{0.01};
  /// A scan is stored when the robot has moved this far or turned this much
  /// since the last one.
  double step_m{0.5};
  double step_rad{0.35};
  /// The truth is sampled this often to find those moments.
  double sample_period_s{0.05};
  bool noisy_odometry{true};
  std::uint64_t seed{1};  ///< the range and odometry noise
};

struct SimulatedLog {
  slam::CarmenLog log;               ///< FLASER scans; their pose and odometry are the noisy odometry
  std::vector<TimedPose> reference;  ///< the true laser pose of each scan
};

/// The log options of the generated-building suite's building `seed`: its
/// beams (180 or 361), step (0.25-1 m), range noise and range, drawn from
/// the seed, so that the suite covers what the public logs vary in.
[[nodiscard]] SimulatedLogOptions buildingLogOptions(std::uint64_t seed);

/// Drives the world's robot path and records it. The laser is at the
/// robot's origin, facing forward, at the laser mount's height.
[[nodiscard]] SimulatedLog simulateCarmenLog(const hal::sim::SimWorld& world, const SimulatedLogOptions& options);

/// The log as CARMEN text (FLASER lines after a comment), and the reference
/// as 'idx t x y theta' lines, as the shared noisy-odometry runs have them.
[[nodiscard]] std::string formatCarmenLog(const SimulatedLog& log, const std::string& comment);
[[nodiscard]] std::string formatReference(const SimulatedLog& log);

}  // namespace usard::tools
