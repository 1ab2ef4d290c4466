#pragma once

// An Xsens MTi speaking Xbus, as a pure model (see ByteDevice). Modelled:
// WakeUp at power-on (a WakeUpAck within 500 ms keeps it in Config, else it
// measures with its stored outputs), GoToConfig ignored for the first N
// times while it floods MTData2 (the hidden-ack bug of real units),
// ReqDID/ReqProductCode/ReqFWRev, SetOutputConfiguration, GoToMeasurement,
// Error 0x04 for the messages a model lacks, Error 0x29 on demand, the
// SampleTimeFine and PacketCounter wraps, a crystal off by some ppm, the
// coordinate-frame and precision bits, and bursty delivery (a USB-serial
// adapter's latency timer).

#include <cstdint>
#include <deque>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "usard/core/time.hpp"
#include "usard/emulators/byte_device.hpp"

namespace usard::emulators {

struct XsensDeviceOptions {
  std::uint32_t device_id{0x03880001};
  std::string product_code{"MTi-630"};
  std::uint32_t sample_time_fine_start{0};  ///< near 2^32 to test the wrap
  std::uint16_t packet_counter_start{0};
  double clock_drift_ppm{0};
  /// GoToConfig requests ignored while measuring before one is obeyed.
  int ignored_go_to_config{2};
  /// Messages answered with Error 0x04 (a model that lacks them).
  std::set<std::uint8_t> unsupported;
  /// 0: ENU, 4: NED, 8: NWU, and precision 0-3, applied to every vector output.
  std::uint16_t frame_bits{0};
  std::uint16_t precision{0};
  /// Bytes leave only at multiples of this (0: as soon as ready).
  Duration burst_period{0};
  /// Serial bit rate: a packet takes its bytes * 10 / baud to leave.
  int baud{921600};
  /// The outputs stored in the device (used when nobody configures it).
  std::vector<std::pair<std::uint16_t, std::uint16_t>> stored_outputs{
      {0x1020, 0xFFFF}, {0x1060, 0xFFFF}, {0x2010, 100}, {0x4020, 100}, {0x8020, 100}, {0xC020, 100}, {0xE020, 0xFFFF}};
};

class XsensDevice final : public ByteDevice {
 public:
  explicit XsensDevice(XsensDeviceOptions options);

  void receive(std::span<const std::uint8_t> bytes, TimePoint now) override;
  void transmitDue(TimePoint now, std::vector<std::uint8_t>& out) override;
  TimePoint nextDue() const override;
  void powerCycle(TimePoint now) override;

  /// Sends Error 0x29 (link overflow) once at the next sample.
  void injectOverflow() { inject_overflow_ = true; }
  /// Drops the next `n` samples (their packet counters are skipped).
  void dropSamples(int n) { drop_samples_ = n; }
  void setSilent(bool silent) { silent_ = silent; }

  // ---- truth, for tests -----------------------------------------------------
  bool measuring() const { return measuring_; }
  /// The true time of sample k since the last power-on.
  TimePoint sampleTime(std::uint64_t k) const;
  std::uint64_t samplesSent() const { return samples_sent_; }
  const std::vector<std::pair<std::uint16_t, std::uint16_t>>& outputs() const { return outputs_; }
  /// The yaw the emulated device turns at [rad], at true time t.
  static double yawAt(double t_s) { return 0.3 * t_s; }

 private:
  void handle(std::uint8_t mid, std::span<const std::uint8_t> payload, TimePoint now);
  void send(TimePoint ready, std::uint8_t mid, std::span<const std::uint8_t> payload = {});
  void emitSamples(TimePoint until);
  double rateHz() const;
  std::vector<std::uint8_t> samplePayload(std::uint64_t k) const;

  XsensDeviceOptions options_;
  TimePoint power_on_{};
  bool awake_acked_{false};
  bool measuring_{false};
  bool silent_{false};
  int go_to_config_seen_{0};
  bool inject_overflow_{false};
  int drop_samples_{0};
  std::vector<std::pair<std::uint16_t, std::uint16_t>> outputs_;
  std::uint64_t next_sample_{0};
  std::uint64_t samples_sent_{0};
  TimePoint wakeup_deadline_{};
  struct Chunk {
    TimePoint due;
    std::vector<std::uint8_t> bytes;
  };
  std::deque<Chunk> out_;
  std::vector<std::uint8_t> in_;
};

}  // namespace usard::emulators
