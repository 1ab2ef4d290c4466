// usar-slam: the daemon's SLAM run offline on a recorded CARMEN log.
//   usar-slam --carmen LOG --out DIR
// writes DIR/trajectory.txt (time x y yaw per scan), DIR/map.pgm and
// DIR/timing.json, with a progress bar on stderr.

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numeric>

#include <fmt/format.h>
#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>

#include "usard/tools/offline_slam.hpp"
#include "usard/tools/progress_bar.hpp"
#include "usard/tools/slam_cli.hpp"

namespace {

constexpr int kExitDataError = 65;
constexpr int kExitNoInput = 66;
constexpr int kExitIo = 74;

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Runs the SLAM front end and back end on a CARMEN log."};
  std::string carmen;
  std::string out = "usar-slam-out";
  usard::tools::SlamCliOptions cli;
  app.add_option("--carmen", carmen, "CARMEN log (.log or .log.gz)")->required();
  app.add_option("--out", out, "output directory");
  std::string constraints_path;
  app.add_option(
      "--constraints", constraints_path,
      "with --loop-closure: write the pose graph's constraints (submap's first scan, scan, loop, x, y, yaw, active)");
  std::string rejections_path;
  app.add_option("--rejected-closures", rejections_path,
                 "with --loop-closure: write each rejected loop closure (scan, submap's first scan, reason: "
                 "ambiguous, poor-refinement or inconsistent, score, runner-up score, residual in sigmas)");
  std::string scans_path;
  app.add_option(
      "--scans", scans_path,
      "write one line per scan: index, front-end x y yaw, score, iterations, matched, searched, map updated");
  std::string map_yaml;
  std::vector<double> start{0.0, 0.0, 0.0};
  app.add_option("--map", map_yaml,
                 "localisation only on a saved map (map_server map.yaml): no mapping, no loop closure");
  app.add_option("--start", start, "with --map: the first scan's pose in the map, x y yaw [m m rad]")
      ->expected(3)
      ->delimiter(',');
  usard::tools::addSlamOptions(app, cli);
  CLI11_PARSE(app, argc, argv);

  auto log = usard::tools::readCarmenFile(carmen);
  if (!log) {
    std::cerr << "usar-slam: " << log.error().message << '\n';
    return log.error().code == usard::Error::Code::kUnavailable ? kExitNoInput : kExitDataError;
  }
  if (log->truncated_tail) std::cerr << "usar-slam: " << carmen << ": the last line is cut off; ignored\n";
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) {
    std::cerr << "usar-slam: " << out << ": " << ec.message() << '\n';
    return kExitIo;
  }
  const usard::tools::OfflineSlamOptions options = usard::tools::toOfflineOptions(cli);
  usard::slam::ScanMatchingFrontEnd front_end(options.front_end);
  if (!map_yaml.empty()) {
    auto map = usard::tools::readSavedMap(map_yaml);
    if (!map) {
      std::cerr << "usar-slam: " << map.error().message << '\n';
      return map.error().code == usard::Error::Code::kUnavailable ? kExitNoInput : kExitDataError;
    }
    front_end.useFixedMap(*map, {start[0], start[1], start[2]});
  }
  usard::tools::ProgressBar bar(static_cast<std::size_t>(std::count_if(log->scans.begin(), log->scans.end(),
                                                                       [](const auto& s) { return !s.rear; })),
                                "scans");
  const auto result = usard::tools::runOfflineSlam(*log, options, front_end, [&](std::size_t n) { bar.update(n); });
  if (!result.timestamps.usable()) {
    std::cerr << "usar-slam: warning: the log's scan times are " << result.timestamps.describe()
              << ": SLAM went by scan index and node id; trajectory.txt keeps the log's times, so pair it with a "
                 "reference by index (usar-eval slam does so itself)\n";
  }
  if (auto s = usard::tools::writeTrajectoryFile(out + "/trajectory.txt", result.trajectory); !s) {
    std::cerr << "usar-slam: " << s.error().message << '\n';
    return kExitIo;
  }
  if (auto s = usard::tools::writeMaps(*result.map, result.trajectory, out); !s) {
    std::cerr << "usar-slam: " << s.error().message << '\n';
    return kExitIo;
  }
  if (!constraints_path.empty()) {
    std::ofstream c(constraints_path);
    c << "# first_scan_of_submap scan is_loop_closure x_m y_m yaw_rad active\n";
    for (const auto& k : result.constraints) {
      c << fmt::format("{} {} {} {:.4f} {:.4f} {:.5f} {}\n",
                       result.node_scans[static_cast<std::size_t>(k.submap_first_node)],
                       result.node_scans[static_cast<std::size_t>(k.node)], k.loop ? 1 : 0, k.relative.x, k.relative.y,
                       k.relative.yaw, k.active ? 1 : 0);
    }
  }
  if (!rejections_path.empty()) {
    if (auto s = usard::tools::writeRejectedClosures(result, rejections_path); !s) {
      std::cerr << "usar-slam: " << s.error().message << '\n';
      return kExitIo;
    }
  }
  if (!scans_path.empty()) {
    std::ofstream f(scans_path);
    f << "# scan x_m y_m yaw_rad score iterations matched searched map_updated (front end, before loop closure)\n";
    for (std::size_t i = 0; i < result.scans.size(); ++i) {
      const auto& r = result.scans[i];
      const auto& p = result.front_end_trajectory[i].pose;
      f << fmt::format("{} {:.4f} {:.4f} {:.5f} {:.4f} {} {} {} {}\n", i, p.x, p.y, p.yaw, r.score, r.iterations,
                       r.matched ? 1 : 0, r.searched ? 1 : 0, r.map_updated ? 1 : 0);
    }
  }
  const nlohmann::json timing = usard::tools::timingSummary(result, front_end);
  std::ofstream(out + "/timing.json") << timing.dump(2) << '\n';
  std::cout << fmt::format("{} scans, front end {:.3f} ms/scan mean ({:.3f} ms p95), {} searches, map {} m^2\n",
                           result.trajectory.size(), timing["front_end_ms"]["mean"].get<double>(),
                           timing["front_end_ms"]["p95"].get<double>(), result.searches,
                           timing["map"]["area_m2"].get<double>());
  if (front_end.localizationOnly()) {
    const auto& l = timing["localization"];
    std::cout << fmt::format("localisation: {} scans tracking, {} relocalising, {} lost ({} times); now {}\n",
                             l["scans_tracking"].get<std::size_t>(), l["scans_relocalizing"].get<std::size_t>(),
                             l["scans_lost"].get<std::size_t>(), l["times_lost"].get<std::size_t>(),
                             l["final_state"].get<std::string>());
  }
  std::cout << "wrote " << out << "/trajectory.txt, map.pgm, map.yaml, map.png, map.tif, timing.json\n";
  return 0;
}
