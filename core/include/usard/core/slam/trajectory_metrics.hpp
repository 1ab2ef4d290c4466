#pragma once

#include <span>

#include "usard/core/pose.hpp"

namespace usard::slam {

struct MeanStd {
  double mean{0.0};
  double stddev{0.0};
  double max{0.0};
};

/// Relative pose error after Kuemmerle et al. 2009: for every pair (i, i+k)
/// the error of the estimated relative motion against the reference one,
/// translation in metres and rotation in degrees.
struct RelativePoseError {
  int k{1};
  std::size_t pairs{0};
  MeanStd translation_m;
  MeanStd rotation_deg;
};

/// The estimate and reference are index-aligned (one pose per scan).
[[nodiscard]] RelativePoseError relativePoseError(std::span<const Pose2D> estimate, std::span<const Pose2D> reference,
                                                  int k) noexcept;

/// Absolute trajectory error: RMSE of the positions after the rigid SE(2)
/// transform (no scale) that best fits the estimate onto the reference.
struct AbsoluteTrajectoryError {
  double rmse_m{0.0};
  double max_m{0.0};
  Pose2D alignment;  ///< reference = alignment * estimate
};

[[nodiscard]] AbsoluteTrajectoryError absoluteTrajectoryError(std::span<const Pose2D> estimate,
                                                              std::span<const Pose2D> reference) noexcept;

/// Where an ATE comes from: the run of `window` consecutive poses holding
/// the largest share of the squared position error after the ATE's fit. One
/// bad stretch (a mismatch, a wrong loop closure) shows as a large share;
/// an error spread over the whole run (a slowly bent map) as a share near
/// window / poses.
struct ErrorStretch {
  std::size_t begin{0};          ///< first pose of the stretch
  std::size_t end{0};            ///< one past its last pose
  double share{0.0};             ///< of the run's summed squared error
  double rmse_elsewhere_m{0.0};  ///< RMSE of the poses outside it (same fit)
};

[[nodiscard]] ErrorStretch worstStretch(std::span<const Pose2D> estimate, std::span<const Pose2D> reference,
                                        const Pose2D& alignment, std::size_t window) noexcept;

}  // namespace usard::slam
