#pragma once

// The SCIP 2.0 session with one Hokuyo laser, as a state machine under the
// injected clock. Each step() waits for bytes at most `max_wait` (one scan
// period or less), so the device thread never blocks longer than its period.
//
// Start-up, as the good reference drivers do it:
//   QT (stop a stream left running; discard its scans until the QT echo)
//   -> SCIP2.0 if the sensor answers in SCIP 1.1 ("E")
//   -> RS (power-on settings; a refusal is noted and the start goes on)
//   -> VV, PP, II (identity, geometry, sensor status; never again while streaming)
//   -> TM0, TM1 x N, TM2 (round trips to the sensor clock), where supported
//   -> BM (laser on; "01", a laser malfunction, fails the start)
//   -> MD/ME/MS (continuous), then scans until close() sends QT.
// A command without its reply is sent again once, then the session fails.
// While streaming, no scan for `stall_periods` periods is a stall (UST
// units go silent); a run of bad or faulted scans fails it too. A failed
// session is closed and re-opened with backoff by the device runner.

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "usard/core/device_clock.hpp"
#include "usard/core/error.hpp"
#include "usard/drivers/hokuyo/scip_codec.hpp"
#include "usard/drivers/transport.hpp"
#include "usard/hal/clock.hpp"
#include "usard/hal/messages.hpp"

namespace usard::drivers::hokuyo {

struct ScipSessionOptions {
  std::string measurement{"MD"};            ///< MD (3-char ranges), ME (with intensity), MS (2-char)
  std::optional<std::uint32_t> first_step;  ///< default: the sensor's AMIN
  std::optional<std::uint32_t> last_step;   ///< default: AMAX
  std::uint32_t cluster{1};
  std::uint32_t interval{0};      ///< scans skipped between sent ones
  int time_sync_round_trips{10};  ///< 0: no TM; the scan latency then comes from the geometry
  /// RS after QT: power-on settings. It also restarts the sensor clock at 0.
  bool reset_on_start{true};
  Duration command_timeout{std::chrono::milliseconds(500)};
  int stall_periods{3};
  /// Consecutive scans that are corrupt or carry a fault status before the
  /// session gives up and re-opens.
  int max_bad_scans_in_a_row{40};
};

/// A scan as the session hands it on: raw values, the sensor's unwrapped
/// clock, and the daemon time of step 0.
struct ScipScan {
  const ScanData* data{nullptr};
  std::int64_t device_ns{0};
  TimePoint step0_time{};
};

class ScipSession {
 public:
  enum class State : std::uint8_t {
    kStopping,
    kSwitchingProtocol,
    kResetting,
    kVersion,
    kParameters,
    kStatus,
    kTimeAdjustOn,
    kTimeAdjust,
    kTimeAdjustOff,
    kLaserOn,
    kStartingStream,
    kStreaming,
    kFailed,
  };

  ScipSession(ByteTransport& transport, const hal::Clock& clock, ScipSessionOptions options);

  /// Sends the first command. Call once after the transport opened.
  [[nodiscard]] Status start();

  /// Reads for at most `max_wait`, handles every reply that arrived, and
  /// calls on_scan(const ScipScan&) for each scan. An error means the
  /// session failed (the message says why); the caller closes it.
  template <typename OnScan>
  [[nodiscard]] Status step(Duration max_wait, OnScan&& on_scan);

  /// Stops the stream (QT), best effort.
  void stop() noexcept;

  State state() const noexcept { return state_; }
  const SensorParameters& parameters() const noexcept { return params_; }
  /// "UTM-30LX, serial H0000042, firmware 1.1.0, SCIP 2.0"
  const std::string& identity() const noexcept { return identity_; }
  const DeviceClockMapper& clockMapper() const noexcept { return mapper_; }
  /// Where the scan latency came from: round trips, or the geometry alone.
  bool latencyFromRoundTrips() const noexcept { return latency_from_round_trips_; }
  Duration scanLatency() const noexcept { return latency_; }
  std::uint32_t firstStep() const noexcept { return first_step_; }
  std::uint32_t lastStep() const noexcept { return last_step_; }
  const ScipSessionOptions& options() const noexcept { return options_; }

