#include "usard/tools/slam_cli.hpp"

#include "usard/daemon/map_export.hpp"

#include <algorithm>
#include <fstream>
#include <map>
#include <numeric>

#include <fmt/format.h>

namespace usard::tools {

void addSlamOptions(CLI::App& app, SlamCliOptions& o) {
  app.add_option("--resolution", o.resolution_m, "finest map resolution [m]")->check(CLI::Range(0.005, 1.0));
  app.add_option("--levels", o.levels, "map pyramid levels")->check(CLI::Range(1, 6));
  app.add_option("--update-distance", o.update_distance_m, "map update gate [m]")->check(CLI::Range(0.0, 10.0));
  app.add_option("--update-angle", o.update_angle_rad, "map update gate [rad]")->check(CLI::Range(0.0, 6.3));
  app.add_option("--robust-scale", o.robust_scale, "Cauchy scale on the match residual (0: off)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--prior-translation-weight", o.prior_translation_weight,
                 "the front end's match is held near the prediction: weight per metre (0: no prior)")
      ->check(CLI::Range(0.0, 1e4));
  app.add_option("--prior-rotation-weight", o.prior_rotation_weight, "the same per radian (0: no prior)")
      ->check(CLI::Range(0.0, 1e4));
  app.add_option("--coarse-iterations", o.coarse_iterations, "Gauss-Newton iterations on the coarser levels")
      ->check(CLI::Range(1, 100));
  app.add_option("--fine-iterations", o.fine_iterations, "Gauss-Newton iterations on the finest level")
      ->check(CLI::Range(1, 100));
  app.add_flag("--no-odometry", o.no_odometry, "ignore odometry: the last pose is the initial guess");
  app.add_flag("--no-search", o.no_search, "no correlative search when a match is poor");
  app.add_flag("--loop-closure", o.loop_closure,
               "submaps, loop closure and pose-graph optimisation; wrong closures are set aside and every rejected "
               "one is reported, but the 8 cm goal is not met on every log (README, SLAM)");
  app.add_option("--submap-scans", o.submap_scans, "scans per submap step")->check(CLI::Range(2, 100000));
  app.add_option("--matching-scans", o.matching_scans,
                 "with loop closure: scans per step of the front end's own matching map (0: match against the "
                 "submaps)")
      ->check(CLI::Range(0, 100000));
  app.add_option("--degenerate-ratio", o.degenerate_ratio,
                 "a match whose weaker translation information is below this fraction of the stronger keeps the "
                 "odometry's pose along the weak direction (0: off)")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--search-ambiguity-radius", o.search_ambiguity_radius_m,
                 "drop a correlative search whose best pose has a rival this far away [m] (0: no test)")
      ->check(CLI::Range(0.0, 5.0));
  app.add_option("--search-ambiguity", o.search_max_ambiguity, "the rival's share of the best score that drops it")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--matcher-cache", o.pose_graph.matcher_cache_size,
                 "loop-closure search pyramids kept (the rest are rebuilt from the compact submaps when searched)")
      ->check(CLI::Range(1, 100000));
  auto& g = o.pose_graph;
  app.add_option("--loop-window", g.search.linear_window_m, "loop-closure search window [m]")
      ->check(CLI::Range(0.1, 50.0));
  app.add_option("--loop-angle", g.search.angular_window_rad, "loop-closure search window [rad]")
      ->check(CLI::Range(0.0, 3.2));
  app.add_option("--loop-min-score", g.min_loop_score, "score a loop closure needs")->check(CLI::Range(0.0, 1.0));
  app.add_option("--loop-search-score", g.search.min_score, "branch-and-bound score threshold")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--loop-huber", g.loop_huber_sigmas, "Huber scale of loop closures [sigma]")
      ->check(CLI::Range(0.01, 1e6));
  using Kernel = slam::PoseGraphOptions::LoopKernel;
  app.add_option("--loop-kernel", g.loop_kernel,
                 "robust kernel on loop closures: huber, dcs (dynamic covariance scaling) or huber-then-dcs")
      ->transform(CLI::CheckedTransformer(
          std::map<std::string, Kernel>{
              {"huber", Kernel::kHuber}, {"dcs", Kernel::kDcs}, {"huber-then-dcs", Kernel::kHuberThenDcs}},
          CLI::ignore_case));
  app.add_option("--dcs-phi", g.dcs_phi, "dynamic covariance scaling's phi [chi^2]")->check(CLI::Range(1e-3, 1e6));
  app.add_option("--intra-huber", g.intra_huber_sigmas, "Huber scale of node-in-submap constraints [sigma] (0: none)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--loop-sigma-xy", g.loop_sigma_xy_m, "loop-closure sigma [m]")->check(CLI::Range(1e-4, 10.0));
  app.add_option("--loop-sigma-yaw", g.loop_sigma_yaw_rad, "loop-closure sigma [rad]")->check(CLI::Range(1e-5, 1.0));
  app.add_option("--intra-sigma-xy", g.intra_sigma_xy_m, "node-in-submap sigma [m]")->check(CLI::Range(1e-4, 10.0));
  app.add_option("--intra-sigma-yaw", g.intra_sigma_yaw_rad, "node-in-submap sigma [rad]")
      ->check(CLI::Range(1e-5, 1.0));
  app.add_option("--loop-distance", g.max_constraint_distance_m, "largest node-to-submap distance searched [m]")
      ->check(CLI::Range(0.0, 1000.0));
  app.add_option("--loop-ambiguity", g.max_ambiguity_ratio,
                 "drop a closure whose runner-up (farther than --loop-ambiguity-radius) scores this fraction of it")
      ->check(CLI::Range(0.0, 1.0));
  app.add_option("--loop-ambiguity-radius", g.search.ambiguity_radius_m, "runner-up distance [m] (0: no check)")
      ->check(CLI::Range(0.0, 10.0));
  app.add_option("--loop-reject", g.loop_reject_sigmas,
                 "set aside closures the optimised graph disagrees with by more sigmas (0: never)")
      ->check(CLI::Range(0.0, 1e6));
  app.add_option("--loop-stride", g.loop_node_stride, "every n-th node is searched")->check(CLI::Range(1, 1000));
}

