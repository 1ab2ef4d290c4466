#include "usard/tools/mission_outputs.hpp"

#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <vector>

#include <nlohmann/json.hpp>

#include "usard/core/pose.hpp"
#include "usard/daemon/map_export.hpp"
#include "usard/tools/read_file.hpp"

namespace usard::tools {

std::optional<TruthComparison> compareWithTruth(const std::string& run_dir) {
  const auto truth_text = readWholeFile(run_dir + "/truth.json");
  const auto csv_text = readWholeFile(run_dir + "/trajectory.csv");
  if (!truth_text || !csv_text) return std::nullopt;
  const auto truth = nlohmann::json::parse(*truth_text, nullptr, false);
  if (truth.is_discarded() || !truth.contains("trajectory")) return std::nullopt;
  std::map<long, Pose2D> truth_at;
  for (const auto& row : truth["trajectory"].value("rows", nlohmann::json::array())) {
    if (!row.is_array() || row.size() < 4) continue;
    truth_at[std::lround(row[0].get<double>() * 100)] = {row[1].get<double>(), row[2].get<double>(),
                                                         row[3].get<double>()};
  }
  std::vector<Pose2D> estimate, reference;
  std::istringstream csv(*csv_text);
  std::string line;
  std::getline(csv, line);  // header
  while (std::getline(csv, line)) {
    double t = 0, x = 0, y = 0, yaw = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &t, &x, &y, &yaw) != 4) continue;
    const auto it = truth_at.find(std::lround(t * 100));
    if (it == truth_at.end()) continue;
    estimate.push_back({x, y, yaw});
    reference.push_back(it->second);
  }
  if (estimate.size() < 3) return std::nullopt;
  return TruthComparison{slam::absoluteTrajectoryError(estimate, reference), estimate.size()};
}

std::optional<std::size_t> occupiedMapCells(const std::string& run_dir) {
  const auto map = daemon::readMapServerPair(run_dir + "/map.yaml");
  if (!map) return std::nullopt;
  std::size_t n = 0;
  for (const float p : map->probabilities())
    n += p > daemon::kOccupiedThreshold ? 1 : 0;  // map_server: occupied above 0.65
  return n;
}

}  // namespace usard::tools
