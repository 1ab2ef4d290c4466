#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/slam/carmen_log.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/slam/pose_graph.hpp"
#include "usard/core/slam/timestamps.hpp"

namespace usard::tools {

struct TimedPose {
  double time_s{0.0};
  Pose2D pose;
};

/// Writes `text` gzip-compressed.
[[nodiscard]] Status writeGzipFile(const std::string& path, const std::string& text);

/// Reads a CARMEN log, gzip-compressed or plain.
[[nodiscard]] Expected<slam::CarmenLog> readCarmenFile(const std::string& path);

/// Reads a trajectory: one pose per line, "time x y yaw", or the noisy-odometry
/// references' "index time x y yaw"; '#' starts a comment. Also the daemon's
/// trajectory.csv and the simulator's truth.json.
[[nodiscard]] Expected<std::vector<TimedPose>> readTrajectoryFile(const std::string& path);
[[nodiscard]] Status writeTrajectoryFile(const std::string& path, const std::vector<TimedPose>& poses);

struct OfflineSlamOptions {
  slam::FrontEndOptions front_end{};
  /// Odometry as the matcher's initial guess (off: the last pose, as hector).
  bool use_odometry{true};
  /// Submaps, loop closure and pose-graph optimisation behind the front end.
  bool loop_closure{true};
  slam::PoseGraphOptions pose_graph{};
  int optimize_every_n_nodes{30};
};

/// What the front end did with one scan (usar-slam --scans).
struct ScanRecord {
  double score{0.0};
  int iterations{0};
  bool matched{false};
  bool searched{false};
  bool map_updated{false};
};

struct OfflineSlamResult {
  std::vector<TimedPose> trajectory;            ///< one pose per front-laser scan
  std::vector<TimedPose> front_end_trajectory;  ///< before loop closure
  std::vector<ScanRecord> scans;
  std::vector<double> front_end_seconds;
  std::size_t searches{0};
  std::size_t map_updates{0};
  double mean_score{0.0};
  std::vector<double> optimization_seconds;
  slam::PoseGraphStatistics pose_graph{};
  /// The pose graph's constraints, for inspection (usar-slam --constraints),
  /// and the scan index of each graph node.
  std::vector<slam::PoseGraph::ConstraintView> constraints;
  std::vector<std::size_t> node_scans;
  /// Every loop closure rejected, and why (node ids index node_scans).
  std::vector<slam::RejectedClosure> rejected_closures;
  /// The pose graph's own memory at the end (scans, compact submaps, pyramids).
  std::size_t pose_graph_bytes{0};
  /// The map from every scan at its final pose (finest resolution).
  std::optional<slam::LogOddsGrid> map;
  /// Scans that ended in each localisation state (indexed by the enum),
  /// and how often tracking was lost, on a fixed map.
  std::array<std::size_t, 4> scans_by_state{};
  std::size_t times_lost{0};
  /// The front-laser scans' times: SLAM goes by scan index and node id
  /// whatever they are, but a reader of the trajectory's times must know.
  slam::TimestampReport timestamps{};
};

/// Runs the SLAM pipeline over a log's front-laser scans. `progress` is
/// called with the number of scans done. A front end on a fixed map
/// (useFixedMap) localises only: no loop closure, the map is its map.
[[nodiscard]] OfflineSlamResult runOfflineSlam(const slam::CarmenLog& log, const OfflineSlamOptions& options,
                                               slam::ScanMatchingFrontEnd& front_end,
                                               const std::function<void(std::size_t)>& progress = {});

}  // namespace usard::tools
