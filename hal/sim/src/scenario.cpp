#include "usard/hal/sim/scenario.hpp"

#include <cmath>
#include <numbers>

namespace usard::hal::sim {
namespace {

using schema::Range;
using schema::Section;

constexpr Range kCoordinate{-1000, 1000, "m"};

Material materialFrom(const std::string& s) {
  if (s == "wood") return Material::kWood;
  if (s == "tiles") return Material::kTiles;
  if (s == "metal") return Material::kMetal;
  if (s == "glass") return Material::kGlass;
  return Material::kPlaster;
}

const std::vector<std::string_view> kMaterials{"plaster", "wood", "tiles", "metal", "glass"};

/// Whether segments ab and cd cross or touch.
bool segmentsCross(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c,
                   const Eigen::Vector2d& d) {
  auto orient = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    const double v = (q.x() - p.x()) * (r.y() - p.y()) - (q.y() - p.y()) * (r.x() - p.x());
    return (v > 1e-12) - (v < -1e-12);
  };
  auto onSegment = [](const Eigen::Vector2d& p, const Eigen::Vector2d& q, const Eigen::Vector2d& r) {
    return std::min(p.x(), q.x()) - 1e-12 <= r.x() && r.x() <= std::max(p.x(), q.x()) + 1e-12 &&
           std::min(p.y(), q.y()) - 1e-12 <= r.y() && r.y() <= std::max(p.y(), q.y()) + 1e-12;
  };
  const int o1 = orient(a, b, c), o2 = orient(a, b, d), o3 = orient(c, d, a), o4 = orient(c, d, b);
  if (o1 != o2 && o3 != o4) return true;
  return (o1 == 0 && onSegment(a, b, c)) || (o2 == 0 && onSegment(a, b, d)) || (o3 == 0 && onSegment(c, d, a)) ||
         (o4 == 0 && onSegment(c, d, b));
}

void readWorld(Section& world, Scenario& sc, schema::Context& ctx) {
  const auto walls = world.sequence("walls", true);
  if (walls.empty() && world.has("walls")) ctx.report(world.mark(), world.path() + ".walls", "needs at least one wall");
  for (std::size_t i = 0; i < walls.size(); ++i) {
    Section w(ctx, walls[i], fmt::format("{}.walls[{}]", world.path(), i), world.mark());
    Wall wall;
    w.point("from", wall.from.x(), wall.from.y(), kCoordinate, true);
    w.point("to", wall.to.x(), wall.to.y(), kCoordinate, true);
    w.number("height_m", wall.height_m, {0.1, 20, "m"});
    std::string material = "plaster";
    w.string("material", material, kMaterials);
    wall.material = materialFrom(material);
    if ((wall.to - wall.from).norm() < 0.01) ctx.report(walls[i], w.path(), "wall is shorter than 1 cm");
    w.finish();
    sc.walls.push_back(wall);
  }
  for (std::size_t i = 0; const auto& node : world.sequence("furniture")) {
    Section f(ctx, node, fmt::format("{}.furniture[{}]", world.path(), i++), world.mark());
    Furniture item;
    f.string("kind", item.kind, {}, true);
    f.point("min", item.min.x(), item.min.y(), kCoordinate, true);
    f.point("max", item.max.x(), item.max.y(), kCoordinate, true);
    f.number("height_m", item.height_m, {0.05, 5, "m"});
    std::string material = "wood";
    f.string("material", material, kMaterials);
    item.material = materialFrom(material);
    if (!(item.min.array() < item.max.array()).all()) ctx.report(node, f.path(), "min must be below max in x and y");
    f.finish();
    sc.furniture.push_back(item);
  }
  world.finish();
}

void readRobot(Section& robot, Scenario& sc, schema::Context& ctx) {
  Section path = robot.child("path", true);
  path.boolean("closed", sc.robot.closed);
  path.integer("laps", sc.robot.limits.laps, {1, 1000, "laps"});
  const auto points = path.sequence("waypoints", true);
  for (std::size_t i = 0; i < points.size(); ++i) {
    Eigen::Vector2d p;
    if (Section::readPoint(ctx, points[i], fmt::format("{}.waypoints[{}]", path.path(), i), p.x(), p.y(),
                           kCoordinate)) {
      sc.robot.waypoints.push_back(p);
    }
  }
  if (points.size() == 1 || (points.empty() && path.has("waypoints"))) {
    ctx.report(path.mark(), path.path() + ".waypoints", "needs at least two waypoints");
  }
  path.finish();

  Section limits = robot.child("limits");
  limits.number("max_speed_m_s", sc.robot.limits.max_speed_m_s, {0.01, 5, "m/s"});
  limits.number("max_yaw_rate_rad_s", sc.robot.limits.max_yaw_rate_rad_s, {0.01, 10, "rad/s"});
  limits.number("max_acceleration_m_s2", sc.robot.limits.max_acceleration_m_s2, {0.01, 10, "m/s^2"});
  limits.number("lookahead_m", sc.robot.limits.lookahead_m, {0.05, 5, "m"});
  limits.finish();

  if (sc.robot.waypoints.size() >= 2) {
    const Eigen::Vector2d d = sc.robot.waypoints[1] - sc.robot.waypoints[0];
    sc.robot.start = {sc.robot.waypoints[0].x(), sc.robot.waypoints[0].y(), std::atan2(d.y(), d.x())};
  }
  Section start = robot.child("start");
  start.number("x", sc.robot.start.x, kCoordinate, start.present());
  start.number("y", sc.robot.start.y, kCoordinate, start.present());
  double yaw_deg = sc.robot.start.yaw * 180.0 / std::numbers::pi;
  start.number("yaw_deg", yaw_deg, {-360, 360, "deg"});
  sc.robot.start.yaw = normalizeAngle(yaw_deg * std::numbers::pi / 180.0);
  start.finish();
  robot.finish();
}

void readSensors(Section& sensors, Scenario& sc, schema::Context& ctx) {
  static const std::vector<std::string_view> kModes{"off", "stuck", "garbage", "slow", "delayed", "intermittent"};
  for (const char* device : {"laser", "visual_camera", "thermal_camera", "imu", "wheel_encoders"}) {
    Section dev = sensors.child(device);
    std::size_t i = 0;
    for (const auto& node : dev.sequence("faults")) {
      Section f(ctx, node, fmt::format("{}.faults[{}]", dev.path(), i++), dev.mark());
      FaultSpec spec;
      std::string mode;
      f.string("mode", mode, kModes, true);
      spec.mode = faultModeFromString(mode).value_or(FaultMode::kOff);
      if (f.has("at_s")) {
        double at = 0;
        f.number("at_s", at, {0, 30 * 24 * 3600.0, "s"});
        spec.at_s = at;
      }
      f.number("per_hour", spec.per_hour, {0, 3600, "per hour"});
      f.number("duration_s", spec.duration_s, {0.001, 24 * 3600.0, "s"}, true);
      f.number("delay_s", spec.delay_s, {0, 60, "s"});
      f.integer("slow_factor", spec.slow_factor, {2, 1000, ""});
      f.number("drop_probability", spec.drop_probability, {0, 1, ""});
      if (f.has("at_s") == (spec.per_hour > 0)) {
        ctx.report(node, f.path(), "give either at_s (a fixed time) or per_hour (at random), not both or neither");
      }
      f.finish();
      sc.faults[device].push_back(spec);
    }
    dev.finish();
  }
  sensors.finish();
}

/// The robot's path must not run through a wall or a piece of furniture.
void checkPathClearance(const Scenario& sc, const YAML::Node& root, schema::Context& ctx) {
  const auto& wp = sc.robot.waypoints;
  const std::size_t legs = sc.robot.closed ? wp.size() : wp.size() - 1;
  for (std::size_t i = 0; wp.size() >= 2 && i < legs; ++i) {
    const Eigen::Vector2d& a = wp[i];
    const Eigen::Vector2d& b = wp[(i + 1) % wp.size()];
    const std::string leg = fmt::format("robot.path.waypoints[{}..{}]", i, (i + 1) % wp.size());
    for (std::size_t w = 0; w < sc.walls.size(); ++w) {
      if (segmentsCross(a, b, sc.walls[w].from, sc.walls[w].to)) {
        ctx.report(root["robot"], leg, fmt::format("the path runs through world.walls[{}]", w));
      }
    }
    for (std::size_t f = 0; f < sc.furniture.size(); ++f) {
      const auto& box = sc.furniture[f];
      const Eigen::Vector2d c[4] = {box.min, {box.max.x(), box.min.y()}, box.max, {box.min.x(), box.max.y()}};
      bool hit = (a.array() >= box.min.array()).all() && (a.array() <= box.max.array()).all();
      for (int e = 0; e < 4 && !hit; ++e) hit = segmentsCross(a, b, c[e], c[(e + 1) % 4]);
      if (hit)
        ctx.report(root["robot"], leg, fmt::format("the path runs through world.furniture[{}] ({})", f, box.kind));
    }
  }
}

}  // namespace

