#include "usard/hal/sim/sim_world.hpp"

#include "usard/hal/sim/scenario.hpp"

#include <cmath>
#include <limits>
#include <numbers>

namespace usard::hal::sim {
namespace {
void addBox(std::vector<WallSegment>& out, double x0, double y0, double x1, double y1) {
  const Eigen::Vector2d p00(x0, y0), p10(x1, y0), p11(x1, y1), p01(x0, y1);
  out.push_back({p00, p10});
  out.push_back({p10, p11});
  out.push_back({p11, p01});
  out.push_back({p01, p00});
}
}  // namespace

std::vector<std::string> knownScenarios() {
  return {"builtin:circle-room"};
}

SimWorld SimWorld::circleRoom() {
  SimWorld w;
  w.name_ = "builtin:circle-room";
  addBox(w.segments_, 0.0, 0.0, 10.0, 8.0);  // the room
  addBox(w.segments_, 1.2, 1.0, 2.6, 1.8);   // a desk
  addBox(w.segments_, 7.8, 6.2, 9.4, 7.6);   // a cabinet
  addBox(w.segments_, 8.5, 1.0, 8.9, 1.4);   // a pillar
  w.circle_centre_ = Eigen::Vector2d(5.0, 4.0);
  w.circle_radius_m_ = 2.0;
  w.speed_m_s_ = 0.4;
  return w;
}

Expected<SimWorld> SimWorld::fromScenarioName(const std::string& name) {
  if (name == "builtin:circle-room") return circleRoom();
  std::string known;
  for (const auto& n : knownScenarios()) known += (known.empty() ? "" : ", ") + n;
  return fail(Error::config("unknown scenario '" + name + "' (known: " + known + ")"));
}

SimWorld SimWorld::fromScenario(const Scenario& scenario, Duration horizon) {
  SimWorld w;
  w.name_ = scenario.name;
  for (const auto& wall : scenario.walls) w.segments_.push_back({wall.from, wall.to});
  for (const auto& f : scenario.furniture) addBox(w.segments_, f.min.x(), f.min.y(), f.max.x(), f.max.y());
  const WaypointPath path(scenario.robot.waypoints, scenario.robot.closed);
  w.motion_ =
      simulatePathFollowing(path, scenario.robot.start, scenario.robot.limits, std::chrono::milliseconds(10), horizon);
  return w;
}

RobotMotion SimWorld::robotAt(TimePoint t) const noexcept {
  if (!motion_.empty()) {
    const MotionSample s = interpolateMotion(motion_, t);
    return {s.pose, s.speed_m_s, s.yaw_rate_rad_s};
  }
  const double omega = speed_m_s_ / circle_radius_m_;
  const double phase = omega * toSeconds(t);
  RobotMotion m;
  m.pose.x = circle_centre_.x() + circle_radius_m_ * std::cos(phase);
  m.pose.y = circle_centre_.y() + circle_radius_m_ * std::sin(phase);
  m.pose.yaw = normalizeAngle(phase + std::numbers::pi / 2.0);  // counter-clockwise, tangent to the circle
  m.speed_m_s = speed_m_s_;
  m.yaw_rate_rad_s = omega;
  return m;
}

double SimWorld::castRay(const Eigen::Vector2d& origin, double angle_rad, double max_range) const noexcept {
  const Eigen::Vector2d dir(std::cos(angle_rad), std::sin(angle_rad));
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : segments_) {
    const Eigen::Vector2d e = s.b - s.a;
    const double denom = dir.x() * e.y() - dir.y() * e.x();
    if (std::fabs(denom) < 1e-12) continue;  // parallel
    const Eigen::Vector2d d = s.a - origin;
    const double t = (d.x() * e.y() - d.y() * e.x()) / denom;      // along the ray
    const double u = (d.x() * dir.y() - d.y() * dir.x()) / denom;  // along the segment
    if (t > 0.0 && u >= 0.0 && u <= 1.0 && t < best) best = t;
  }
  return best <= max_range ? best : std::numeric_limits<double>::infinity();
}

}  // namespace usard::hal::sim
