#include "usard/core/detection/platt.hpp"

#include <fmt/format.h>

#include <cmath>
#include <cstddef>

namespace usard::detection {
namespace {

/// log(1 + exp(z)) - (1 - t) z: the cross-entropy of target t against
/// p = 1 / (1 + exp(z)), without overflow for either sign of z.
double crossEntropy(double z, double target) noexcept {
  return z >= 0 ? target * z + std::log1p(std::exp(-z)) : (target - 1) * z + std::log1p(std::exp(z));
}

}  // namespace

Expected<PlattFit> fitPlatt(std::span<const double> scores, std::span<const std::uint8_t> labels,
                            const PlattFitOptions& options) {
  if (scores.size() != labels.size()) {
    return fail(
        Error::invalidArgument(fmt::format("Platt fit: {} scores but {} labels", scores.size(), labels.size())));
  }
  std::size_t positives = 0;
  for (std::size_t i = 0; i < scores.size(); ++i) {
    if (!std::isfinite(scores[i]))
      return fail(Error::invalidArgument(fmt::format("Platt fit: score {} is not finite", i)));
    positives += labels[i] != 0 ? 1 : 0;
  }
  const std::size_t negatives = scores.size() - positives;
  if (positives == 0 || negatives == 0) {
    return fail(Error::invalidArgument(
        fmt::format("Platt fit needs scores of both labels ({} positive, {} negative)", positives, negatives)));
  }
  const double high = (static_cast<double>(positives) + 1.0) / (static_cast<double>(positives) + 2.0);
  const double low = 1.0 / (static_cast<double>(negatives) + 2.0);
  const auto target = [&](std::size_t i) { return labels[i] != 0 ? high : low; };
  // p_i = 1 / (1 + exp(a f_i + b)) is the probability of an object.
  const auto objective = [&](double a, double b) {
    double f = 0;
    for (std::size_t i = 0; i < scores.size(); ++i) f += crossEntropy(a * scores[i] + b, target(i));
    return f;
  };
  // Platt's start: the prior odds.
  double a = 0.0;
  double b = std::log((static_cast<double>(negatives) + 1.0) / (static_cast<double>(positives) + 1.0));
  double value = objective(a, b);
  constexpr double kRidge = 1e-12;  // keeps the Hessian positive definite
  PlattFit fit;
  for (fit.iterations = 0; fit.iterations < options.max_iterations; ++fit.iterations) {
    double h11 = kRidge, h22 = kRidge, h21 = 0, g1 = 0, g2 = 0;
    for (std::size_t i = 0; i < scores.size(); ++i) {
      const double z = a * scores[i] + b;
      // p = 1 / (1 + exp(z)), q = 1 - p, both without overflow.
      const double p = z >= 0 ? std::exp(-z) / (1.0 + std::exp(-z)) : 1.0 / (1.0 + std::exp(z));
      const double q = 1.0 - p;
      const double d2 = p * q;
      const double d1 = target(i) - p;  // dF/dz
      h11 += scores[i] * scores[i] * d2;
      h22 += d2;
      h21 += scores[i] * d2;
      g1 += scores[i] * d1;
      g2 += d1;
    }
    if (std::fabs(g1) < options.gradient_tolerance && std::fabs(g2) < options.gradient_tolerance) break;
    const double det = h11 * h22 - h21 * h21;
    const double da = -(h22 * g1 - h21 * g2) / det;
    const double db = -(-h21 * g1 + h11 * g2) / det;
    const double slope = g1 * da + g2 * db;
    double step = 1.0;
    while (step >= options.min_step) {
      const double next_a = a + step * da, next_b = b + step * db;
      const double next = objective(next_a, next_b);
      if (next < value + 1e-4 * step * slope) {
        a = next_a;
        b = next_b;
        value = next;
        break;
      }
      step /= 2.0;
    }
    if (step < options.min_step) break;  // no descent left: as good as it gets
  }
  fit.calibration = PlattCalibration{a, b};
  fit.negative_log_likelihood = value;
  return fit;
}

}  // namespace usard::detection
