#pragma once

#include <string>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "usard/core/error.hpp"
#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/tools/offline_slam.hpp"

namespace usard::tools {

/// The SLAM knobs usar-slam and usar-eval share on their command lines.
struct SlamCliOptions {
  double resolution_m{0.05};
  int levels{3};
  double update_distance_m{0.4};
  double update_angle_rad{0.9};
  double robust_scale{0.0};
  double prior_translation_weight{0.0};
  double prior_rotation_weight{0.0};
  int coarse_iterations{5};
  int fine_iterations{10};
  bool no_odometry{false};
  bool no_search{false};
  bool loop_closure{false};
  int submap_scans{3};
  int matching_scans{0};
  double degenerate_ratio{0.0};
  double search_ambiguity_radius_m{0.5};
  double search_max_ambiguity{0.99};
  /// Every node (a scan that went into the map) is searched, as in the daemon.
  slam::PoseGraphOptions pose_graph{.loop_node_stride = 1};
};

void addSlamOptions(CLI::App& app, SlamCliOptions& options);
[[nodiscard]] OfflineSlamOptions toOfflineOptions(const SlamCliOptions& cli);

/// Front-end time per scan (mean, p95, max in ms) and the map's size.
[[nodiscard]] nlohmann::json timingSummary(const OfflineSlamResult& result,
                                           const slam::ScanMatchingFrontEnd& front_end);

/// A map saved by usar-slam or the daemon (map_server's map.yaml and its
/// image), for localisation only.
[[nodiscard]] Expected<slam::LogOddsGrid> readSavedMap(const std::string& yaml_path);

/// One line per rejected loop closure: the node's scan, the scan that
/// started the submap, the reason, the scores and the residual.
[[nodiscard]] Status writeRejectedClosures(const OfflineSlamResult& result, const std::string& path);

/// map.pgm + map.yaml (map_server), map.png and map.tif (GeoTIFF with the
/// path) of a grid into `dir`.
[[nodiscard]] Status writeMaps(const slam::LogOddsGrid& grid, const std::vector<TimedPose>& trajectory,
                               const std::string& dir);

}  // namespace usard::tools
