#pragma once

#include <atomic>
#include <stop_token>

#include "usard/core/diff_drive_odometry.hpp"
#include "usard/daemon/config.hpp"
#include "usard/daemon/snapshot.hpp"
#include "usard/daemon/trajectory_log.hpp"
#include "usard/hal/clock.hpp"
#include "usard/hal/doorbell.hpp"
#include "usard/hal/messages.hpp"
#include "usard/hal/sensor_stream.hpp"

namespace usard::daemon {

/// The inputs fusion merges, in the order that breaks timestamp ties.
struct FusionInputs {
  hal::SensorStream<hal::WheelEncoderSample>& wheels;
  hal::SensorStream<hal::ImuSample>& imu;
  hal::SensorStream<hal::LaserScan>& laser;
  hal::SensorStream<hal::DetectionBatch>& detections;
};

inline constexpr const char* kFusionInputNames[] = {"wheel_encoders", "imu", "laser", "detections"};

/// The fusion thread. It alone owns the robot state (and, as they arrive, the
/// map and the world model); it takes every sensor sample in timestamp order
/// and publishes immutable snapshots for everyone else.
class Fusion {
 public:
  Fusion(const DaemonConfig& config, hal::Clock& clock, FusionInputs inputs, hal::Doorbell& doorbell,
         SnapshotMailbox<FusionSnapshot>& snapshots, TrajectoryLog& trajectory);

  /// Thread body: runs until stopped. Real-time: no allocation, no I/O.
  void run(const std::stop_token& stop) noexcept;

  /// Any thread: loop iterations so far (the watchdog checks it advances).
  std::uint64_t iterations() const noexcept { return iterations_.load(std::memory_order_relaxed); }
  /// Any thread: every input has ended and all samples are fused.
  bool missionComplete() const noexcept { return mission_complete_.load(std::memory_order_acquire); }

 private:
  void dispatch(std::size_t source) noexcept;
  void fuse(const hal::WheelEncoderSample& s) noexcept;
  void fuse(const hal::ImuSample& s) noexcept;
  void fuse(const hal::LaserScan& s) noexcept;
  void fuse(const hal::DetectionBatch& s) noexcept;
  void noteTime(TimePoint t) noexcept;
  void publishSnapshot() noexcept;

  hal::Clock& clock_;
  FusionInputs inputs_;
  hal::Doorbell& doorbell_;
  SnapshotMailbox<FusionSnapshot>& snapshots_;
  TrajectoryLog& trajectory_;
  bool real_time_;
  Duration max_latency_;
  Duration snapshot_period_;
  Duration trajectory_period_;
  TimePoint next_snapshot_{};
  TimePoint next_trajectory_{};

  DiffDriveOdometry odometry_;
  FusionSnapshot state_{};  ///< the fusion thread's working copy
  std::atomic<std::uint64_t> iterations_{0};
  std::atomic<bool> mission_complete_{false};
};

}  // namespace usard::daemon
