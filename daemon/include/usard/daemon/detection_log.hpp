#pragma once

// detections.jsonl: every hypothesis of the mission, with its time, sensor,
// box, score, z, and the object it went to or why it was dropped, so that a
// user can judge the detectors from a mission's outputs. The fusion thread
// hands the records over through a bounded queue; this writer's own thread
// formats and appends them.
//
// Overflow policy (as the recorder's): in a free-running simulation the
// fusion thread waits for room, so a simulated mission's log is whole and
// the same on every run; on a real-time clock a record that finds the queue
// full is dropped and counted, and the log says where ({"dropped": N}).

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <stop_token>
#include <string>

#include <nlohmann/json.hpp>

#include "usard/core/error.hpp"
#include "usard/core/spsc_ring.hpp"
#include "usard/daemon/world_model_feed.hpp"
#include "usard/hal/doorbell.hpp"

namespace usard::daemon {

/// One record as its JSON line (without the newline).
std::string hypothesisRecordLine(const HypothesisRecord& r);

class DetectionLog final : public HypothesisSink {
 public:
  static constexpr std::size_t kQueueCapacity = 4096;

  /// Opens (appends to) `path`. `free_running`: a simulation at --speed 0
  /// or faster than real time, whose producer may wait.
  static Expected<std::unique_ptr<DetectionLog>> create(const std::string& path, bool free_running);
  ~DetectionLog() override;
  DetectionLog(const DetectionLog&) = delete;
  DetectionLog& operator=(const DetectionLog&) = delete;

  /// Fusion thread: hands one record over (see the overflow policy).
  void record(const HypothesisRecord& r) noexcept override;

  /// Thread body: writes until stopped, then writes what is queued (stop
  /// the fusion thread first) and closes the file.
  void run(const std::stop_token& stop) noexcept;

  /// Any thread: returns once every record handed over before the call is
  /// written, or after `timeout` (false). A log file that was removed or
  /// replaced meanwhile (an operator's rm, a run folder made anew) is
  /// opened again first, so that what follows is not written into a file
  /// nobody can see.
  bool flush(std::chrono::milliseconds timeout);

  /// Any thread: path, records written, dropped, bytes, the last error.
  [[nodiscard]] nlohmann::json status() const;

 private:
  DetectionLog(std::string path, int fd, bool free_running);
  std::size_t drainOnce() noexcept;
  /// Writer thread: reopens the file when its path no longer names it.
  void reopenIfGone() noexcept;

  std::string path_;
  int fd_{-1};
  bool free_running_;
  SpscFifo<HypothesisRecord> queue_;
  hal::Doorbell doorbell_;
  std::atomic<std::uint64_t> handed_over_{0};  ///< by the fusion thread
  std::atomic<std::uint64_t> dropped_{0};
  std::atomic<std::uint64_t> written_{0};  ///< records taken off the queue and written (or failed)
  std::atomic<std::uint64_t> bytes_{0};
  std::atomic<std::uint64_t> write_failures_{0};
  std::atomic<bool> check_path_{false};  ///< set by flush(), handled by the writer
  std::atomic<std::uint64_t> reopened_{0};
  std::atomic<std::uint64_t> passes_{0};  ///< the writer's rounds
  std::atomic<bool> running_{false};      ///< the writer thread is in run()
  std::uint64_t dropped_noted_{0};        ///< writer thread: drops already written as a line
  std::string buffer_;                    ///< writer thread
  mutable std::mutex error_mutex_;
  std::string error_;
};

}  // namespace usard::daemon
