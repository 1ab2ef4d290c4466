#pragma once

#include <array>
#include <optional>

#include <Eigen/Core>

namespace usard::worldmodel {

/// A calibrated camera: pinhole intrinsics and OpenCV's plumb-bob
/// distortion (k1, k2, p1, p2, k3), as OpenCV's calibration and ROS
/// camera_info give them. Rays and points are in the sensor frame (x
/// forward, y left, z up), not the optical frame (x right, y down, z
/// forward).
struct CameraModel {
  int width{640};
  int height{480};
  double fx{500}, fy{500}, cx{320}, cy{240};
  std::array<double, 5> distortion{};  ///< k1, k2, p1, p2, k3

  /// An ideal camera with this horizontal field of view, centred, square pixels.
  static CameraModel fromHorizontalFov(int width, int height, double hfov_rad) noexcept;

  /// The same camera at another image size: focal lengths and principal
  /// point scaled, the distortion (in normalised coordinates) unchanged.
  [[nodiscard]] CameraModel scaledTo(int new_width, int new_height) const noexcept;

  /// The unit ray through pixel (u, v), with the distortion taken out
  /// (iteratively, as cv::undistortPoints does).
  [[nodiscard]] Eigen::Vector3d ray(double u, double v) const noexcept;
  /// The pixel a sensor-frame point falls on; nullopt behind the camera.
  [[nodiscard]] std::optional<Eigen::Vector2d> pixel(const Eigen::Vector3d& p_sensor) const noexcept;

  /// Half the field of view through the image centre, horizontally and
  /// vertically (distortion included).
  [[nodiscard]] double halfHorizontalFov() const noexcept;
  [[nodiscard]] double halfVerticalFov() const noexcept;

  /// The ideal normalised coordinates of a pixel (undistorted), and the
  /// distorted pixel of ideal normalised coordinates.
  [[nodiscard]] Eigen::Vector2d undistort(double u, double v) const noexcept;
  [[nodiscard]] Eigen::Vector2d distort(const Eigen::Vector2d& normalised) const noexcept;
};

}  // namespace usard::worldmodel
