#include "usard/tools/offline_slam.hpp"

#include <zlib.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace usard::tools {

Status writeGzipFile(const std::string& path, const std::string& text) {
  gzFile file = gzopen(path.c_str(), "wb");
  if (file == nullptr) return fail(Error::io(fmt::format("{}: cannot write", path)));
  std::size_t done = 0;
  while (done < text.size()) {
    const auto chunk = static_cast<unsigned>(std::min<std::size_t>(text.size() - done, 1U << 20));
    if (gzwrite(file, text.data() + done, chunk) != static_cast<int>(chunk)) {
      gzclose(file);
      return fail(Error::io(fmt::format("{}: write failed", path)));
    }
    done += chunk;
  }
  if (gzclose(file) != Z_OK) return fail(Error::io(fmt::format("{}: write failed", path)));
  return {};
}

Expected<slam::CarmenLog> readCarmenFile(const std::string& path) {
  gzFile file = gzopen(path.c_str(), "rb");  // reads plain files too
  if (file == nullptr) return fail(Error::unavailable(fmt::format("{}: cannot open", path)));
  const std::unique_ptr<gzFile_s, int (*)(gzFile)> closer(file, gzclose);
  constexpr std::size_t kMaxBytes = std::size_t{2} << 30;
  std::string text;
  std::string chunk(1 << 20, '\0');
  for (;;) {
    const int n = gzread(file, chunk.data(), static_cast<unsigned>(chunk.size()));
    if (n < 0) {
      int code = 0;
      const char* what = gzerror(file, &code);
      return fail(Error::io(fmt::format("{}: {} after {} bytes", path, what, text.size())));
    }
    if (n == 0) break;
    text.append(chunk.data(), static_cast<std::size_t>(n));
    if (text.size() > kMaxBytes) return fail(Error::invalidArgument(fmt::format("{}: larger than 2 GiB", path)));
  }
  return slam::parseCarmenLog(text, path);
}

Expected<std::vector<TimedPose>> readTrajectoryFile(const std::string& path) {
  std::ifstream in(path);
  if (!in) return fail(Error::unavailable(fmt::format("{}: cannot open", path)));
  if (path.size() > 5 && path.ends_with(".json")) {
    // The simulator's truth.json: trajectory.rows of [time_s, x_m, y_m, yaw_rad, ...].
    const nlohmann::json doc = nlohmann::json::parse(in, nullptr, false);
    if (doc.is_discarded() || !doc.contains("trajectory") || !doc["trajectory"].contains("rows")) {
      return fail(Error::protocol(fmt::format("{}: not a truth.json with a trajectory", path)));
    }
    std::vector<TimedPose> poses;
    for (const auto& row : doc["trajectory"]["rows"]) {
      if (!row.is_array() || row.size() < 4 || !row[0].is_number() || !row[3].is_number()) {
        return fail(Error::protocol(fmt::format("{}: a trajectory row is not [time, x, y, yaw, ...]", path)));
      }
      poses.push_back({row[0].get<double>(), {row[1].get<double>(), row[2].get<double>(), row[3].get<double>()}});
    }
    return poses;
  }
  std::vector<TimedPose> poses;
  std::string line;
  std::size_t number = 0;
  bool csv_header = false;
  while (std::getline(in, line)) {
    ++number;
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    // The daemon's trajectory.csv: a header, then comma-separated fields.
    if (number == 1 && line.rfind("time_s,", 0) == 0) {
      csv_header = true;
      continue;
    }
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream fields(line);
    std::vector<double> values;
    double v = 0.0;
    while (fields >> v) values.push_back(v);
    if (!fields.eof()) return fail(Error::protocol(fmt::format("{}:{}: a field is not a number", path, number)));
    if (values.empty()) continue;
    if (values.size() == 4 || (csv_header && values.size() == 10)) {
      // The daemon's rows may carry the pose covariance after the pose.
      poses.push_back({values[0], {values[1], values[2], values[3]}});
    } else if (values.size() == 5) {
      poses.push_back({values[1], {values[2], values[3], values[4]}});
    } else {
      return fail(Error::protocol(fmt::format("{}:{}: {} fields; expected 'time x y yaw' or 'index time x y yaw'", path,
                                              number, values.size())));
    }
  }
  return poses;
}

Status writeTrajectoryFile(const std::string& path, const std::vector<TimedPose>& poses) {
  std::ofstream out(path);
  if (!out) return fail(Error::io(fmt::format("{}: cannot write", path)));
  out << "# time_s x_m y_m yaw_rad\n";
  for (const auto& p : poses)
    out << fmt::format("{:.6f} {:.6f} {:.6f} {:.6f}\n", p.time_s, p.pose.x, p.pose.y, p.pose.yaw);
  out.flush();
  if (!out) return fail(Error::io(fmt::format("{}: write failed", path)));
  return {};
}

