#include "usard/hal/sim/sim_world.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace usard::hal::sim {
namespace {

Wall wall(double x0, double y0, double x1, double y1, Material m = Material::kPlaster) {
  Wall w;
  w.from = {x0, y0};
  w.to = {x1, y1};
  w.material = m;
  return w;
}

Furniture box(const char* kind, double x0, double y0, double x1, double y1, double h, Material m) {
  Furniture f;
  f.kind = kind;
  f.min = {x0, y0};
  f.max = {x1, y1};
  f.height_m = h;
  f.material = m;
  return f;
}

/// A smooth floor slope field [rad] with the given amplitude, the same for every run.
Eigen::Vector2d floorSlope(double x, double y, double amplitude) {
  return amplitude * Eigen::Vector2d(0.6 * std::sin(1.9 * x + 0.4) + 0.4 * std::sin(3.7 * y + 1.3),
                                     0.6 * std::sin(2.3 * y + 2.1) + 0.4 * std::sin(4.1 * x + 0.2));
}

}  // namespace

std::vector<std::string> knownScenarios() {
  return {"builtin:circle-room"};
}

SimSensors simSensorsFrom(const RobotDescription& robot) noexcept {
  const auto mount = [](const worldmodel::SensorMount& m, const worldmodel::CameraModel* model) {
    SensorMount s;
    s.position = {m.x_m, m.y_m, m.z_m};
    s.yaw_rad = m.yaw_rad;
    s.pitch_rad = m.pitch_rad;
    s.roll_rad = m.roll_rad;
    // The pinhole's horizontal field of view (what an ideal model was made from).
    if (model != nullptr) s.hfov_rad = 2.0 * std::atan(0.5 * model->width / model->fx);
    return s;
  };
  return {mount(robot.laser, nullptr), mount(robot.visual_camera.mount, &robot.visual_camera.model),
          mount(robot.thermal_camera.mount, &robot.thermal_camera.model)};
}

SimWorld SimWorld::circleRoom(const RobotDescription& robot) {
  Scenario sc;
  sc.name = "builtin:circle-room";
  sc.walls = {wall(0, 0, 10, 0), wall(10, 0, 10, 8), wall(10, 8, 0, 8), wall(0, 8, 0, 0)};
  sc.furniture = {box("desk", 1.2, 1.0, 2.6, 1.8, 0.75, Material::kWood),
                  box("cabinet", 7.8, 6.2, 9.4, 7.6, 1.9, Material::kMetal),
                  box("pillar", 8.5, 1.0, 8.9, 1.4, 2.5, Material::kConcrete)};
  SimWorld w;
  w.name_ = sc.name;
  w.scene_ = std::make_shared<const Scene>(std::move(*Scene::build(sc)));  // no image files: cannot fail
  w.robot_ = sc.robot;
  w.description_ = robot;
  w.sensors_ = simSensorsFrom(robot);
  w.circle_centre_ = Eigen::Vector2d(5.0, 4.0);
  w.circle_radius_m_ = 2.0;
  w.speed_m_s_ = 0.4;
  return w;
}

Expected<SimWorld> SimWorld::fromScenarioName(const std::string& name, const RobotDescription& robot) {
  if (name == "builtin:circle-room") return circleRoom(robot);
  std::string known;
  for (const auto& n : knownScenarios()) known += (known.empty() ? "" : ", ") + n;
  return fail(Error::config("unknown scenario '" + name + "' (known: " + known + ")"));
}

Expected<SimWorld> SimWorld::fromScenario(const Scenario& scenario, Duration horizon, const RobotDescription& robot) {
  auto scene = Scene::build(scenario);
  if (!scene) return fail(scene.error());
  SimWorld w;
  w.name_ = scenario.name;
  w.seed_ = scenario.seed;
  w.scene_ = std::make_shared<const Scene>(std::move(*scene));
  w.robot_ = scenario.robot;
  w.description_ = robot;
  w.sensors_ = simSensorsFrom(robot);
  w.noise_ = scenario.noise;
  const WaypointPath path(scenario.robot.waypoints, scenario.robot.closed);
  w.motion_ =
      simulatePathFollowing(path, scenario.robot.start, scenario.robot.limits, std::chrono::milliseconds(10), horizon);
  return w;
}

RobotMotion SimWorld::robotAt(TimePoint t) const noexcept {
  RobotMotion m;
  if (!motion_.empty()) {
    const MotionSample s = interpolateMotion(motion_, t);
    m = {s.pose, s.speed_m_s, s.yaw_rate_rad_s, 0, 0};
  } else {
    const double omega = speed_m_s_ / circle_radius_m_;
    const double phase = omega * toSeconds(t);
    m.pose.x = circle_centre_.x() + circle_radius_m_ * std::cos(phase);
    m.pose.y = circle_centre_.y() + circle_radius_m_ * std::sin(phase);
    m.pose.yaw = normalizeAngle(phase + std::numbers::pi / 2.0);  // counter-clockwise, tangent to the circle
    m.speed_m_s = speed_m_s_;
    m.yaw_rate_rad_s = omega;
  }
  if (robot_.base.floor_roughness_rad > 0) {
    const Eigen::Vector2d slope = floorSlope(m.pose.x, m.pose.y, robot_.base.floor_roughness_rad);
    const Eigen::Vector2d fwd(std::cos(m.pose.yaw), std::sin(m.pose.yaw)), left(-fwd.y(), fwd.x());
    m.pitch_rad = -slope.dot(fwd);
    m.roll_rad = slope.dot(left);
  }
  return m;
}

Eigen::Isometry3d SimWorld::sensorPose(TimePoint t, const SensorMount& mount) const noexcept {
  const RobotMotion m = robotAt(t);
  Eigen::Isometry3d base = Eigen::Isometry3d::Identity();
  base.translate(Eigen::Vector3d(m.pose.x, m.pose.y, 0));
  base.rotate(Eigen::AngleAxisd(m.pose.yaw, Eigen::Vector3d::UnitZ()) *
              Eigen::AngleAxisd(m.pitch_rad, Eigen::Vector3d::UnitY()) *
              Eigen::AngleAxisd(m.roll_rad, Eigen::Vector3d::UnitX()));
  Eigen::Isometry3d sensor = Eigen::Isometry3d::Identity();
  sensor.translate(mount.position);
  sensor.rotate(Eigen::AngleAxisd(mount.yaw_rad, Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(mount.pitch_rad, Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(mount.roll_rad, Eigen::Vector3d::UnitX()));
  return base * sensor;
}

double SimWorld::castRay(const Eigen::Vector2d& origin, double angle_rad, double max_range) const noexcept {
  return scene_->castLaserRay(origin, sensors_.laser.position.z(), angle_rad, max_range).range;
}

}  // namespace usard::hal::sim
