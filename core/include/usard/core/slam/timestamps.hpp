#pragma once

// What a log's or a device's timestamps can be trusted for. Public logs
// have times that are all 0, all one value (a time printed with too few
// digits), or wrapping (a 32-bit counter of microseconds wraps every
// 4294.967296 s); SLAM and the evaluation must then go by scan index.

#include <cstddef>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace usard::slam {

struct TimestampReport {
  std::size_t count{0};
  std::size_t repeated{0};    ///< equal to the one before
  std::size_t decreasing{0};  ///< below the one before (wraps included)
  std::size_t wraps{0};       ///< decreases by about 2^32 of a decimal unit (s, ms, us or ns)
  std::size_t not_finite{0};
  /// Every time above the one before: times can order and pair samples.
  [[nodiscard]] bool usable() const noexcept { return repeated == 0 && decreasing == 0 && not_finite == 0; }
  /// "strictly increasing", or what is wrong, e.g. "all 1200 times are
  /// equal", "37 repeated, 2 decreasing (2 wraps of a 32-bit counter)".
  [[nodiscard]] std::string describe() const;
};

[[nodiscard]] TimestampReport checkTimestamps(std::span<const double> times_s) noexcept;

/// Which estimate pose goes with which reference pose: by time (the
/// nearest within `tolerance_s`) when both have usable times, else by index
/// when both have one pose per scan, and `note` says so. `error` is set
/// (and `pairs` empty) when neither works.
struct PosePairing {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;  ///< (estimate, reference)
  bool by_index{false};
  std::string note;
  std::string error;
};
[[nodiscard]] PosePairing pairPoses(std::span<const double> estimate_times_s, std::span<const double> reference_times_s,
                                    double tolerance_s);

}  // namespace usard::slam
