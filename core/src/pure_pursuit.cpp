#include "usard/core/pure_pursuit.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace usard {

WaypointPath::WaypointPath(std::vector<Eigen::Vector2d> waypoints, bool closed)
    : points_(std::move(waypoints)), closed_(closed) {
  if (points_.empty()) points_.emplace_back(0.0, 0.0);
  if (closed_ && points_.size() > 1) points_.push_back(points_.front());
  cumulative_.reserve(points_.size());
  cumulative_.push_back(0.0);
  for (std::size_t i = 1; i < points_.size(); ++i) {
    cumulative_.push_back(cumulative_.back() + (points_[i] - points_[i - 1]).norm());
  }
}

Eigen::Vector2d WaypointPath::pointAt(double s) const noexcept {
  const double total = length();
  if (total <= 0.0) return points_.front();
  if (closed_) {
    s = std::fmod(s, total);
    if (s < 0) s += total;
  } else {
    s = std::clamp(s, 0.0, total);
  }
  const auto it = std::upper_bound(cumulative_.begin(), cumulative_.end(), s);
  const std::size_t i = std::min<std::size_t>(
      static_cast<std::size_t>(std::max<std::ptrdiff_t>(it - cumulative_.begin(), 1)), points_.size() - 1);
  const double seg = cumulative_[i] - cumulative_[i - 1];
  const double f = seg > 0 ? (s - cumulative_[i - 1]) / seg : 0.0;
  return points_[i - 1] + f * (points_[i] - points_[i - 1]);
}

double WaypointPath::nearestArcLength(const Eigen::Vector2d& p, double from, double window) const noexcept {
  // Sampled search along the window: the path is short compared with the
  // sampling step, and the window keeps the robot from jumping across a loop.
  constexpr double kStep = 0.02;
  double best_s = from;
  double best_d = std::numeric_limits<double>::infinity();
  for (double s = from; s <= from + window; s += kStep) {
    const double d = (pointAt(s) - p).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best_s = s;
    }
  }
  return best_s;
}

std::vector<MotionSample> simulatePathFollowing(const WaypointPath& path, const Pose2D& start,
                                                const PathFollowingParameters& params, Duration step,
                                                Duration horizon) {
  const double dt = toSeconds(step);
  const double end_s = path.closed() ? path.length() * std::max(1, params.laps) : path.length();
  std::vector<MotionSample> out;
  out.reserve(static_cast<std::size_t>(horizon / step) + 1);
  Pose2D pose = start;
  double v = 0.0;
  double progress = 0.0;  // arc length reached, never decreases
  for (TimePoint t{}; t <= TimePoint{} + horizon; t += step) {
    const Eigen::Vector2d here(pose.x, pose.y);
    progress = std::max(progress, path.nearestArcLength(here, progress, 2.0 * params.lookahead_m));
    const double remaining = end_s - progress;
    constexpr double kArrived = 0.05;  // [m] short of the end counts as there
    double v_target = 0.0;
    double curvature = 0.0;
    bool turn_in_place = false;
    double lateral = 0.0;
    if (remaining > kArrived) {
      const Eigen::Vector2d target = path.pointAt(std::min(progress + params.lookahead_m, end_s));
      const Eigen::Vector2d d = target - here;
      // The target in the robot frame.
      const double forward = std::cos(pose.yaw) * d.x() + std::sin(pose.yaw) * d.y();
      lateral = -std::sin(pose.yaw) * d.x() + std::cos(pose.yaw) * d.y();
      curvature = 2.0 * lateral / std::max(d.squaredNorm(), 1e-6);
      turn_in_place = forward < 0.0;  // the target is behind: turn first
      v_target = params.max_speed_m_s;
      if (std::fabs(curvature) > 1e-9) v_target = std::min(v_target, params.max_yaw_rate_rad_s / std::fabs(curvature));
      // Brake in time to stop at the end of the path.
      v_target = std::min(v_target, std::sqrt(2.0 * params.max_acceleration_m_s2 * (remaining - kArrived)));
      if (turn_in_place) v_target = 0.0;
    }
    const double max_dv = params.max_acceleration_m_s2 * dt;
    v += std::clamp(v_target - v, -max_dv, max_dv);
    double omega = std::clamp(v * curvature, -params.max_yaw_rate_rad_s, params.max_yaw_rate_rad_s);
    if (turn_in_place && v < 1e-3) omega = std::copysign(params.max_yaw_rate_rad_s, lateral);
    if (remaining <= kArrived && std::fabs(v) < 1e-9) {  // done, and standing still
      out.push_back({t, pose, 0.0, 0.0});
      break;
    }
    out.push_back({t, pose, v, omega});
    // Exact unicycle integration over the step.
    if (std::fabs(omega) > 1e-12) {
      const double r = v / omega;
      const double yaw1 = pose.yaw + omega * dt;
      pose.x += r * (std::sin(yaw1) - std::sin(pose.yaw));
      pose.y -= r * (std::cos(yaw1) - std::cos(pose.yaw));
      pose.yaw = normalizeAngle(yaw1);
    } else {
      pose.x += v * dt * std::cos(pose.yaw);
      pose.y += v * dt * std::sin(pose.yaw);
    }
  }
  return out;
}

MotionSample interpolateMotion(const std::vector<MotionSample>& samples, TimePoint t) noexcept {
  if (samples.empty()) return {};
  if (t <= samples.front().time) return samples.front();
  if (t >= samples.back().time) {
    MotionSample last = samples.back();
    last.time = t;
    return last;
  }
  const auto it = std::upper_bound(samples.begin(), samples.end(), t,
                                   [](TimePoint value, const MotionSample& s) { return value < s.time; });
  const MotionSample& b = *it;
  const MotionSample& a = *(it - 1);
  const double f = toSeconds(t - a.time) / toSeconds(b.time - a.time);
  MotionSample m;
  m.time = t;
  m.pose.x = a.pose.x + f * (b.pose.x - a.pose.x);
  m.pose.y = a.pose.y + f * (b.pose.y - a.pose.y);
  m.pose.yaw = normalizeAngle(a.pose.yaw + f * normalizeAngle(b.pose.yaw - a.pose.yaw));
  m.speed_m_s = a.speed_m_s + f * (b.speed_m_s - a.speed_m_s);
  m.yaw_rate_rad_s = a.yaw_rate_rad_s + f * (b.yaw_rate_rad_s - a.yaw_rate_rad_s);
  return m;
}

}  // namespace usard
