#pragma once

// Reads a calibrated camera from the two files calibration tools write:
// ROS camera_info YAML (camera_calibration, camera_info_manager) and OpenCV
// FileStorage YAML (OpenCV's calibration sample, cv::FileStorage <<). Only
// the plumb-bob distortion model (k1, k2, p1, p2[, k3]) is taken; other
// models are refused by name.

#include <string>
#include <string_view>
#include <vector>

#include <tl/expected.hpp>

#include "usard/core/worldmodel/camera_model.hpp"
#include "usard/core/yaml_schema.hpp"

namespace usard::worldmodel {

using CalibrationResult = tl::expected<CameraModel, std::vector<schema::Issue>>;

/// `text` is the file's contents; `file` names it in the issues.
CalibrationResult parseCameraCalibration(std::string_view text, const std::string& file);

/// The file at `path` (missing or unreadable: an issue naming it).
CalibrationResult loadCameraCalibration(const std::string& path);

}  // namespace usard::worldmodel