Expected<slam::LogOddsGrid> readSavedMap(const std::string& yaml_path) {
  return daemon::readMapServerPair(yaml_path);
}

OfflineSlamOptions toOfflineOptions(const SlamCliOptions& cli) {
  OfflineSlamOptions o;
  o.front_end.grid.resolution_m = cli.resolution_m;
  o.front_end.levels = cli.levels;
  o.front_end.update_distance_m = cli.update_distance_m;
  o.front_end.update_angle_rad = cli.update_angle_rad;
  o.front_end.matcher.robust_scale = cli.robust_scale;
  o.front_end.matcher.prior_translation_weight = cli.prior_translation_weight;
  o.front_end.matcher.prior_rotation_weight = cli.prior_rotation_weight;
  o.front_end.coarse_iterations = cli.coarse_iterations;
  o.front_end.fine_iterations = cli.fine_iterations;
  o.front_end.search_enabled = !cli.no_search;
  o.front_end.degenerate_ratio = cli.degenerate_ratio;
  o.front_end.search_ambiguity_radius_m = cli.search_ambiguity_radius_m;
  o.front_end.search_max_ambiguity = cli.search_max_ambiguity;
  o.use_odometry = !cli.no_odometry;
  o.loop_closure = cli.loop_closure;
  o.pose_graph = cli.pose_graph;
  o.front_end.submap_scans = o.loop_closure ? cli.submap_scans : 0;
  o.front_end.matching_scans = cli.matching_scans;
  return o;
}

