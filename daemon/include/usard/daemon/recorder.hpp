#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>

#include <nlohmann/json.hpp>

#include "usard/core/error.hpp"
#include "usard/hal/clock.hpp"
#include "usard/hal/doorbell.hpp"
#include "usard/hal/messages.hpp"
#include "usard/hal/publisher.hpp"
#include "usard/hal/replay/bag_file.hpp"

namespace usard::daemon {

/// usard --record FILE: writes every raw sample the devices publish into a
/// ROS1 bag (see hal/replay/bag_file.hpp for the layout).
///
/// Device threads hand their samples over through one bounded queue per
/// device, filled by taps on the publishers; the recorder thread alone
/// writes the file. Overflow policy: in a free-running simulation a device
/// waits for room, so a simulated mission is recorded whole; on a real-time
/// clock a sample that finds its queue full is not recorded, and is counted
/// (status: recording.dropped). The tap sits before the fusion queue, so a
/// recording also holds samples that the fusion queue lost to an overflow.
class Recorder {
 public:
  struct Options {
    std::string path;
    std::string description;
    std::size_t sample_queue{512};
    std::size_t frame_queue{8};
    hal::replay::BagCompression compression{hal::replay::BagCompression::kLz4};
    int ticks_per_revolution{4096};
    std::size_t visual_frame_bytes{0};
    std::size_t thermal_frame_bytes{0};
  };

  static Expected<std::unique_ptr<Recorder>> create(const Options& options, const hal::Clock& clock);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  hal::SampleTap<hal::LaserScan>& laserTap() noexcept;
  hal::SampleTap<hal::ImuSample>& imuTap() noexcept;
  hal::SampleTap<hal::WheelEncoderSample>& wheelTap() noexcept;
  hal::FrameTap& visualTap() noexcept;
  hal::FrameTap& thermalTap() noexcept;

  /// Thread body: writes until stopped, then writes what is still queued
  /// (stop the device threads first) and closes the bag.
  void run(const std::stop_token& stop) noexcept;
  /// Any thread: path, samples written, bytes, dropped, the last error.
  nlohmann::json status() const;

  struct Queues;

 private:
  Recorder(const Options& options, std::unique_ptr<hal::replay::BagWriter> writer, bool free_running);
  std::size_t drainOnce(std::size_t max_per_queue) noexcept;
  void noteWriteError(const Error& e) noexcept;

  Options options_;
  std::unique_ptr<hal::replay::BagWriter> writer_;
  hal::Doorbell doorbell_;
  std::unique_ptr<Queues> queues_;
  std::atomic<std::uint64_t> written_{0};
  std::atomic<std::uint64_t> bytes_{0};
  std::atomic<std::uint64_t> write_failures_{0};
  std::atomic<bool> closed_{false};
  mutable std::mutex error_mutex_;
  std::string error_;
};

}  // namespace usard::daemon
