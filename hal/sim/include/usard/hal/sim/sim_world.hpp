#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "usard/core/error.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/pure_pursuit.hpp"
#include "usard/core/time.hpp"

namespace usard::hal::sim {

struct Scenario;

/// A wall or furniture edge, for ray casting.
struct WallSegment {
  Eigen::Vector2d a;
  Eigen::Vector2d b;
};

/// The robot's ground-truth motion at one instant.
struct RobotMotion {
  Pose2D pose;          ///< base frame in the world
  double speed_m_s{0};  ///< forward
  double yaw_rate_rad_s{0};
};

/// The ground truth every simulated device samples: geometry and the robot's
/// path, as pure functions of time. Read-only once built, so all device
/// threads share one instance without locks.
class SimWorld {
 public:
  /// The built-in scenario: a 10 m x 8 m room with two pieces of furniture,
  /// the robot driving a 2 m circle at 0.4 m/s.
  static SimWorld circleRoom();

  /// Builds a world by scenario name; the names it knows are listed in the error.
  static Expected<SimWorld> fromScenarioName(const std::string& name);

  /// Builds the world a scenario file describes. The robot's path is driven
  /// once, here, by the pure-pursuit controller, for `horizon` of simulated
  /// time (it stands still after that), so every device thread reads the same
  /// ground truth.
  static SimWorld fromScenario(const Scenario& scenario, Duration horizon);

  RobotMotion robotAt(TimePoint t) const noexcept;

  /// Distance from `origin` along `angle_rad` (world frame) to the nearest
  /// segment, or +inf beyond `max_range`.
  double castRay(const Eigen::Vector2d& origin, double angle_rad, double max_range) const noexcept;

  const std::vector<WallSegment>& segments() const noexcept { return segments_; }
  const std::string& name() const noexcept { return name_; }

 private:
  std::string name_;
  std::vector<WallSegment> segments_;
  std::vector<MotionSample> motion_;  ///< empty: the analytic circle below
  Eigen::Vector2d circle_centre_{0, 0};
  double circle_radius_m_{1.0};
  double speed_m_s_{0.4};
};

/// The scenario names fromScenarioName() accepts.
std::vector<std::string> knownScenarios();

}  // namespace usard::hal::sim
