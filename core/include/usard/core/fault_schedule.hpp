#pragma once

#include <cstdint>
#include <optional>
#include <string_view>
#include <vector>

#include "usard/core/time.hpp"

namespace usard {

/// Sensor failure modes, after PX4's failure injection.
enum class FaultMode : std::uint8_t {
  kNone,
  kOff,           ///< no samples at all (unplugged, powered down)
  kStuck,         ///< samples keep coming with the same content
  kGarbage,       ///< every sample arrives corrupt: counted as an error and dropped
  kSlow,          ///< only every slow_factor-th sample
  kDelayed,       ///< samples arrive delay_s late (their sample time stays right)
  kIntermittent,  ///< each sample is lost with drop_probability
};

std::string_view toString(FaultMode m) noexcept;
/// Parses a mode name ("off", "stuck", ...); nullopt for an unknown one.
std::optional<FaultMode> faultModeFromString(std::string_view s) noexcept;

/// A fault as a scenario describes it: at a fixed time, or at random with a
/// mean rate, each lasting duration_s.
struct FaultSpec {
  FaultMode mode{FaultMode::kOff};
  std::optional<double> at_s;  ///< start time; empty for random faults
  double per_hour{0.0};        ///< random faults: mean occurrences per hour
  double duration_s{1.0};
  double delay_s{0.2};           ///< kDelayed
  int slow_factor{4};            ///< kSlow
  double drop_probability{0.5};  ///< kIntermittent
};

/// One interval during which a fault is active.
struct FaultWindow {
  FaultMode mode{FaultMode::kNone};
  Duration start{};
  Duration end{};
  double delay_s{0};
  int slow_factor{1};
  double drop_probability{0};
};

/// The faults of one device over a mission, expanded once (random ones by a
/// seeded Poisson process), so a run with the same seed fails the same way.
class FaultSchedule {
 public:
  FaultSchedule() = default;
  FaultSchedule(const std::vector<FaultSpec>& specs, std::uint64_t seed, Duration horizon);

  /// The fault active at `t` since the start of the mission, if any (the
  /// earliest-starting one when several overlap).
  const FaultWindow* activeAt(Duration t) const noexcept;
  const std::vector<FaultWindow>& windows() const noexcept { return windows_; }

 private:
  std::vector<FaultWindow> windows_;  // sorted by start
};

}  // namespace usard
