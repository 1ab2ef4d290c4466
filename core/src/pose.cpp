#include <cmath>
#include <numbers>

#include "usard/core/pose.hpp"

namespace usard {

double normalizeAngle(double radians) noexcept {
  double a = std::fmod(radians + std::numbers::pi, 2.0 * std::numbers::pi);
  if (a <= 0.0) a += 2.0 * std::numbers::pi;
  return a - std::numbers::pi;
}

}  // namespace usard
