#include "usard/hal/sim/scenario.hpp"

#include <cmath>
#include <numbers>

namespace usard::hal::sim {

const std::vector<std::string_view>& hazmatClassNames() {
  static const std::vector<std::string_view> names{"explosive",
                                                   "flammable_gas",
                                                   "non_flammable_gas",
                                                   "inhalation_hazard",
                                                   "flammable_liquid",
                                                   "combustible",
                                                   "flammable_solid",
                                                   "spontaneously_combustible",
                                                   "dangerous_when_wet",
                                                   "oxidizer",
                                                   "organic_peroxide",
                                                   "poison",
                                                   "radioactive",
                                                   "corrosive",
                                                   "oxygen",
                                                   "miscellaneous"};
  return names;
}

namespace {

using schema::Range;
using schema::Section;

constexpr Range kCoordinate{-1000, 1000, "m"};

const std::vector<std::string_view> kMaterials{"plaster", "wood",    "tiles",  "metal",
                                               "glass",   "plywood", "carpet", "concrete"};
constexpr Range kAngleDeg{-360, 360, "deg"};
constexpr double kDeg = std::numbers::pi / 180.0;

template <typename Enum>
Enum enumFrom(const std::string& s, const std::vector<std::string_view>& names) {
  for (std::size_t i = 0; i < names.size(); ++i) {
    if (names[i] == s) return static_cast<Enum>(i);
  }
  return static_cast<Enum>(0);
}

Material materialFrom(const std::string& s) {
  return enumFrom<Material>(s, kMaterials);
}

/// `key`: a material name, checked against the list.
void readMaterial(Section& sec, const char* key, Material& out) {
  std::string name(kMaterials[static_cast<std::size_t>(out)]);
  sec.string(key, name, kMaterials);
  out = materialFrom(name);
}

void readColour(Section& sec, const char* key, Colour& out) {
  double rgb[3] = {out.r * 255, out.g * 255, out.b * 255};
  if (sec.numbers(key, rgb, 3, {0, 255, "(8-bit sRGB)"})) {
    // Scenario files give sRGB as a paint chart would; the renderer works in linear light.
    auto linear = [](double v) { return std::pow(v / 255.0, 2.2); };
    out = {linear(rgb[0]), linear(rgb[1]), linear(rgb[2])};
  }
}

double readAngle(Section& sec, const char* key, double default_rad, bool required = false) {
  double deg = default_rad / kDeg;
  sec.number(key, deg, kAngleDeg, required);
  return normalizeAngle(deg * kDeg);
}

std::string resolveFile(const std::string& scenario_file, const std::string& name) {
  if (name.empty() || name.front() == '/') return name;
  const auto slash = scenario_file.rfind('/');
  return slash == std::string::npos ? name : scenario_file.substr(0, slash + 1) + name;
}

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
    readMaterial(w, "material", wall.material);
    const double length = (wall.to - wall.from).norm();
    if (length < 0.01) ctx.report(walls[i], w.path(), "wall is shorter than 1 cm");
    for (std::size_t k = 0; const auto& node : w.sequence("openings")) {
      Section o(ctx, node, fmt::format("{}.openings[{}]", w.path(), k++), w.mark());
      Opening opening;
      opening.height_m = std::min(2.0, wall.height_m);
      o.number("at_m", opening.at_m, {0, 1000, "m"}, true);
      o.number("width_m", opening.width_m, {0.3, 100, "m"});
      o.number("height_m", opening.height_m, {0.5, 20, "m"});
      if (opening.at_m + opening.width_m > length + 1e-9) {
        ctx.report(node, o.path(),
                   fmt::format("the opening ends at {:.2f} m, beyond the wall's length {:.2f} m",
                               opening.at_m + opening.width_m, length));
      }
      if (opening.height_m > wall.height_m) opening.height_m = wall.height_m;
      if (!wall.openings.empty() && opening.at_m < wall.openings.back().at_m + wall.openings.back().width_m) {
        ctx.report(node, o.path(), "openings must be listed in order along the wall and must not overlap");
      }
      o.finish();
      wall.openings.push_back(opening);
    }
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
    readMaterial(f, "material", item.material);
    if (!(item.min.array() < item.max.array()).all()) ctx.report(node, f.path(), "min must be below max in x and y");
    f.finish();
    sc.furniture.push_back(item);
  }
  readMaterial(world, "floor", sc.floor);
  Section ceiling = world.child("ceiling");
  ceiling.number("height_m", sc.ceiling_height_m, {0.5, 20, "m"});
  readMaterial(ceiling, "material", sc.ceiling);
  ceiling.finish();
  world.number("ambient_c", sc.ambient_c, {-30, 50, "°C"});
  Section lighting = world.child("lighting");
  lighting.number("default_level", sc.default_light, {0, 1.5, ""});
  for (std::size_t i = 0; const auto& node : lighting.sequence("areas")) {
    Section a(ctx, node, fmt::format("{}.areas[{}]", lighting.path(), i++), lighting.mark());
    LightingArea area;
    a.point("min", area.min.x(), area.min.y(), kCoordinate, true);
    a.point("max", area.max.x(), area.max.y(), kCoordinate, true);
    a.number("level", area.level, {0, 1.5, ""}, true);
    if (!(area.min.array() < area.max.array()).all()) ctx.report(node, a.path(), "min must be below max in x and y");
    a.finish();
    sc.lighting.push_back(area);
  }
  lighting.finish();
  world.finish();
}

