#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <string_view>

#include "usard/core/fault_schedule.hpp"

namespace usard::hal {

enum class DeviceState : std::uint8_t {
  kStopped,    ///< not started yet, or shut down
  kOpening,    ///< opening or configuring the device
  kStreaming,  ///< samples arrive
  kStalled,    ///< open, but no sample for longer than expected
  kError,      ///< failed; the runner retries with backoff
  kFinished,   ///< a simulated or replayed stream came to its end
};

std::string_view toString(DeviceState s) noexcept;

/// How a real device's clock is mapped onto the daemon's.
enum class ClockSource : std::uint8_t {
  kNone,        ///< not mapped (simulated devices, or no stamp yet)
  kStream,      ///< the arrival envelope alone; the link's latency from the device's geometry or datasheet
  kRoundTrips,  ///< the envelope, with the latency measured by round trips to the device clock
};
std::string_view toString(ClockSource s) noexcept;

/// Live health of one device. Written by its device thread, read by the
/// status server; all fields are atomics (relaxed: they are reported, never
/// used to synchronise data).
struct DeviceHealth {
  std::atomic<DeviceState> state{DeviceState::kStopped};
  std::atomic<std::uint64_t> samples{0};
  std::atomic<std::uint64_t> errors{0};
  std::atomic<std::uint64_t> drops{0};      ///< lost by the device (sequence gaps, bad frames)
  std::atomic<std::uint64_t> overflows{0};  ///< lost because the ring to the consumer was full
  std::atomic<std::uint64_t> reconnects{0};
  std::atomic<std::int64_t> last_sample_arrival_ns{0};      ///< daemon clock
  std::atomic<double> rate_hz{0.0};                         ///< measured, on the daemon clock
  std::atomic<FaultMode> injected_fault{FaultMode::kNone};  ///< simulation: the fault active now
  static_assert(std::atomic<double>::is_always_lock_free);

  // Real devices' clock mapping (DeviceClockMapper), for the status.
  std::atomic<ClockSource> clock_source{ClockSource::kNone};
  std::atomic<double> clock_drift_ppm{0.0};   ///< NaN until the window is long enough
  std::atomic<double> clock_jitter_ms{0.0};   ///< mean delay above the fastest arrival
  std::atomic<double> clock_latency_ms{0.0};  ///< device stamp to arrival, taken off each sample
  std::atomic<std::uint64_t> clock_jumps{0};  ///< device clock resets seen

  /// Model, serial and firmware, as the device reported them at open.
  void setDeviceInfo(std::string_view info) noexcept;
  std::string deviceInfo() const;

  /// The last error, in words. The device thread never waits for the lock:
  /// if a reader holds it, the note is skipped (the error count still grows).
  void noteError(std::string_view message) noexcept;
  std::string lastError() const;

 private:
  mutable std::mutex error_mutex_;
  std::array<char, 192> last_error_{};
  std::array<char, 128> device_info_{};
};

}  // namespace usard::hal
