#include "usard/core/slam/timestamps.hpp"

#include <array>
#include <cmath>
#include <string>

namespace usard::slam {
namespace {

/// A drop of 2^32 units of 1 s, 1 ms, 1 us or 1 ns (within 1%, since the
/// clock ran on between the two samples).
bool looksLikeWrap(double drop_s) noexcept {
  constexpr double kTwo32 = 4294967296.0;
  constexpr std::array<double, 4> kUnits{1.0, 1e-3, 1e-6, 1e-9};
  for (const double unit : kUnits) {
    const double period = kTwo32 * unit;
    if (std::fabs(drop_s - period) <= 0.01 * period) return true;
  }
  return false;
}

}  // namespace

TimestampReport checkTimestamps(std::span<const double> times_s) noexcept {
  TimestampReport r;
  r.count = times_s.size();
  for (std::size_t i = 0; i < times_s.size(); ++i) {
    if (!std::isfinite(times_s[i])) {
      ++r.not_finite;
      continue;
    }
    if (i == 0 || !std::isfinite(times_s[i - 1])) continue;
    const double step = times_s[i] - times_s[i - 1];
    if (step == 0.0) {
      ++r.repeated;
    } else if (step < 0.0) {
      ++r.decreasing;
      if (looksLikeWrap(-step)) ++r.wraps;
    }
  }
  return r;
}

std::string TimestampReport::describe() const {
  if (count == 0) return "no times";
  if (usable()) return "strictly increasing";
  if (count > 1 && repeated == count - 1) return "all " + std::to_string(count) + " times are equal";
  std::string out;
  const auto add = [&](std::size_t n, const char* what) {
    if (n == 0) return;
    if (!out.empty()) out += ", ";
    out += std::to_string(n) + " " + what;
  };
  add(repeated, "repeated");
  add(decreasing, "decreasing");
  add(not_finite, "not finite");
  out += " of " + std::to_string(count);
  if (wraps > 0) out += " (" + std::to_string(wraps) + " look like the wrap of a 32-bit counter)";
  return out;
}

PosePairing pairPoses(std::span<const double> estimate_times_s, std::span<const double> reference_times_s,
                      double tolerance_s) {
  PosePairing out;
  const TimestampReport est = checkTimestamps(estimate_times_s);
  const TimestampReport ref = checkTimestamps(reference_times_s);
  if (!est.usable() || !ref.usable()) {
    const std::string why =
        "the times cannot pair poses (estimate: " + est.describe() + "; reference: " + ref.describe() + ")";
    if (estimate_times_s.size() != reference_times_s.size()) {
      out.error = why + ", and the two have different numbers of poses (" + std::to_string(estimate_times_s.size()) +
                  " and " + std::to_string(reference_times_s.size()) + "), so they cannot be paired by index either";
      return out;
    }
    out.by_index = true;
    out.note = why + ": paired by index, one pose per scan";
    for (std::size_t i = 0; i < estimate_times_s.size(); ++i) out.pairs.emplace_back(i, i);
  } else {
    std::size_t j = 0;
    for (std::size_t i = 0; i < estimate_times_s.size(); ++i) {
      const double t = estimate_times_s[i];
      while (j + 1 < reference_times_s.size() &&
             std::fabs(reference_times_s[j + 1] - t) <= std::fabs(reference_times_s[j] - t)) {
        ++j;
      }
      if (j < reference_times_s.size() && std::fabs(reference_times_s[j] - t) < tolerance_s)
        out.pairs.emplace_back(i, j);
    }
  }
  if (out.pairs.size() < 2) {
    out.error = "fewer than two poses of the estimate have a reference pose at the same time";
    out.pairs.clear();
  }
  return out;
}

}  // namespace usard::slam
