#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <tl/expected.hpp>

#include "usard/core/fault_schedule.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/pure_pursuit.hpp"
#include "usard/core/yaml_schema.hpp"

namespace usard::hal::sim {

enum class Material { kPlaster, kWood, kTiles, kMetal, kGlass };

struct Wall {
  Eigen::Vector2d from{0, 0};
  Eigen::Vector2d to{0, 0};
  double height_m{2.5};
  Material material{Material::kPlaster};
};

/// Furniture as an axis-aligned box on the floor.
struct Furniture {
  std::string kind;  ///< desk, cabinet, shelf, ...
  Eigen::Vector2d min{0, 0};
  Eigen::Vector2d max{0, 0};
  double height_m{0.75};
  Material material{Material::kWood};
};

struct RobotPlan {
  std::vector<Eigen::Vector2d> waypoints;
  bool closed{true};
  PathFollowingParameters limits;
  Pose2D start;  ///< defaults to the first waypoint, facing the second
};

/// A simulated world as a scenario file describes it.
struct Scenario {
  std::string name;
  std::string source_file;
  std::uint64_t seed{0};
  std::vector<Wall> walls;
  std::vector<Furniture> furniture;
  RobotPlan robot;
  /// Injected faults per sensor class: laser, visual_camera, thermal_camera,
  /// imu, wheel_encoders.
  std::map<std::string, std::vector<FaultSpec>> faults;
};

/// The only scenario file version this build reads.
inline constexpr int kScenarioVersion = 1;

using ScenarioResult = tl::expected<Scenario, std::vector<schema::Issue>>;

/// Reads and validates a scenario: types, ranges and unknown keys as for the
/// config, plus geometry (no zero-length wall, no box inside out, a path
/// that does not run through walls or furniture).
ScenarioResult loadScenarioText(const std::string& text, const std::string& file);
ScenarioResult loadScenarioFile(const std::string& path);

}  // namespace usard::hal::sim
