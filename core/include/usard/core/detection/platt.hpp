#pragma once

#include <cstdint>
#include <span>

#include "usard/core/detection/hog.hpp"
#include "usard/core/error.hpp"

namespace usard::detection {

struct PlattFitOptions {
  int max_iterations{100};
  double gradient_tolerance{1e-5};  ///< stop when both partial derivatives are below this
  double min_step{1e-10};           ///< the line search gives up below this step
};

struct PlattFit {
  PlattCalibration calibration;
  int iterations{0};
  double negative_log_likelihood{0};  ///< against the regularised targets, at the fit
};

/// Platt's sigmoid fitted to SVM scores and their labels (true: object),
/// by the Newton method with backtracking of Lin, Lin and Weng (2007), on
/// Platt's regularised targets (N+ + 1) / (N+ + 2) and 1 / (N- + 2), so that
/// separable data still gives a finite fit. The scores should be held-out
/// ones: on its own training data an SVM is overconfident. Needs at least
/// one score of each label, all finite.
[[nodiscard]] Expected<PlattFit> fitPlatt(std::span<const double> scores, std::span<const std::uint8_t> labels,
                                          const PlattFitOptions& options = {});

}  // namespace usard::detection