nlohmann::json timingSummary(const OfflineSlamResult& result, const slam::ScanMatchingFrontEnd& front_end) {
  std::vector<double> ms;
  ms.reserve(result.front_end_seconds.size());
  for (double s : result.front_end_seconds) ms.push_back(s * 1e3);
  std::sort(ms.begin(), ms.end());
  const double mean = ms.empty() ? 0.0 : std::accumulate(ms.begin(), ms.end(), 0.0) / static_cast<double>(ms.size());
  const auto at = [&](double q) {
    return ms.empty() ? 0.0 : ms[static_cast<std::size_t>(q * static_cast<double>(ms.size() - 1))];
  };
  const auto& map = result.map ? *result.map : front_end.map(0);
  const double cell_area = map.resolution() * map.resolution();
  std::vector<double> opt = result.optimization_seconds;
  std::sort(opt.begin(), opt.end());
  const double opt_max_ms = opt.empty() ? 0.0 : opt.back() * 1e3;
  return {
      {"loop_closure",
       {{"optimizations", result.pose_graph.optimizations},
        {"optimization_ms_max", opt_max_ms},
        {"optimization_s_total", result.pose_graph.total_optimization_s},
        {"search_s_total", result.pose_graph.total_search_s},
        {"loop_searches", result.pose_graph.loop_searches},
        {"loop_closures", result.pose_graph.loop_closures},
        {"ambiguous_closures", result.pose_graph.ambiguous_closures},
        {"rejected_closures", result.pose_graph.rejected_closures},
        {"poor_closures", result.pose_graph.poor_closures},
        {"submaps", result.pose_graph.submaps},
        {"memory_bytes", result.pose_graph_bytes},
        {"submap_bytes", result.pose_graph.submap_bytes},
        {"search_pyramid_bytes", result.pose_graph.matcher_bytes},
        {"search_pyramid_builds", result.pose_graph.matcher_builds}}},
      {"scans", result.trajectory.size()},
      {"localization",
       {{"fixed_map", front_end.localizationOnly()},
        {"final_state", slam::toString(front_end.localizationState())},
        {"times_lost", result.times_lost},
        {"scans_tracking", result.scans_by_state[static_cast<std::size_t>(slam::LocalizationState::kTracking)]},
        {"scans_relocalizing", result.scans_by_state[static_cast<std::size_t>(slam::LocalizationState::kRelocalizing)]},
        {"scans_lost", result.scans_by_state[static_cast<std::size_t>(slam::LocalizationState::kLost)]}}},
      {"front_end_ms", {{"mean", mean}, {"p50", at(0.5)}, {"p95", at(0.95)}, {"max", at(1.0)}}},
      {"searches", result.searches},
      {"degenerate_scans", front_end.degenerateScans()},
      {"ambiguous_searches", front_end.ambiguousSearches()},
      {"map_updates", result.map_updates},
      {"mean_score", result.mean_score},
      {"timestamps", result.timestamps.describe()},
      {"map",
       {{"resolution_m", map.resolution()},
        {"width_cells", map.bounds().width()},
        {"height_cells", map.bounds().height()},
        {"area_m2", static_cast<double>(map.bounds().width()) * map.bounds().height() * cell_area},
        {"known_area_m2", static_cast<double>(map.knownCells()) * cell_area},
        {"memory_bytes", map.memoryBytes()},
        {"front_end_memory_bytes", front_end.memoryBytes()}}},
  };
}

Status writeRejectedClosures(const OfflineSlamResult& result, const std::string& path) {
  std::ofstream out(path);
  if (!out) return fail(Error::io(fmt::format("{}: cannot write", path)));
  out << "# scan submap_first_scan reason score runner_up residual_sigmas\n";
  const auto scan_of = [&](int node) -> long long {
    return node >= 0 && static_cast<std::size_t>(node) < result.node_scans.size()
               ? static_cast<long long>(result.node_scans[static_cast<std::size_t>(node)])
               : -1;
  };
  for (const auto& r : result.rejected_closures) {
    out << fmt::format("{} {} {} {:.4f} {:.4f} {:.2f}\n", scan_of(r.node), scan_of(r.submap_first_node),
                       slam::toString(r.reason), r.score, r.runner_up, r.residual_sigmas);
  }
  out.flush();
  if (!out) return fail(Error::io(fmt::format("{}: write failed", path)));
  return {};
}

Status writeMaps(const slam::LogOddsGrid& grid, const std::vector<TimedPose>& trajectory, const std::string& dir) {
  if (auto s = daemon::writeMapServerPair(grid, dir + "/map"); !s) return s;
  std::vector<Pose2D> path;
  path.reserve(trajectory.size());
  for (const auto& p : trajectory) path.push_back(p.pose);
  if (auto s = daemon::writeMapPng(grid, path, {}, dir + "/map.png"); !s) return s;
  return daemon::writeGeoTiff(grid, path, {}, dir + "/map.tif");
}

}  // namespace usard::tools
