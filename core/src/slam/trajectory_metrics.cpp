#include "usard/core/slam/trajectory_metrics.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "usard/core/slam/front_end.hpp"

namespace usard::slam {
namespace {

class Accumulator {
 public:
  void add(double v) noexcept {
    ++n_;
    sum_ += v;
    squares_ += v * v;
    max_ = std::max(max_, v);
  }
  [[nodiscard]] MeanStd result() const noexcept {
    if (n_ == 0) return {};
    const double mean = sum_ / static_cast<double>(n_);
    const double var = std::max(0.0, squares_ / static_cast<double>(n_) - mean * mean);
    return {mean, std::sqrt(var), max_};
  }

 private:
  std::size_t n_{0};
  double sum_{0.0};
  double squares_{0.0};
  double max_{0.0};
};

}  // namespace

RelativePoseError relativePoseError(std::span<const Pose2D> estimate, std::span<const Pose2D> reference,
                                    int k) noexcept {
  RelativePoseError out;
  out.k = k;
  const std::size_t n = std::min(estimate.size(), reference.size());
  if (k <= 0) return out;
  const auto step = static_cast<std::size_t>(k);
  Accumulator translation;
  Accumulator rotation;
  for (std::size_t i = 0; i + step < n; ++i) {
    const Pose2D est = between(estimate[i], estimate[i + step]);
    const Pose2D ref = between(reference[i], reference[i + step]);
    const Pose2D error = between(ref, est);
    translation.add(std::hypot(error.x, error.y));
    rotation.add(std::fabs(error.yaw) * 180.0 / std::numbers::pi);
    ++out.pairs;
  }
  out.translation_m = translation.result();
  out.rotation_deg = rotation.result();
  return out;
}

AbsoluteTrajectoryError absoluteTrajectoryError(std::span<const Pose2D> estimate,
                                                std::span<const Pose2D> reference) noexcept {
  AbsoluteTrajectoryError out;
  const std::size_t n = std::min(estimate.size(), reference.size());
  if (n == 0) return out;
  // Closed-form 2-D Procrustes: centre both, the rotation from the
  // cross-covariance, then the translation between centroids.
  double ex = 0.0, ey = 0.0, rx = 0.0, ry = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    ex += estimate[i].x;
    ey += estimate[i].y;
    rx += reference[i].x;
    ry += reference[i].y;
  }
  const double inv = 1.0 / static_cast<double>(n);
  ex *= inv;
  ey *= inv;
  rx *= inv;
  ry *= inv;
  double sxx = 0.0, sxy = 0.0;  // sum of dot and cross products
  for (std::size_t i = 0; i < n; ++i) {
    const double ax = estimate[i].x - ex, ay = estimate[i].y - ey;
    const double bx = reference[i].x - rx, by = reference[i].y - ry;
    sxx += ax * bx + ay * by;
    sxy += ax * by - ay * bx;
  }
  const double yaw = std::atan2(sxy, sxx);
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double tx = rx - (c * ex - s * ey);
  const double ty = ry - (s * ex + c * ey);
  out.alignment = {tx, ty, yaw};
  double squares = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double px = c * estimate[i].x - s * estimate[i].y + tx;
    const double py = s * estimate[i].x + c * estimate[i].y + ty;
    const double d = std::hypot(px - reference[i].x, py - reference[i].y);
    squares += d * d;
    out.max_m = std::max(out.max_m, d);
  }
  out.rmse_m = std::sqrt(squares * inv);
  return out;
}

ErrorStretch worstStretch(std::span<const Pose2D> estimate, std::span<const Pose2D> reference, const Pose2D& alignment,
                          std::size_t window) noexcept {
  ErrorStretch out;
  const std::size_t n = std::min(estimate.size(), reference.size());
  if (n == 0) return out;
  window = std::clamp<std::size_t>(window, 1, n);
  const double c = std::cos(alignment.yaw), s = std::sin(alignment.yaw);
  const auto squared = [&](std::size_t i) {
    const double x = c * estimate[i].x - s * estimate[i].y + alignment.x;
    const double y = s * estimate[i].x + c * estimate[i].y + alignment.y;
    return (x - reference[i].x) * (x - reference[i].x) + (y - reference[i].y) * (y - reference[i].y);
  };
  double total = 0.0, in_window = 0.0, best = -1.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = squared(i);
    total += e;
    in_window += e;
    if (i >= window) in_window -= squared(i - window);
    if (i + 1 >= window && in_window > best) {
      best = in_window;
      out.begin = i + 1 - window;
      out.end = i + 1;
    }
  }
  out.share = total > 0.0 ? best / total : 0.0;
  out.rmse_elsewhere_m = n > window ? std::sqrt(std::max(0.0, total - best) / static_cast<double>(n - window)) : 0.0;
  return out;
}

}  // namespace usard::slam
