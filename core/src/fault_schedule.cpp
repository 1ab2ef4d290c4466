#include "usard/core/fault_schedule.hpp"

#include <algorithm>
#include <random>

namespace usard {

std::string_view toString(FaultMode m) noexcept {
  switch (m) {
    case FaultMode::kNone: return "none";
    case FaultMode::kOff: return "off";
    case FaultMode::kStuck: return "stuck";
    case FaultMode::kGarbage: return "garbage";
    case FaultMode::kSlow: return "slow";
    case FaultMode::kDelayed: return "delayed";
    case FaultMode::kIntermittent: return "intermittent";
  }
  return "unknown";
}

std::optional<FaultMode> faultModeFromString(std::string_view s) noexcept {
  for (const FaultMode m : {FaultMode::kOff, FaultMode::kStuck, FaultMode::kGarbage, FaultMode::kSlow,
                            FaultMode::kDelayed, FaultMode::kIntermittent}) {
    if (toString(m) == s) return m;
  }
  return std::nullopt;
}

FaultSchedule::FaultSchedule(const std::vector<FaultSpec>& specs, std::uint64_t seed, Duration horizon) {
  std::mt19937_64 rng(seed);
  for (const FaultSpec& spec : specs) {
    auto add = [&](double start_s) {
      FaultWindow w;
      w.mode = spec.mode;
      w.start = durationFromSeconds(start_s);
      w.end = durationFromSeconds(start_s + spec.duration_s);
      w.delay_s = spec.delay_s;
      w.slow_factor = std::max(1, spec.slow_factor);
      w.drop_probability = spec.drop_probability;
      windows_.push_back(w);
    };
    if (spec.at_s) {
      add(*spec.at_s);
    } else if (spec.per_hour > 0.0) {
      std::exponential_distribution<double> gap(spec.per_hour / 3600.0);
      for (double t = gap(rng); t < toSeconds(horizon); t += spec.duration_s + gap(rng)) add(t);
    }
  }
  std::stable_sort(windows_.begin(), windows_.end(),
                   [](const FaultWindow& a, const FaultWindow& b) { return a.start < b.start; });
}

const FaultWindow* FaultSchedule::activeAt(Duration t) const noexcept {
  for (const FaultWindow& w : windows_) {
    if (w.start > t) break;
    if (t < w.end) return &w;
  }
  return nullptr;
}

}  // namespace usard