void readFigure(Section& f, Figure& fig, bool victim) {
  static const std::vector<std::string_view> kPostures{"standing", "sitting", "lying"};
  static const std::vector<std::string_view> kBuilds{"slim", "average", "heavy"};
  static const std::vector<std::string_view> kTextures{"plain", "striped", "checked"};
  f.string("id", fig.id);
  f.point("position", fig.position.x(), fig.position.y(), kCoordinate, true);
  fig.heading_rad = readAngle(f, "heading_deg", 0.0);
  std::string posture = "standing", build = "average", texture = "plain";
  f.string("posture", posture, kPostures);
  fig.posture = enumFrom<Posture>(posture, kPostures);
  f.number("height_m", fig.height_m, {0.9, 2.2, "m"});
  f.string("build", build, kBuilds);
  fig.build = enumFrom<Build>(build, kBuilds);
  Section clothing = f.child("clothing");
  readColour(clothing, "upper", fig.upper);
  readColour(clothing, "lower", fig.lower);
  clothing.string("texture", texture, kTextures);
  fig.texture = enumFrom<ClothingTexture>(texture, kTextures);
  clothing.finish();
  readColour(f, "skin", fig.skin);
  readColour(f, "hair", fig.hair);
  if (victim) {
    f.number("skin_c", fig.skin_c, {20, 42, "°C"});
    f.number("clothing_c", fig.clothing_c, {15, 42, "°C"});
  }
  fig.heated = victim;
  f.finish();
}

void readWallSign(Section& s, WallSign& sign, const std::string& scenario_file) {
  s.string("id", sign.id);
  s.point("position", sign.position.x(), sign.position.y(), kCoordinate, true);
  s.number("height_m", sign.height_m, {0.05, 10, "m"});
  sign.facing_rad = readAngle(s, "facing_deg", 0.0, true);
  s.string("image", sign.image_file);
  sign.image_file = resolveFile(scenario_file, sign.image_file);
}