OfflineSlamResult runOfflineSlam(const slam::CarmenLog& log, const OfflineSlamOptions& options,
                                 slam::ScanMatchingFrontEnd& front_end,
                                 const std::function<void(std::size_t)>& progress) {
  OfflineSlamResult result;
  std::vector<Eigen::Vector2d> points;
  std::optional<Pose2D> last_odometry;
  double score_sum = 0.0;
  std::size_t scored = 0;
  std::size_t done = 0;
  slam::PoseGraph graph(options.pose_graph);
  const bool loop_closure = options.loop_closure && !front_end.localizationOnly();
  std::vector<std::pair<int, Pose2D>> into;
  slam::LocalizationState previous_state = front_end.localizationState();
  for (const auto& scan : log.scans) {
    if (scan.rear) continue;
    const auto geometry = slam::carmenBeamGeometry(scan.ranges_m.size());
    // SICK LMS logs mark "no return" with the maximum range (81.83 m in Intel):
    // drop anything beyond what the scanner measures reliably.
    slam::rangesToPoints(scan.ranges_m, geometry.angle_min_rad, geometry.angle_increment_rad, 0.05, 30.0,
                         options.front_end.laser_in_robot, points);
    std::optional<Pose2D> prediction;
    if (options.use_odometry && last_odometry) {
      prediction = slam::compose(front_end.pose(), slam::between(*last_odometry, scan.odometry));
    }
    last_odometry = scan.odometry;
    const auto start = std::chrono::steady_clock::now();
    const slam::FrontEndResult r = front_end.addScan(points, prediction);
    result.front_end_seconds.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    const slam::LocalizationState state = front_end.localizationState();
    // As in the daemon: the scans that went into the map are the graph's
    // nodes; the others follow the correction of the node nearest in scan order.
    if (loop_closure && (r.inserted_count > 0 || graph.nodeCount() == 0)) {
      result.node_scans.push_back(result.trajectory.size());
      for (auto& submap : front_end.takeFinishedSubmaps()) graph.addFinishedSubmap(std::move(submap));
      into.assign(r.inserted_into.begin(), r.inserted_into.begin() + static_cast<std::ptrdiff_t>(r.inserted_count));
      if (r.matched_against.first >= 0 &&
          std::none_of(into.begin(), into.end(), [&](const auto& s) { return s.first == r.matched_against.first; })) {
        into.push_back(r.matched_against);
      }
      if (into.empty()) into.push_back({0, Pose2D{}});  // the very first scan
      const int node = graph.addNode(scan.time_s, r.pose.pose, points, into);
      if (options.optimize_every_n_nodes > 0 && (node + 1) % options.optimize_every_n_nodes == 0) {
        graph.optimize();
        result.optimization_seconds.push_back(graph.statistics().last_optimization_s);
      }
    }
    result.trajectory.push_back({scan.time_s, r.pose.pose});
    result.front_end_trajectory.push_back({scan.time_s, r.pose.pose});
    result.scans.push_back({r.score, r.iterations, r.matched, r.searched, r.map_updated});
    if (state == slam::LocalizationState::kLost && previous_state != slam::LocalizationState::kLost) {
      ++result.times_lost;
    }
    previous_state = state;
    ++result.scans_by_state[static_cast<std::size_t>(state)];
    if (r.map_updated) ++result.map_updates;
    if (r.matched) {
      score_sum += r.score;
      ++scored;
    }
    if (progress) progress(++done);
  }
  {
    std::vector<double> times;
    times.reserve(result.trajectory.size());
    for (const auto& p : result.trajectory) times.push_back(p.time_s);
    result.timestamps = slam::checkTimestamps(times);
  }
  result.searches = front_end.searches();
  result.mean_score = scored > 0 ? score_sum / static_cast<double>(scored) : 0.0;
  if (loop_closure && graph.nodeCount() > 0) {
    graph.optimize();
    result.optimization_seconds.push_back(graph.statistics().last_optimization_s);
    result.pose_graph = graph.statistics();
    result.constraints = graph.constraints();
    result.rejected_closures = graph.rejectedClosures();
    result.pose_graph_bytes = graph.memoryBytes();
    // Every scan follows the correction of the node nearest to it in scan
    // order (by index: a log's times may repeat or go backwards).
    std::size_t k = 0;
    for (std::size_t i = 0; i < result.trajectory.size(); ++i) {
      while (k + 1 < result.node_scans.size() && result.node_scans[k + 1] <= i) ++k;
      std::size_t nearest = k;
      if (k + 1 < result.node_scans.size() && result.node_scans[k] < i &&
          result.node_scans[k + 1] - i < i - result.node_scans[k]) {
        nearest = k + 1;
      }
      result.trajectory[i].pose =
          slam::compose(graph.correctionOfNode(static_cast<int>(nearest)), result.trajectory[i].pose);
    }
    result.map = graph.buildMap(options.front_end.grid, options.front_end.laser_in_robot);
  } else {
    result.map = front_end.map(0);
  }
  return result;
}

}  // namespace usard::tools