  std::uint64_t badScans() const noexcept { return bad_scans_; }
  std::uint64_t faultStatuses() const noexcept { return fault_statuses_; }
  std::uint64_t ignoredReplies() const noexcept { return ignored_replies_; }
  const ReplyAssembler& assembler() const noexcept { return assembler_; }
  /// The last non-fatal problem (a bad scan, a fault status), for the log.
  const std::string& lastWarning() const noexcept { return last_warning_; }
  std::uint64_t warnings() const noexcept { return warnings_; }

 private:
  Status send(std::string_view command);
  Status sendNext(std::string_view command);
  Status handle(const ReplyAssembler::Block& block, const ScipReply& reply, TimePoint now, const ScipScan** scan);
  Status handleStreaming(const ScipReply& reply, TimePoint now, const ScipScan** scan);
  Status checkTimeouts(TimePoint now);
  Status startStream();       // BM, then startMeasurement()
  Status startMeasurement();  // MD, ME or MS
  void warn(std::string message);
  Duration scanPeriod() const noexcept;

  ByteTransport& transport_;
  const hal::Clock& clock_;
  ScipSessionOptions options_;
  State state_{State::kStopping};
  ReplyAssembler assembler_;
  ScipReply reply_;
  ScanData scan_;
  ScipScan event_;
  std::vector<std::uint8_t> buffer_;
  Status failure_;

  std::string last_command_;
  TimePoint command_sent_{};
  int resends_{0};
  bool tried_scip2_{false};

  SensorParameters params_;
  std::string identity_;
  std::uint32_t first_step_{0};
  std::uint32_t last_step_{0};
  std::optional<ScanEncoding> encoding_;
  std::string measurement_echo_;

  CounterUnwrapper unwrap_{24};
  DeviceClockMapper mapper_;
  std::vector<ClockRoundTrip> round_trips_;
  std::optional<RoundTripOffset> tm_offset_;
  std::int64_t tm_device_ns_{0};
  Duration latency_{0};
  bool latency_from_round_trips_{false};
  bool latency_fixed_{false};

  TimePoint last_scan_arrival_{};
  int bad_in_a_row_{0};
  std::uint64_t bad_scans_{0};
  std::uint64_t fault_statuses_{0};
  std::uint64_t ignored_replies_{0};
  std::string last_warning_;
  std::uint64_t warnings_{0};
};

template <typename OnScan>
Status ScipSession::step(Duration max_wait, OnScan&& on_scan) {
  if (state_ == State::kFailed) return failure_;
  auto got = transport_.read(buffer_, max_wait);
  if (!got) {
    state_ = State::kFailed;
    failure_ = fail(got.error());
    return failure_;
  }
  const TimePoint now = clock_.now();
  if (*got > 0) {
    Status status;
    assembler_.feed(std::span<const std::uint8_t>(buffer_.data(), *got), [&](const ReplyAssembler::Block& block) {
      if (!status) return;
      const auto error = parseReply(block, reply_);
      if (error) {
        if (state_ == State::kStreaming) {
          ++bad_scans_;
          ++bad_in_a_row_;
        }
        warn(std::string("dropped a reply: ") + std::string(toString(*error)));
        return;
      }
      const ScipScan* scan = nullptr;
      status = handle(block, reply_, now, &scan);
      if (status && scan != nullptr) on_scan(*scan);
    });
    if (!status) {
      state_ = State::kFailed;
      failure_ = status;
      return failure_;
    }
  }
  if (auto timed_out = checkTimeouts(now); !timed_out) {
    state_ = State::kFailed;
    failure_ = timed_out;
    return failure_;
  }
  return {};
}

}  // namespace usard::drivers::hokuyo
