#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "usard/core/error.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/pure_pursuit.hpp"
#include "usard/core/time.hpp"
#include "usard/hal/robot_description.hpp"
#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/scene.hpp"

namespace usard::hal::sim {

/// The robot's ground-truth motion at one instant.
struct RobotMotion {
  Pose2D pose;          ///< base frame in the world
  double speed_m_s{0};  ///< forward
  double yaw_rate_rad_s{0};
  double roll_rad{0};   ///< from the floor's roughness
  double pitch_rad{0};  ///< positive: nose down
};

/// The robot description's mounts as the simulator uses them.
struct SimSensors {
  SensorMount laser;
  SensorMount visual_camera;
  SensorMount thermal_camera;
};
SimSensors simSensorsFrom(const RobotDescription& robot) noexcept;

/// The ground truth every simulated device samples: the scene and the
/// robot's path, as pure functions of time. Read-only once built, so all
/// device threads share one instance without locks.
class SimWorld {
 public:
  /// The built-in scenario: a 10 m x 8 m room with three pieces of furniture,
  /// the robot driving a 2 m circle at 0.4 m/s.
  static SimWorld circleRoom(const RobotDescription& robot = RobotDescription::builtIn());

  /// Builds a world by scenario name; the names it knows are listed in the error.
  static Expected<SimWorld> fromScenarioName(const std::string& name,
                                             const RobotDescription& robot = RobotDescription::builtIn());

  /// Builds the world a scenario file describes. The robot's path is driven
  /// once, here, by the pure-pursuit controller, for `horizon` of simulated
  /// time (it stands still after that), so every device thread reads the same
  /// ground truth. Fails when an image the scenario names cannot be read.
  /// `robot` says where its sensors are and what its cameras are.
  static Expected<SimWorld> fromScenario(const Scenario& scenario, Duration horizon,
                                         const RobotDescription& robot = RobotDescription::builtIn());

  RobotMotion robotAt(TimePoint t) const noexcept;

  /// A sensor's frame (x forward, y left, z up) in the world at time t.
  Eigen::Isometry3d sensorPose(TimePoint t, const SensorMount& mount) const noexcept;

  /// Distance from `origin` along `angle_rad` (world frame) at the laser's
  /// height to the nearest opaque surface, or +inf beyond `max_range`.
  double castRay(const Eigen::Vector2d& origin, double angle_rad, double max_range) const noexcept;

  const Scene& scene() const noexcept { return *scene_; }
  const RobotPlan& robot() const noexcept { return robot_; }
  const RobotDescription& description() const noexcept { return description_; }
  const SimSensors& sensors() const noexcept { return sensors_; }
  const SensorNoise& noise() const noexcept { return noise_; }
  const std::string& name() const noexcept { return name_; }
  std::uint64_t scenarioSeed() const noexcept { return seed_; }
  /// The true trajectory the path follower drove (empty for the analytic circle).
  const std::vector<MotionSample>& motion() const noexcept { return motion_; }

 private:
  std::string name_;
  std::uint64_t seed_{0};
  std::shared_ptr<const Scene> scene_;
  RobotPlan robot_;
  RobotDescription description_;
  SimSensors sensors_;
  SensorNoise noise_;
  std::vector<MotionSample> motion_;  ///< empty: the analytic circle below
  Eigen::Vector2d circle_centre_{0, 0};
  double circle_radius_m_{1.0};
  double speed_m_s_{0.4};
};

/// The scenario names fromScenarioName() accepts.
std::vector<std::string> knownScenarios();

}  // namespace usard::hal::sim
