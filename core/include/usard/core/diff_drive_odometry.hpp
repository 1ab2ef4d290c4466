#pragma once

#include <cstdint>
#include <optional>

#include "usard/core/pose.hpp"

namespace usard {

/// Geometry and noise of a differential-drive base.
struct DiffDriveParameters {
  double wheel_radius_m{0.1};
  double track_width_m{0.5};
  std::int64_t ticks_per_revolution{4096};
  /// Standard deviation of each wheel's travel, per metre travelled; sets how
  /// fast the pose covariance grows (a multiplicative noise model).
  double wheel_noise_per_m{0.02};
};

/// Integrates wheel encoder counts into a pose with a growing covariance.
/// Position deltas are taken modulo 2^32, as a 32-bit motor-controller
/// position register wraps. Fixed-size maths only: no allocation.
class DiffDriveOdometry {
 public:
  explicit DiffDriveOdometry(DiffDriveParameters params) : params_(params) {}

  /// Feeds the cumulative tick counts of both wheels. The first call only
  /// latches the counts.
  void update(std::int64_t left_ticks, std::int64_t right_ticks) noexcept;

  const PoseWithCovariance2D& estimate() const noexcept { return estimate_; }
  double distanceTravelledM() const noexcept { return distance_m_; }
  void reset(const Pose2D& pose) noexcept;

  /// Wrapping difference of two 32-bit counter readings.
  static std::int64_t wrappedDelta32(std::int64_t previous, std::int64_t current) noexcept;

 private:
  DiffDriveParameters params_;
  PoseWithCovariance2D estimate_;
  std::optional<std::int64_t> last_left_;
  std::optional<std::int64_t> last_right_;
  double distance_m_{0.0};
};

}  // namespace usard
