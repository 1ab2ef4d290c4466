#pragma once

// Mapping a device's own clock onto the daemon's clock.
//
// A device stamps each sample with its free-running counter; the host sees
// the sample some time later. Each pair (device time d, host arrival h)
// says h = true_host(d) + delay with delay >= the link's minimum, so the
// lower envelope of h - d over d traces offset + drift, and every sample
// that took longer than the fastest one simply lies above it. The mapper
// keeps a sliding window of pairs, takes their lower convex hull, and fits
// the line under the hull that is closest to all points on average: the
// hull edge over the window's mean device time (the linear-programming
// clock estimate of Moon, Skelly and Towsley, 1999). No allocation after
// construction; thread-compatible.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>

#include "usard/core/time.hpp"

namespace usard {

/// Unwraps a free-running counter of `bits` bits (Hokuyo: 24, 1 ms ticks;
/// Xsens SampleTimeFine: 32, 100 µs ticks) into 64 bits. A step is read as
/// the shorter way round the counter, so a small backward jitter stays small
/// and a wrap adds one period.
class CounterUnwrapper {
 public:
  explicit CounterUnwrapper(int bits) noexcept;

  std::int64_t unwrap(std::uint64_t raw) noexcept;
  /// The next value starts a new epoch (after a device reset or reconnect).
  void reset() noexcept { started_ = false; }
  std::uint64_t wraps() const noexcept { return wraps_; }

 private:
  int bits_;
  std::uint64_t mask_;
  bool started_{false};
  std::uint64_t last_raw_{0};
  std::int64_t last_{0};
  std::uint64_t wraps_{0};
};

struct DeviceClockOptions {
  /// Pairs kept: choose it above rate * window.
  std::size_t capacity{2048};
  /// Only pairs this recent (in device time) shape the estimate, so a drift
  /// that changes with temperature is followed.
  Duration window{std::chrono::seconds(60)};
  /// Below this span of device time the drift is not estimated (it stays at
  /// its last value, 0 at first) and only the offset is.
  Duration min_span_for_drift{std::chrono::seconds(2)};
  /// Drift estimates beyond this are clamped: crystals stay far inside it.
  double max_drift_ppm{1000};
  /// The device's tick: a stamp d means the sample was taken in [d, d+tick),
  /// so the mapping adds half a tick.
  Duration device_resolution{0};
  /// A pair this far below the envelope, or a device time this far behind
  /// the newest, means the device clock jumped (reset, reboot): the window
  /// starts again.
  Duration jump_threshold{std::chrono::milliseconds(50)};
};

/// Minimum-delay offset-and-drift estimator for one device clock.
class DeviceClockMapper {
 public:
  explicit DeviceClockMapper(DeviceClockOptions options = {});

  /// What add() made of a pair.
  enum class Update : std::uint8_t {
    kAccepted,
    kOutOfOrder,  ///< device time behind the newest pair (kept out of the window)
    kJumped,      ///< the device clock jumped; the window restarted with this pair
  };

  /// One observation: the device stamped `device_ns` (unwrapped, its own
  /// epoch) and the host received it at `host_arrival`.
  Update add(std::int64_t device_ns, TimePoint host_arrival) noexcept;

  /// The daemon time of device time `device_ns`, as the fastest arrival the
  /// link allows (so it still contains the link's minimum delay, which no
  /// one-way measurement can see). Empty before the first pair.
  std::optional<TimePoint> toHost(std::int64_t device_ns) const noexcept;

  /// Forget everything (device reset, reconnect).
  void reset() noexcept;

  bool valid() const noexcept { return count_ > 0; }
  double driftPpm() const noexcept { return slope_ * 1e6; }
  /// host - device at the newest pair, on the envelope [ns].
  std::int64_t offsetNs() const noexcept;
  /// Mean delay of the window's pairs above the envelope [s]: the jitter.
  double meanExcessDelayS() const noexcept { return mean_excess_s_; }
  std::size_t windowSize() const noexcept { return count_; }
  std::uint64_t jumps() const noexcept { return jumps_; }
  std::uint64_t outOfOrder() const noexcept { return out_of_order_; }
  bool driftEstimated() const noexcept { return drift_estimated_; }

 private:
  struct Pair {
    double x;  ///< device time - reference [s]
    double y;  ///< (host - device) - reference [s]
  };
  void restartWith(std::int64_t device_ns, TimePoint host_arrival) noexcept;
  void refit() noexcept;
  const Pair& at(std::size_t i) const noexcept { return ring_[(first_ + i) % options_.capacity]; }

  DeviceClockOptions options_;
  std::unique_ptr<Pair[]> ring_;
  std::unique_ptr<Pair[]> hull_;
  std::size_t first_{0};
  std::size_t count_{0};
  std::int64_t device_ref_ns_{0};
  std::int64_t offset_ref_ns_{0};
  std::int64_t newest_device_ns_{0};
  double intercept_{0};  ///< envelope at x = 0 [s]
  double slope_{0};      ///< drift, dimensionless
  bool drift_estimated_{false};
  double mean_excess_s_{0};
  std::uint64_t jumps_{0};
  std::uint64_t out_of_order_{0};
};

/// One query of the device's clock (Hokuyo TM1, a PTP-like exchange): the
/// host sent it at `sent`, the reply came at `received`, and the device read
/// `device_ns` from its counter in between.
struct ClockRoundTrip {
  TimePoint sent;
  TimePoint received;
  std::int64_t device_ns;
};

/// The offset (host - device) that the round trips allow. Each says the
/// device's counter, read somewhere in [device_ns, device_ns + resolution),
/// was read between sent and received; the estimate is the middle of what
/// all of them allow. With no common interval (a clock that jumped, or
/// drift over a long series) it falls back to the fastest round trip.
struct RoundTripOffset {
  std::int64_t offset_ns{0};
  std::int64_t half_width_ns{0};  ///< how far the truth can be from offset_ns
  bool consistent{false};         ///< all round trips agreed
};
std::optional<RoundTripOffset> estimateOffset(const ClockRoundTrip* trips, std::size_t count, Duration resolution);

}  // namespace usard