void readObjects(Section& top, Scenario& sc, schema::Context& ctx) {
  for (std::size_t i = 0; const auto& node : top.sequence("victims")) {
    Section f(ctx, node, fmt::format("victims[{}]", i), top.mark());
    Figure fig;
    fig.id = fmt::format("victim{}", i + 1);
    readFigure(f, fig, true);
    sc.victims.push_back(fig);
    ++i;
  }
  for (std::size_t i = 0; const auto& node : top.sequence("heat_sources")) {
    static const std::vector<std::string_view> kKinds{"radiator", "computer", "monitor",
                                                      "lamp",     "heater",   "coffee_machine"};
    Section h(ctx, node, fmt::format("heat_sources[{}]", i), top.mark());
    HeatSource src;
    src.id = fmt::format("heat{}", i + 1);
    h.string("id", src.id);
    std::string kind;
    h.string("kind", kind, kKinds, true);
    src.kind = enumFrom<HeatSourceKind>(kind, kKinds);
    h.point("position", src.position.x(), src.position.y(), kCoordinate, true);
    h.number("elevation_m", src.elevation_m, {0, 5, "m"});
    double size[3] = {src.size_m.x(), src.size_m.y(), src.size_m.z()};
    h.numbers("size_m", size, 3, {0.02, 5, "m"}, true);
    src.size_m = {size[0], size[1], size[2]};
    src.heading_rad = readAngle(h, "heading_deg", 0.0);
    h.number("surface_c", src.surface_c, {-20, 300, "°C"}, true);
    h.finish();
    sc.heat_sources.push_back(src);
    ++i;
  }
  for (std::size_t i = 0; const auto& node : top.sequence("hazmat_signs")) {
    Section h(ctx, node, fmt::format("hazmat_signs[{}]", i), top.mark());
    HazmatSign sign;
    sign.sign.id = fmt::format("hazmat{}", i + 1);
    std::string cls;
    h.string("class", cls, hazmatClassNames(), true);
    sign.hazmat = enumFrom<HazmatClass>(cls, hazmatClassNames());
    readWallSign(h, sign.sign, sc.source_file);
    h.number("size_m", sign.sign.size_m, {0.05, 2, "m"});
    h.finish();
    sc.hazmat_signs.push_back(sign);
    ++i;
  }
  Section decoys = top.child("visual_decoys");
  for (std::size_t i = 0; const auto& node : decoys.sequence("posters")) {
    Section p(ctx, node, fmt::format("visual_decoys.posters[{}]", i), top.mark());
    WallSign poster;
    poster.id = fmt::format("poster{}", i + 1);
    poster.size_m = 0.6;
    poster.aspect = 1.4;
    readWallSign(p, poster, sc.source_file);
    p.number("width_m", poster.size_m, {0.1, 5, "m"});
    p.number("aspect", poster.aspect, {0.2, 5, "height/width"});
    p.finish();
    sc.posters.push_back(poster);
    ++i;
  }
  for (std::size_t i = 0; const auto& node : decoys.sequence("mannequins")) {
    Section f(ctx, node, fmt::format("visual_decoys.mannequins[{}]", i), top.mark());
    Figure fig;
    fig.id = fmt::format("mannequin{}", i + 1);
    fig.skin = {0.75, 0.72, 0.68};
    fig.hair = fig.skin;
    readFigure(f, fig, false);
    sc.mannequins.push_back(fig);
    ++i;
  }
  decoys.finish();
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

  Section base = robot.child("base");
  RobotBase& b = sc.robot.base;
  b.given = base.present();
  base.number("wheel_radius_m", b.wheel_radius_m, {0.01, 1, "m"});
  base.number("track_width_m", b.track_width_m, {0.05, 3, "m"});
  base.integer("ticks_per_revolution", b.ticks_per_revolution, {1, 1e7, "ticks"});
  base.number("slip", b.slip, {0, 0.5, ""});
  double roughness_deg = b.floor_roughness_rad / kDeg;
  base.number("floor_roughness_deg", roughness_deg, {0, 15, "deg"});
  b.floor_roughness_rad = roughness_deg * kDeg;
  base.finish();

  // The sensors belong to the robot, not to the building: one robot
  // description serves the simulator and the real robot.
  const Section mounts = robot.child("sensors");
  if (mounts.present()) {
    ctx.report(mounts.mark(), "robot.sensors",
               "sensor mounts and camera models are in the robot description now (the config's "
               "robot_description, e.g. config/robot-description.yaml), not in the scenario");
  }
  robot.finish();
}

void readSensors(Section& sensors, Scenario& sc, schema::Context& ctx) {
  static const std::vector<std::string_view> kModes{"off", "stuck", "garbage", "slow", "delayed", "intermittent"};
  for (const char* device : {"laser", "visual_camera", "thermal_camera", "imu", "wheel_encoders"}) {
    Section dev = sensors.child(device);
    Section noise = dev.child("noise");
    auto optional = [&](const char* key, std::optional<double>& out, schema::Range range) {
      const bool given = noise.has(key);
      double v = out.value_or(0.0);
      noise.number(key, v, range);  // also marks the key as known when absent
      if (given) out = v;
    };
    const std::string_view name(device);
    if (name == "laser") optional("range_m", sc.noise.laser_range_m, {0, 1, "m"});
    if (name == "imu") {
      optional("gyro_rad_s", sc.noise.imu_gyro_rad_s, {0, 1, "rad/s"});
      optional("accel_m_s2", sc.noise.imu_accel_m_s2, {0, 10, "m/s^2"});
      optional("attitude_rad", sc.noise.imu_attitude_rad, {0, 1, "rad"});
      optional("magnetic_ut", sc.noise.imu_magnetic_ut, {0, 50, "uT"});
    }
    if (name == "thermal_camera") optional("celsius", sc.noise.thermal_celsius, {0, 5, "°C"});
    if (name == "visual_camera") noise.number("read", sc.noise.visual_read_noise, {0, 0.2, "(linear light)"});
    noise.finish();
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

/// Whether the leg ab crosses the wall inside one of its openings, 10 cm
/// clear of the frame on both sides.
bool passesThroughOpening(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Wall& wall) {
  const Eigen::Vector2d e = wall.to - wall.from, d = b - a;
  const double denom = d.x() * e.y() - d.y() * e.x();
  if (std::fabs(denom) < 1e-12) return false;
  const Eigen::Vector2d w = wall.from - a;
  const double along = (w.x() * d.y() - w.y() * d.x()) / denom * e.norm();  // metres from `from`
  for (const auto& o : wall.openings) {
    if (along >= o.at_m + 0.1 && along <= o.at_m + o.width_m - 0.1) return true;
  }
  return false;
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
      const Wall& wall = sc.walls[w];
      if (segmentsCross(a, b, wall.from, wall.to) && !passesThroughOpening(a, b, wall)) {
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
      readObjects(top, sc, ctx);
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
