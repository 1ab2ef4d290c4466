#pragma once

// The Xsens MTi over serial, as a hal::Imu: an Xbus session under the
// injected clock, and samples published through the IMU's HAL path with
// SampleTimeFine mapped onto the daemon's clock.
//
// Start-up: GoToConfig, repeated every 100 ms while the device floods
// MTData2 and hides its acknowledgement (a WakeUp from a device that just
// booted is acknowledged instead), then ReqDID, ReqProductCode, ReqFWRev
// (an Error 0x04 from a model that lacks one is noted and skipped),
// SetOutputConfiguration (refused: the stored outputs are kept), and
// GoToMeasurement. While measuring: MTData2 into samples, Error messages
// counted by name, a WakeUp (the device reset itself) or silence for
// `stall_periods` fails the session so that the runner re-opens it.

#include <functional>
#include <memory>
#include <string>

#include "usard/core/device_clock.hpp"
#include "usard/drivers/transport.hpp"
#include "usard/drivers/xsens/xbus_codec.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::drivers::xsens {

struct XsensOptions {
  int rate_hz{100};
  int baud{921600};
  Duration command_timeout{std::chrono::milliseconds(300)};
  int go_to_config_attempts{30};  ///< every 100 ms
  int stall_periods{20};
  /// The device's magnetic field is normalised to the local field when it
  /// was calibrated; this many µT per unit.
  double magnetic_field_ut_per_unit{50.0};
};

class XsensImu final : public hal::Imu {
 public:
  enum class State : std::uint8_t {
    kEnteringConfig,
    kDeviceId,
    kProductCode,
    kFirmware,
    kOutputConfig,
    kEnteringMeasurement,
    kMeasuring,
    kFailed,
  };

  XsensImu(TransportFactory open_transport, XsensOptions options, Publisher& publisher);

  std::string_view backendName() const noexcept override { return "xsens-mti"; }
  Status open() override;
  hal::StepResult step(const std::stop_token& stop) noexcept override;
  void close() noexcept override;

  State state() const noexcept { return state_; }
  const std::string& identity() const noexcept { return identity_; }
  bool usesStoredOutputs() const noexcept { return stored_outputs_; }
  std::uint64_t goToConfigSent() const noexcept { return go_to_config_sent_; }
  std::uint64_t deviceErrors() const noexcept { return device_errors_; }
  std::uint64_t lostSamples() const noexcept { return lost_samples_; }
  const DeviceClockMapper& clockMapper() const noexcept { return mapper_; }

 private:
  Status send(std::uint8_t mid, std::span<const std::uint8_t> payload = {});
  Status handle(const XbusFramer::Message& m, TimePoint now, const std::stop_token& stop);
  Status advanceAfter(State next);
  void publishSample(const MtData2& data, TimePoint now, std::size_t packet_bytes,
                     const std::stop_token& stop) noexcept;
  void reportHealth() noexcept;

  TransportFactory open_transport_;
  XsensOptions options_;
  Publisher& publisher_;
  std::unique_ptr<ByteTransport> transport_;
  State state_{State::kEnteringConfig};
  XbusFramer framer_;
  MtData2 data_;
  std::vector<std::uint8_t> buffer_;
  TimePoint command_sent_{};
  std::uint8_t last_mid_{0};
  int resends_{0};
  std::uint64_t go_to_config_sent_{0};
  std::string identity_;
  bool stored_outputs_{false};
  TimePoint last_sample_{};

  CounterUnwrapper sample_time_{32};
  CounterUnwrapper packet_counter_{16};
  bool have_counter_{false};
  std::int64_t last_counter_{0};
  DeviceClockMapper mapper_;
  std::uint64_t device_errors_{0};
  std::uint64_t lost_samples_{0};
  std::uint64_t reported_lost_{0};
};

}  // namespace usard::drivers::xsens
