#pragma once

#include <Eigen/Core>

#include <optional>
#include <span>

#include "usard/core/pose.hpp"
#include "usard/core/slam/log_odds_grid.hpp"

namespace usard::slam {

class CompactGrid;

/// Map value and its gradient at a continuous cell coordinate.
struct InterpolatedValue {
  double value{0.5};
  Eigen::Vector2d gradient_per_cell{Eigen::Vector2d::Zero()};  ///< dM/du, dM/dv
};

/// Bilinear interpolation of the cell probabilities around (u, v), with the
/// gradient weighted the right way round: dM/du is weighted by the v
/// fraction and dM/dv by the u fraction (hector_mapping swaps them, its
/// issue #16).
[[nodiscard]] InterpolatedValue interpolate(const LogOddsGrid& grid, const Eigen::Vector2d& cell) noexcept;

struct ScanMatcherOptions {
  int max_iterations{10};
  /// Largest yaw change per Gauss-Newton step (hector: 0.2 rad).
  double max_yaw_step_rad{0.2};
  /// Converged when a step moves less than these.
  double converged_translation_m{1e-4};
  double converged_yaw_rad{1e-4};
  /// Cauchy loss scale on the residual 1 - M: points far from anything in the
  /// map (people walking, a door that opened) stop pulling the match.
  /// Zero turns the loss off (plain least squares, as hector).
  double robust_scale{0.0};
  /// A prior that holds the match near prior_pose (the prediction), as
  /// Cartographer's scan matcher: N (w_t^2 |dt|^2 + w_r^2 dyaw^2) for N
  /// points is added to the cost. Along a corridor, or between doors that
  /// repeat, the walls barely tell one pose from the next and the prior
  /// decides; where the walls do, they outweigh it. The reported
  /// covariance is the map's alone. 0 weights: no prior (hector).
  double prior_translation_weight{0.0};  ///< w_t [1/m]
  double prior_rotation_weight{0.0};     ///< w_r [1/rad]
  std::optional<Pose2D> prior_pose;
};

struct MatchResult {
  Pose2D pose;
  /// sigma^2 H^-1 in metres and radians, sigma^2 from the residuals.
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Identity()};
  /// Gauss-Newton information matrix H = sum J^T J in m^-2 / rad^-2.
  Eigen::Matrix3d hessian{Eigen::Matrix3d::Zero()};
  /// Mean map probability at the matched endpoints, 0..1.
  double score{0.0};
  int iterations{0};
  bool converged{false};
  /// False when H is singular: some direction (or all) saw no map gradient.
  bool valid{false};
  /// Not valid, but some directions were observed (a featureless corridor):
  /// the pose moved only in those, and the covariance is huge in the rest.
  bool partial{false};
};

/// The match cost and its Gauss-Newton linearisation at one pose.
struct Linearization {
  double cost{0.0};  ///< sum of w * (1 - M)^2
  /// sum of w * J^T (1 - M), J = dM/d(x, y, yaw): minus half the cost gradient.
  Eigen::Vector3d gradient{Eigen::Vector3d::Zero()};
  Eigen::Matrix3d hessian{Eigen::Matrix3d::Zero()};  ///< sum of w * J^T J
  double weight_sum{0.0};
  double score{0.0};  ///< mean M
};

[[nodiscard]] Linearization linearize(const LogOddsGrid& grid, std::span<const Eigen::Vector2d> points_robot,
                                      const Pose2D& pose, double robust_scale) noexcept;
[[nodiscard]] Linearization linearize(const CompactGrid& grid, std::span<const Eigen::Vector2d> points_robot,
                                      const Pose2D& pose, double robust_scale) noexcept;

/// Gauss-Newton scan-to-map alignment on one grid: minimises
/// sum rho(1 - M(R(yaw) s_i + t)) over (x, y, yaw), all in metres.
[[nodiscard]] MatchResult matchScan(const LogOddsGrid& grid, std::span<const Eigen::Vector2d> points_robot,
                                    const Pose2D& initial, const ScanMatcherOptions& options) noexcept;
/// The same on a finished submap's frozen grid (loop-closure refinement).
[[nodiscard]] MatchResult matchScan(const CompactGrid& grid, std::span<const Eigen::Vector2d> points_robot,
                                    const Pose2D& initial, const ScanMatcherOptions& options) noexcept;

/// Mean map probability at the endpoints of a scan placed at `pose`.
[[nodiscard]] double scanScore(const LogOddsGrid& grid, std::span<const Eigen::Vector2d> points_robot,
                               const Pose2D& pose) noexcept;
[[nodiscard]] double scanScore(const CompactGrid& grid, std::span<const Eigen::Vector2d> points_robot,
                               const Pose2D& pose) noexcept;

}  // namespace usard::slam
