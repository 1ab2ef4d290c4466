#pragma once

// A fixed histogram of latencies for a real-time thread: adding a sample
// and reading a quantile never allocate. 0.25 ms bins up to 1 s; a longer
// sample lands in the last bin and counts as an overflow (its quantile then
// reads "at least 1 s").

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>

namespace usard::daemon {

class LatencyHistogram {
 public:
  static constexpr double kBinMs = 0.25;
  static constexpr std::size_t kBins = 4000;  ///< 1 s

  void add(double latency_ms) noexcept {
    if (!std::isfinite(latency_ms)) return;
    const double clamped = std::max(latency_ms, 0.0);
    const auto bin = static_cast<std::size_t>(std::min(clamped / kBinMs, static_cast<double>(kBins - 1)));
    if (clamped >= kBinMs * kBins) ++overflows_;
    ++bins_[bin];
    ++count_;
    max_ms_ = std::max(max_ms_, clamped);
  }
  /// The upper edge of the bin holding quantile q in [0, 1] (NaN when empty):
  /// at most one bin (0.25 ms) above the exact sample.
  [[nodiscard]] double quantileMs(double q) const noexcept {
    if (count_ == 0) return NAN;
    const auto rank = static_cast<std::uint64_t>(std::ceil(std::clamp(q, 0.0, 1.0) * static_cast<double>(count_)));
    std::uint64_t seen = 0;
    for (std::size_t i = 0; i < kBins; ++i) {
      seen += bins_[i];
      if (seen >= std::max<std::uint64_t>(rank, 1)) return std::min(kBinMs * static_cast<double>(i + 1), max_ms_);
    }
    return max_ms_;
  }
  [[nodiscard]] std::uint64_t count() const noexcept { return count_; }
  [[nodiscard]] std::uint64_t overflows() const noexcept { return overflows_; }
  [[nodiscard]] double maxMs() const noexcept { return count_ == 0 ? NAN : max_ms_; }

 private:
  std::array<std::uint32_t, kBins> bins_{};
  std::uint64_t count_{0};
  std::uint64_t overflows_{0};
  double max_ms_{0.0};
};

}  // namespace usard::daemon
