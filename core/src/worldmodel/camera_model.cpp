#include "usard/core/worldmodel/camera_model.hpp"

#include <algorithm>
#include <cmath>

namespace usard::worldmodel {

CameraModel CameraModel::fromHorizontalFov(int width, int height, double hfov_rad) noexcept {
  CameraModel m;
  m.width = width;
  m.height = height;
  m.fx = m.fy = 0.5 * width / std::tan(0.5 * hfov_rad);
  m.cx = 0.5 * width;
  m.cy = 0.5 * height;
  return m;
}

CameraModel CameraModel::scaledTo(int new_width, int new_height) const noexcept {
  CameraModel s = *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  s.width = new_width;
  s.height = new_height;
  s.fx *= sx;
  s.cx *= sx;
  s.fy *= sy;
  s.cy *= sy;
  return s;
}

Eigen::Vector2d CameraModel::distort(const Eigen::Vector2d& n) const noexcept {
  const auto [k1, k2, p1, p2, k3] = distortion;
  const double x = n.x();
  const double y = n.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
  const double yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
  return {fx * xd + cx, fy * yd + cy};
}

Eigen::Vector2d CameraModel::undistort(double u, double v) const noexcept {
  const auto [k1, k2, p1, p2, k3] = distortion;
  const double xd = (u - cx) / fx;
  const double yd = (v - cy) / fy;
  double x = xd;
  double y = yd;
  // Fixed-point iterations, as cv::undistortPoints makes (its default: 5);
  // a few more cost nothing and settle strong distortion.
  for (int i = 0; i < 20; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
    const double dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
    const double dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
    x = (xd - dx) / radial;
    y = (yd - dy) / radial;
  }
  return {x, y};
}

Eigen::Vector3d CameraModel::ray(double u, double v) const noexcept {
  const Eigen::Vector2d n = undistort(u, v);
  // Optical (x right, y down, z forward) to sensor (x forward, y left, z up).
  return Eigen::Vector3d(1.0, -n.x(), -n.y()).normalized();
}

std::optional<Eigen::Vector2d> CameraModel::pixel(const Eigen::Vector3d& p) const noexcept {
  if (p.x() <= 1e-9) return std::nullopt;
  return distort({-p.y() / p.x(), -p.z() / p.x()});
}

double CameraModel::halfHorizontalFov() const noexcept {
  const Eigen::Vector3d left = ray(0.0, cy);
  const Eigen::Vector3d right = ray(width, cy);
  return 0.5 * (std::atan2(left.y(), left.x()) - std::atan2(right.y(), right.x()));
}

double CameraModel::halfVerticalFov() const noexcept {
  const Eigen::Vector3d top = ray(cx, 0.0);
  const Eigen::Vector3d bottom = ray(cx, height);
  return 0.5 * (std::atan2(top.z(), top.x()) - std::atan2(bottom.z(), bottom.x()));
}

}  // namespace usard::worldmodel
