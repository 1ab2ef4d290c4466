#pragma once

// A Hokuyo laser speaking SCIP 2.0, as a pure model: bytes from the host go
// in with their arrival time, bytes for the host come out when they are due.
// No I/O and no clock of its own, so tests drive it in virtual time and the
// pty and TCP front ends (scip_emulator.hpp) drive it in real time.
//
// Modelled: SCIP 1.1 boot (answers "E" until "SCIP2.0"), SS, VV, PP, II
// (TIME as hex or SCIP), BM, QT, RS/RT (clock reset), RB (twice within
// 1 s), TM0/TM1/TM2, GD/GS/GE, MD/MS/ME with interval and count, the echo's
// remaining-scan count, a scan clock with drift and jitter, the 24-bit
// timestamp wrap, hardware fault statuses, silence, and garbage.

#include <cstdint>
#include <deque>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "usard/core/time.hpp"
#include "usard/emulators/byte_device.hpp"

namespace usard::emulators {

struct ScipModel {
  std::string name;  ///< PP MODL
  std::uint32_t dmin_mm, dmax_mm, ares, amin, amax, afrt, rpm;
  bool scip11_at_boot{false};  ///< old URG-04LX firmware
  bool ii_time_hex{false};     ///< II TIME as 6 hex digits
  bool supports_ss{true};      ///< RS-232 units; Ethernet ones answer 0F
};
ScipModel urg04lx();
ScipModel utm30lx();
ScipModel ust10lx();

struct ScipDeviceOptions {
  ScipModel model = utm30lx();
  /// Sensor clock at power-on [ms]; near 2^24 to test the wrap.
  std::uint32_t clock_start_ms{0};
  /// The sensor's crystal against true time [ppm].
  double clock_drift_ppm{0};
  /// From a command's arrival to its reply leaving.
  Duration reply_latency{std::chrono::microseconds(300)};
  /// From a scan's last step to its first byte leaving, plus uniform jitter.
  Duration scan_latency{std::chrono::microseconds(500)};
  Duration scan_jitter{std::chrono::microseconds(300)};
  std::uint32_t seed{1};
};

class ScipDevice final : public ByteDevice {
 public:
  explicit ScipDevice(ScipDeviceOptions options);

  void receive(std::span<const std::uint8_t> bytes, TimePoint now) override;
  void transmitDue(TimePoint now, std::vector<std::uint8_t>& out) override;
  TimePoint nextDue() const override;
  /// A power cycle (an unplug and replug): stream off, clock restarts from
  /// `clock_start_ms`, SCIP 1.1 again where the model boots in it.
  void powerCycle(TimePoint now) override;
  /// A TCP client went away: the sensor returns to idle (laser off).
  void connectionClosed(TimePoint now) override;

  // ---- faults -------------------------------------------------------------
  /// Stops answering and scanning (a UST unit gone silent) until cleared.
  void setSilent(bool silent) { silent_ = silent; }
  /// The next `scans` scans carry status `code` ("50": hardware trouble)
  /// and no data; "98" is sent once after them.
  void injectStatus(std::string code, int scans);
  /// Garbage bytes go out before the next reply.
  void injectGarbage(std::string bytes) { pending_garbage_ += bytes; }
  /// The next scan's data is cut after `bytes` bytes, with no closing LF LF.
  void truncateNextScan(std::size_t bytes) { truncate_next_ = bytes; }

  // ---- truth, for tests -----------------------------------------------------
  /// The sensor clock at true time `t`, unwrapped [ms, fractional].
  double sensorClockMs(TimePoint t) const;
  /// True time of step 0 of every scan sent so far, with its 24-bit stamp.
  struct SentScan {
    TimePoint step0;
    std::uint32_t stamp_ms;
  };
  const std::vector<SentScan>& sentScans() const { return sent_scans_; }
  bool streaming() const { return streaming_; }
  int commandsReceived() const { return commands_; }
  /// The range the sensor reports at a step (a fixed room).
  static std::uint32_t rangeAt(std::uint32_t step, const ScipModel& model);

 private:
  void handleLine(const std::string& line, TimePoint now);
  void queue(TimePoint due, std::string bytes);
  void scheduleScans(TimePoint until);
  std::string scanReply(std::uint32_t stamp_ms);
  std::uint32_t stampAt(TimePoint t) const;
  TimePoint scanStep0(std::uint64_t index) const;

  ScipDeviceOptions options_;
  std::mt19937 rng_;
  TimePoint clock_epoch_{};  ///< true time at which the sensor clock read clock_start_ms
  Duration motor_phase_{};   ///< step 0 of scan 0 after the epoch: not on a clock tick
  bool scip2_{true};
  bool laser_on_{false};
  bool time_adjust_{false};
  bool silent_{false};
  TimePoint rb_armed_at_{TimePoint::min()};

  // The running measurement command.
  bool streaming_{false};
  std::string md_code_;
  std::string md_tag_;
  std::uint32_t md_first_{0}, md_last_{0}, md_cluster_{1}, md_interval_{0};
  int md_remaining_{0};  ///< 0 = forever
  bool md_forever_{true};
  std::uint64_t next_scan_index_{0};
  std::uint64_t scans_seen_{0};  ///< counts skipped ones for the interval

  std::string injected_status_;
  int injected_scans_{0};
  bool send_recovered_{false};
  std::string pending_garbage_;
  std::size_t truncate_next_{0};

  struct Chunk {
    TimePoint due;
    std::string bytes;
  };
  std::deque<Chunk> out_;
  std::string line_;
  std::vector<SentScan> sent_scans_;
  int commands_{0};
};

}  // namespace usard::emulators
