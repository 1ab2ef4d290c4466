#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <tl/expected.hpp>

#include "usard/core/fault_schedule.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/pure_pursuit.hpp"
#include "usard/core/yaml_schema.hpp"

namespace usard::hal::sim {

enum class Material { kPlaster, kWood, kTiles, kMetal, kGlass, kPlywood, kCarpet, kConcrete };

/// A linear RGB colour, each channel in [0, 1].
struct Colour {
  double r{0.5};
  double g{0.5};
  double b{0.5};
};

/// A gap in a wall: a door frame (a lintel above it) or an opening.
struct Opening {
  double at_m{0};        ///< distance of the gap's start from the wall's `from` end
  double width_m{0.9};   ///< along the wall
  double height_m{2.0};  ///< the lintel's underside; the wall's height for none
};

struct Wall {
  Eigen::Vector2d from{0, 0};
  Eigen::Vector2d to{0, 0};
  double height_m{2.5};
  Material material{Material::kPlaster};
  std::vector<Opening> openings;  ///< sorted by at_m, not overlapping
};

/// Furniture as an axis-aligned box on the floor.
struct Furniture {
  std::string kind;  ///< desk, cabinet, shelf, ...
  Eigen::Vector2d min{0, 0};
  Eigen::Vector2d max{0, 0};
  double height_m{0.75};
  Material material{Material::kWood};
};

/// Light from the ceiling in a rectangle of the floor plan, in [0, 1.5]
/// (1 is a well-lit office, 0.1 a dark corridor).
struct LightingArea {
  Eigen::Vector2d min{0, 0};
  Eigen::Vector2d max{0, 0};
  double level{1.0};
};

enum class Posture { kStanding, kSitting, kLying };
enum class Build { kSlim, kAverage, kHeavy };
enum class ClothingTexture { kPlain, kStriped, kChecked };

/// A person, or (when `heated` is false) a mannequin.
struct Figure {
  std::string id;
  Eigen::Vector2d position{0, 0};  ///< the pelvis, on the floor
  double heading_rad{0};           ///< where the person faces (lying: head direction)
  Posture posture{Posture::kStanding};
  double height_m{1.75};
  Build build{Build::kAverage};
  Colour upper{0.2, 0.3, 0.6};
  Colour lower{0.15, 0.15, 0.2};
  Colour skin{0.8, 0.6, 0.5};
  Colour hair{0.12, 0.08, 0.05};
  ClothingTexture texture{ClothingTexture::kPlain};
  double skin_c{34.0};
  double clothing_c{30.0};
  bool heated{true};  ///< false: a mannequin at room temperature
};

enum class HeatSourceKind { kRadiator, kComputer, kMonitor, kLamp, kHeater, kCoffeeMachine };

/// Something warm that is not a person: a box with a surface temperature.
struct HeatSource {
  std::string id;
  HeatSourceKind kind{HeatSourceKind::kRadiator};
  Eigen::Vector2d position{0, 0};         ///< the centre of its footprint
  double elevation_m{0};                  ///< its underside above the floor
  Eigen::Vector3d size_m{0.8, 0.1, 0.6};  ///< width, depth, height
  double heading_rad{0};                  ///< the direction its front (width side) faces
  double surface_c{55};
};

/// The DOT/UN hazmat placard classes the simulator draws.
enum class HazmatClass {
  kExplosive,
  kFlammableGas,
  kNonFlammableGas,
  kInhalationHazard,
  kFlammableLiquid,
  kCombustible,
  kFlammableSolid,
  kSpontaneouslyCombustible,
  kDangerousWhenWet,
  kOxidizer,
  kOrganicPeroxide,
  kPoison,
  kRadioactive,
  kCorrosive,
  kOxygen,
  kMiscellaneous,
};

/// The scenario-file names of the hazmat classes, in enum order.
const std::vector<std::string_view>& hazmatClassNames();

/// A placard (or a poster, for visual decoys) hanging on a wall.
struct WallSign {
  std::string id;
  Eigen::Vector2d position{0, 0};  ///< on the wall's face
  double height_m{1.5};            ///< of the sign's centre above the floor
  double size_m{0.3};              ///< placards: the side of the square; posters: the width
  double aspect{1.0};              ///< height / width (posters)
  double facing_rad{0};            ///< the direction the sign faces, into the room
  std::string image_file;          ///< drawn procedurally when empty
};

struct HazmatSign {
  WallSign sign;
  HazmatClass hazmat{HazmatClass::kFlammableLiquid};
};

/// Where a sensor sits on the robot, in the base frame (x forward, z up).
/// A sensor's mount as the simulator uses it (from the robot description,
/// hal/robot_description.hpp).
struct SensorMount {
  Eigen::Vector3d position{0, 0, 0};
  double yaw_rad{0};
  double pitch_rad{0};  ///< positive looks down
  double roll_rad{0};
  double hfov_rad{1.0};  ///< cameras: horizontal field of view of the pinhole part
};

struct RobotBase {
  double wheel_radius_m{0.1};
  double track_width_m{0.5};
  int ticks_per_revolution{4096};
  double slip{0.01};                ///< relative std of each wheel's travel
  double floor_roughness_rad{0.0};  ///< amplitude of pitch and roll from the floor
  bool given{false};                ///< the scenario sets these; otherwise the wheel encoders' config applies
};

struct RobotPlan {
  std::vector<Eigen::Vector2d> waypoints;
  bool closed{true};
  PathFollowingParameters limits;
  Pose2D start;  ///< defaults to the first waypoint, facing the second
  RobotBase base;
  // The sensors' mounts and models are not the building's: they are in the
  // robot description (hal/robot_description.hpp), which SimWorld takes.
};

/// Noise levels a scenario sets for its simulated sensors; unset ones keep
/// the device config's values.
struct SensorNoise {
  std::optional<double> laser_range_m;
  std::optional<double> imu_gyro_rad_s;
  std::optional<double> imu_accel_m_s2;
  std::optional<double> imu_attitude_rad;
  std::optional<double> imu_magnetic_ut;
  std::optional<double> thermal_celsius;
  double visual_read_noise{0.006};  ///< linear light at gain 1
};

/// A simulated world as a scenario file describes it.
struct Scenario {
  std::string name;
  std::string source_file;
  std::uint64_t seed{0};
  std::vector<Wall> walls;
  std::vector<Furniture> furniture;
  Material floor{Material::kTiles};
  Material ceiling{Material::kPlaster};
  double ceiling_height_m{0};  ///< 0: the highest wall
  double ambient_c{20.0};
  double default_light{0.9};
  std::vector<LightingArea> lighting;
  std::vector<Figure> victims;
  std::vector<Figure> mannequins;  ///< visual decoys: people without heat
  std::vector<WallSign> posters;   ///< visual decoys: pictures of people
  std::vector<HeatSource> heat_sources;
  std::vector<HazmatSign> hazmat_signs;
  RobotPlan robot;
  SensorNoise noise;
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