ScenarioResult loadScenarioText(const std::string& text, const std::string& file) {
  Scenario sc;
  sc.source_file = file;
  auto issues = schema::parseDocument(text, file, [&](const YAML::Node& root, schema::Context& ctx) {
    if (!root.IsMap()) {
      ctx.report(YAML::Mark(), "", root.IsDefined() && !root.IsNull() ? "expected a mapping" : "the file is empty");
    } else {
      Section top(ctx, root, "", root.Mark());
      int version = 0;
      top.integer("version", version, {1, 1000, ""}, true);
      if (version != 0 && version != kScenarioVersion) {
        ctx.report(
            root["version"], "version",
            fmt::format("unsupported scenario version {}; this build reads version {}", version, kScenarioVersion));
      }
      top.string("name", sc.name, {}, true);
      top.integer("seed", sc.seed, {0, 9.007199254740992e15, ""});
      Section world = top.child("world", true);
      readWorld(world, sc, ctx);
      Section robot = top.child("robot", true);
      readRobot(robot, sc, ctx);
      Section sensors = top.child("sensors");
      readSensors(sensors, sc, ctx);
      top.finish();
      if (ctx.issues.empty()) checkPathClearance(sc, root, ctx);
    }
  });
  if (!issues.empty()) return tl::unexpected(std::move(issues));
  return sc;
}

ScenarioResult loadScenarioFile(const std::string& path) {
  std::string text;
  std::vector<schema::Issue> issues;
  if (!schema::readTextFile(path, "scenario file", text, issues)) return tl::unexpected(std::move(issues));
  return loadScenarioText(text, path);
}

}  // namespace usard::hal::sim
