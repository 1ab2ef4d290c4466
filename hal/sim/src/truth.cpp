#include "usard/hal/sim/truth.hpp"

#include <cmath>

namespace usard::hal::sim {
namespace {

using nlohmann::json;

double round6(double v) {
  return std::round(v * 1e6) / 1e6;
}

json mountJson(const SensorMount& m, bool camera) {
  json j = {{"position_m", {m.position.x(), m.position.y(), m.position.z()}}, {"yaw_rad", round6(m.yaw_rad)}};
  if (camera) {
    j["pitch_rad"] = round6(m.pitch_rad);
    j["roll_rad"] = round6(m.roll_rad);
    j["hfov_rad"] = round6(m.hfov_rad);
  }
  return j;
}

json intrinsicsJson(const CameraIntrinsics& k) {
  return {{"width", k.width}, {"height", k.height}, {"fx", k.fx}, {"fy", k.fy}, {"cx", k.cx}, {"cy", k.cy}};
}

}  // namespace

nlohmann::json truthDocument(const SimWorld& world, const TruthCameras& cameras, Duration until,
                             double trajectory_rate_hz) {
  // The map frame is the robot's base at t = 0.
  const Pose2D start = world.robotAt(TimePoint{}).pose;
  const double c = std::cos(start.yaw), s = std::sin(start.yaw);
  auto toMap = [&](const Eigen::Vector3d& p) {
    const double dx = p.x() - start.x, dy = p.y() - start.y;
    return json::array({round6(c * dx + s * dy), round6(-s * dx + c * dy), round6(p.z())});
  };
  auto toWorld = [](const Eigen::Vector3d& p) { return json::array({round6(p.x()), round6(p.y()), round6(p.z())}); };

  json doc;
  doc["format"] = "usard-truth";
  doc["version"] = 1;
  doc["scenario"] = world.name();
  doc["scenario_seed"] = world.scenarioSeed();
  doc["map_frame"] = {{"description", "the robot's base frame at t = 0"},
                      {"origin_in_world", {round6(start.x), round6(start.y), 0.0}},
                      {"yaw_in_world_rad", round6(start.yaw)}};

  static const std::map<ObjectKind, const char*> kLists{{ObjectKind::kVictim, "victims"},
                                                        {ObjectKind::kMannequin, "mannequins"},
                                                        {ObjectKind::kPoster, "posters"},
                                                        {ObjectKind::kHeatSource, "heat_sources"},
                                                        {ObjectKind::kHazmatSign, "hazmat_signs"}};
  for (const auto& [kind, name] : kLists) doc[name] = json::array();
  for (const auto& o : world.scene().objects()) {
    const auto it = kLists.find(o.kind);
    if (it == kLists.end()) continue;
    json j = {{"id", o.id},
              {"position_map", toMap(o.position)},
              {"position_world", toWorld(o.position)},
              {"heading_map_rad", round6(normalizeAngle(o.heading_rad - start.yaw))}};
    switch (o.kind) {
      case ObjectKind::kVictim:
      case ObjectKind::kMannequin:
        j["posture"] = o.label;
        j["head_map"] = toMap(o.head);
        j["height_m"] = o.height_m;
        if (o.kind == ObjectKind::kVictim) j["skin_c"] = o.temperature_c;
        break;
      case ObjectKind::kHazmatSign:
        j["class"] = o.label;
        j["size_m"] = o.height_m;
        break;
      case ObjectKind::kHeatSource:
        j["kind"] = o.label;
        j["surface_c"] = o.temperature_c;
        break;
      default: break;
    }
    doc[it->second].push_back(std::move(j));
  }

  json rows = json::array();
  const auto step = durationFromSeconds(1.0 / trajectory_rate_hz);
  for (TimePoint t{}; t <= TimePoint{} + until; t += step) {
    const RobotMotion m = world.robotAt(t);
    const Eigen::Vector3d p(m.pose.x, m.pose.y, 0);
    const json map = toMap(p);
    rows.push_back({round6(toSeconds(t)), map[0], map[1], round6(normalizeAngle(m.pose.yaw - start.yaw)),
                    round6(m.speed_m_s), round6(m.yaw_rate_rad_s)});
  }
  doc["trajectory"] = {{"frame", "map"},
                       {"rate_hz", trajectory_rate_hz},
                       {"columns", {"time_s", "x_m", "y_m", "yaw_rad", "speed_m_s", "yaw_rate_rad_s"}},
                       {"rows", std::move(rows)}};
  const SimSensors& r = world.sensors();
  doc["extrinsics"] = {{"frame", "base (x forward, y left, z up)"},
                       {"laser", mountJson(r.laser, false)},
                       {"visual_camera", mountJson(r.visual_camera, true)},
                       {"thermal_camera", mountJson(r.thermal_camera, true)}};
  doc["intrinsics"] = {{"visual_camera", intrinsicsJson(cameras.visual)},
                       {"thermal_camera", intrinsicsJson(cameras.thermal)}};
  return doc;
}

}  // namespace usard::hal::sim
