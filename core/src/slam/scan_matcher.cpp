#include "usard/core/slam/scan_matcher.hpp"

#include "usard/core/slam/compact_grid.hpp"

#include <Eigen/Cholesky>
#include <Eigen/LU>

#include <algorithm>
#include <cmath>

namespace usard::slam {

namespace {
/// Added to a rank-deficient Gauss-Newton matrix's diagonal, relative to
/// its largest entry.
constexpr double kRankDeficientDamping = 1e-6;

/// interpolate() in plain scalars: the matcher's inner loops call it per
/// beam, and an unoptimised (sanitizer) build does not inline Eigen's
/// expression templates, which made this loop half of a simulated mission's
/// CPU time there. Same operations in the same order as before.
struct ScalarSample {
  double value;
  double du;
  double dv;
};

ScalarSample bilinear(double m00, double m10, double m01, double m11, double x, double y) noexcept {
  return {(1.0 - y) * ((1.0 - x) * m00 + x * m10) + y * ((1.0 - x) * m01 + x * m11),
          (1.0 - y) * (m10 - m00) + y * (m11 - m01), (1.0 - x) * (m01 - m00) + x * (m11 - m10)};
}

ScalarSample sampleAt(const LogOddsGrid& grid, double u, double v) noexcept {
  const double fu = std::floor(u);
  const double fv = std::floor(v);
  const CellIndex c00{static_cast<int>(fu), static_cast<int>(fv)};
  const CellBox bounds = grid.bounds();
  if (grid.empty() || c00.x < bounds.min.x || c00.y < bounds.min.y || c00.x + 1 > bounds.max.x ||
      c00.y + 1 > bounds.max.y) {
    return {grid.options().unknown_match_probability, 0.0, 0.0};
  }
  const std::span<const float> p = grid.probabilities();
  const std::size_t o = grid.offsetOf(c00);
  const auto stride = static_cast<std::size_t>(bounds.width());
  return bilinear(p[o], p[o + 1], p[o + stride], p[o + stride + 1], u - fu, v - fv);
}

/// The same on a frozen grid: each corner looked up in its block (a cell
/// never observed reads unknown_match_probability, as in LogOddsGrid).
ScalarSample sampleAt(const CompactGrid& grid, double u, double v) noexcept {
  const double fu = std::floor(u);
  const double fv = std::floor(v);
  const CellIndex c00{static_cast<int>(fu), static_cast<int>(fv)};
  return bilinear(grid.probability(c00), grid.probability({c00.x + 1, c00.y}), grid.probability({c00.x, c00.y + 1}),
                  grid.probability({c00.x + 1, c00.y + 1}), u - fu, v - fv);
}
}  // namespace

InterpolatedValue interpolate(const LogOddsGrid& grid, const Eigen::Vector2d& cell) noexcept {
  const ScalarSample s = sampleAt(grid, cell.x(), cell.y());
  return {s.value, Eigen::Vector2d{s.du, s.dv}};
}

namespace {
template <class Grid>
double scanScoreOn(const Grid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose) noexcept {
  if (points_robot.empty()) return 0.0;
  const double c = std::cos(pose.yaw);
  const double s = std::sin(pose.yaw);
  const double inv_res = 1.0 / grid.resolution();
  double sum = 0.0;
  for (const auto& p : points_robot) {
    const double px = p.x();
    const double py = p.y();
    sum += sampleAt(grid, (c * px - s * py + pose.x) * inv_res, (s * px + c * py + pose.y) * inv_res).value;
  }
  return sum / static_cast<double>(points_robot.size());
}

template <class Grid>
Linearization linearizeOn(const Grid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose,
                          double robust_scale) noexcept {
  Linearization out;
  if (points_robot.empty()) return out;
  const double inv_res = 1.0 / grid.resolution();
  const double c = std::cos(pose.yaw);
  const double s = std::sin(pose.yaw);
  // Accumulated in scalars (see sampleAt): h = sum w j j^T, b = sum w j r,
  // each entry computed as (w j_i) j_k, as Eigen's product did.
  double h[3][3] = {};
  double b[3] = {};
  for (const auto& p : points_robot) {
    const double px = p.x();
    const double py = p.y();
    const ScalarSample m = sampleAt(grid, (c * px - s * py + pose.x) * inv_res, (s * px + c * py + pose.y) * inv_res);
    const double residual = 1.0 - m.value;
    out.score += m.value;
    double weight = 1.0;
    if (robust_scale > 0.0) {
      // Cauchy weights, held fixed within one step (iteratively reweighted).
      const double z = residual / robust_scale;
      weight = 1.0 / (1.0 + z * z);
    }
    const double gx = m.du * inv_res;  // per metre
    const double gy = m.dv * inv_res;
    // d(world point)/d(yaw) = (-s px - c py, c px - s py)
    const double d_yaw = gx * (-s * px - c * py) + gy * (c * px - s * py);
    const double j[3] = {gx, gy, d_yaw};
    for (int i = 0; i < 3; ++i) {
      const double wj = weight * j[i];
      for (int k = 0; k < 3; ++k) h[i][k] += wj * j[k];
      b[i] += wj * residual;
    }
    out.cost += weight * residual * residual;
    out.weight_sum += weight;
  }
  for (int i = 0; i < 3; ++i) {
    out.gradient(i) = b[i];
    for (int k = 0; k < 3; ++k) out.hessian(i, k) = h[i][k];
  }
  out.score /= static_cast<double>(points_robot.size());
  return out;
}

template <class Grid>
MatchResult matchScanOn(const Grid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& initial,
                        const ScanMatcherOptions& options) noexcept {
  MatchResult result;
  result.pose = initial;
  if (points_robot.size() < 3 || grid.empty()) return result;
  Pose2D pose = initial;
  Linearization l = linearizeOn(grid, points_robot, pose, options.robust_scale);
  // The prior's weights per axis, and its offset and cost at a pose.
  Eigen::Vector3d prior_weight = Eigen::Vector3d::Zero();
  const Pose2D prior_pose = options.prior_pose.value_or(initial);
  if (options.prior_pose) {
    const auto n = static_cast<double>(points_robot.size());
    const double wt = options.prior_translation_weight * options.prior_translation_weight * n;
    prior_weight = {wt, wt, options.prior_rotation_weight * options.prior_rotation_weight * n};
  }
  const auto prior_offset = [&](const Pose2D& p) {
    return Eigen::Vector3d(p.x - prior_pose.x, p.y - prior_pose.y, normalizeAngle(p.yaw - prior_pose.yaw));
  };
  const auto total_cost = [&](const Linearization& at, const Pose2D& p) {
    const Eigen::Vector3d d = prior_offset(p);
    return at.cost + d.dot(prior_weight.cwiseProduct(d));
  };
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix3d h = l.hessian;
    h.diagonal() += prior_weight;
    if (h(0, 0) <= 0.0 || h(1, 1) <= 0.0 || h(2, 2) <= 0.0) {
      // A direction without any information (a featureless corridor's
      // axis): step in the others only. The damping moves the empty
      // direction by nothing, since its gradient is zero too.
      const double scale = h.diagonal().maxCoeff();
      if (!(scale > 0.0)) break;
      h.diagonal().array() += kRankDeficientDamping * scale;
    }
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(h);
    if (ldlt.info() != Eigen::Success) break;
    Eigen::Vector3d step = ldlt.solve(l.gradient - prior_weight.cwiseProduct(prior_offset(pose)));
    if (!step.allFinite()) break;
    step.z() = std::clamp(step.z(), -options.max_yaw_step_rad, options.max_yaw_step_rad);
    result.iterations = it + 1;
    // The bilinear map is only piecewise smooth: a full Gauss-Newton step
    // can overshoot a wall and oscillate. Halve it until the cost drops.
    bool improved = false;
    for (int halving = 0; halving < 6 && !improved; ++halving, step *= 0.5) {
      const Pose2D trial{pose.x + step.x(), pose.y + step.y(), normalizeAngle(pose.yaw + step.z())};
      Linearization next = linearizeOn(grid, points_robot, trial, options.robust_scale);
      if (total_cost(next, trial) < total_cost(l, pose)) {
        pose = trial;
        l = next;
        improved = true;
      }
    }
    if (!improved || (std::hypot(step.x(), step.y()) < options.converged_translation_m &&
                      std::fabs(step.z()) < options.converged_yaw_rad)) {
      result.converged = true;
      break;
    }
  }
  result.pose = pose;
  result.score = l.score;
  result.hessian = l.hessian;
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(l.hessian);
  result.valid = lu.isInvertible() && l.hessian(0, 0) > 0.0 && l.hessian(1, 1) > 0.0;
  const double dof = std::max(1.0, l.weight_sum - 3.0);
  if (result.valid) {
    // sigma^2 H^-1 with sigma^2 the residual variance per point.
    result.covariance = (l.cost / dof) * lu.inverse();
  } else if (const double scale = l.hessian.diagonal().maxCoeff(); scale > 0.0) {
    // Some directions observed, not all: a covariance that is huge along
    // the others (the damped inverse), for a caller that keeps only the
    // observed directions (FrontEndOptions::degenerate_ratio).
    Eigen::Matrix3d damped = l.hessian;
    damped.diagonal().array() += kRankDeficientDamping * scale;
    result.partial = true;
    result.covariance = (l.cost / dof) * damped.inverse();
  }
  return result;
}

}  // namespace

double scanScore(const LogOddsGrid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose) noexcept {
  return scanScoreOn(grid, points_robot, pose);
}
double scanScore(const CompactGrid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose) noexcept {
  return scanScoreOn(grid, points_robot, pose);
}
Linearization linearize(const LogOddsGrid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose,
                        double robust_scale) noexcept {
  return linearizeOn(grid, points_robot, pose, robust_scale);
}
Linearization linearize(const CompactGrid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose,
                        double robust_scale) noexcept {
  return linearizeOn(grid, points_robot, pose, robust_scale);
}
MatchResult matchScan(const LogOddsGrid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& initial,
                      const ScanMatcherOptions& options) noexcept {
  return matchScanOn(grid, points_robot, initial, options);
}
MatchResult matchScan(const CompactGrid& grid, std::span<const Eigen::Vector2d> points_robot, const Pose2D& initial,
                      const ScanMatcherOptions& options) noexcept {
  return matchScanOn(grid, points_robot, initial, options);
}

}  // namespace usard::slam
