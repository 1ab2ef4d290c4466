#pragma once

// The robot description: where each sensor is mounted and what model it
// has. One file serves the real robot and the simulator alike: the daemon
// takes the laser's offset for SLAM and the cameras' models and mounts for
// the world model from it, and the simulator renders what these cameras,
// so mounted, would see.
//
// Frames: the robot frame has x forward, y left, z up, its origin on the
// floor below the centre between the wheels. A mount's yaw turns the
// sensor left, its pitch down (positive looks at the floor), its roll about
// its own forward axis (worldmodel::SensorMount::rotation).

#include <string>
#include <string_view>
#include <vector>

#include <tl/expected.hpp>

#include "usard/core/worldmodel/camera_model.hpp"
#include "usard/core/worldmodel/measurement.hpp"
#include "usard/core/yaml_schema.hpp"

namespace usard::hal {

/// A camera: its mount, and its model, either calibrated (a ROS
/// camera_info or OpenCV FileStorage file) or ideal (a horizontal field of
/// view at the image size, centred, square pixels, no distortion).
struct CameraDescription {
  worldmodel::SensorMount mount;
  worldmodel::CameraModel model;
  /// The calibration file the model came from, as resolved; empty for an
  /// ideal model.
  std::string calibration_file;
  double hfov_rad{1.0};  ///< the ideal model's field of view (0 for a calibrated one)
};

struct RobotDescription {
  std::string source_file;  ///< empty for the built-in description
  /// The laser's scan plane is horizontal at mount.z_m; its yaw turns the
  /// scan (pitch and roll are not modelled and must be 0).
  worldmodel::SensorMount laser;
  CameraDescription visual_camera;
  CameraDescription thermal_camera;

  /// The description the daemon and the simulator use when a simulated
  /// mission names none: config/robot-description.yaml as shipped.
  static RobotDescription builtIn();
};

using RobotDescriptionResult = tl::expected<RobotDescription, std::vector<schema::Issue>>;

/// `text` is the file's contents; `file` names it in the issues and is the
/// folder a relative calibration path is taken from. Every problem is
/// reported with its key and line, all of them, not only the first.
RobotDescriptionResult parseRobotDescription(std::string_view text, const std::string& file);

/// The file at `path` (missing or unreadable: an issue naming it).
RobotDescriptionResult loadRobotDescription(const std::string& path);

/// The only robot description version this build reads.
inline constexpr int kRobotDescriptionVersion = 1;

}  // namespace usard::hal
