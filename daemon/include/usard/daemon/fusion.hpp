#pragma once

#include <array>
#include <atomic>
#include <chrono>
#include <stop_token>

#include <memory>
#include <optional>
#include <vector>

#include "usard/core/diff_drive_odometry.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/state/input_consistency.hpp"
#include "usard/core/state/pose_history.hpp"
#include "usard/core/state/robot_state_ekf.hpp"
#include "usard/daemon/config.hpp"
#include "usard/daemon/latency_histogram.hpp"
#include "usard/daemon/loop_closure_worker.hpp"
#include "usard/daemon/node_anchors.hpp"
#include "usard/daemon/operator_requests.hpp"
#include "usard/daemon/owner_pause.hpp"
#include "usard/daemon/shared_snapshots.hpp"
#include "usard/daemon/snapshot.hpp"
#include "usard/daemon/trajectory_log.hpp"
#include "usard/daemon/world_model_feed.hpp"
#include "usard/daemon/world_model_journal.hpp"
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

/// The fusion inputs in merge order; kFusionInputNames names them.
enum FusionInput : std::size_t { kWheelInput, kImuInput, kLaserInput, kDetectionInput };
inline constexpr const char* kFusionInputNames[] = {"wheel_encoders", "imu", "laser", "detections"};

/// The fusion thread. It alone owns the robot state (and, as they arrive, the
/// map and the world model); it takes every sensor sample in timestamp order
/// and publishes immutable snapshots for everyone else.
class Fusion {
 public:
  /// `loop_closure` (may be null) is the loop-closure thread's worker that
  /// scan nodes and finished submaps go to, and corrections come from.
  Fusion(const DaemonConfig& config, hal::Clock& clock, FusionInputs inputs, hal::Doorbell& doorbell,
         SharedSnapshots<FusionSnapshot>& snapshots, TrajectoryLog& trajectory,
         LoopClosureWorker* loop_closure = nullptr);

  /// Thread body: runs until stopped. Real-time: no allocation, no I/O.
  void run(const std::stop_token& stop) noexcept;

  /// Any thread: loop iterations so far (the watchdog checks it advances).
  std::uint64_t iterations() const noexcept { return iterations_.load(std::memory_order_relaxed); }
  /// Any thread: every input has ended and all samples are fused.
  bool missionComplete() const noexcept { return mission_complete_.load(std::memory_order_acquire); }

  /// Any thread: a copy of the map the front end is building, taken while
  /// the fusion thread is parked at the top of its loop (OwnerPause), or at
  /// once when it is not running. Nullopt with SLAM off, or when the thread
  /// did not come round within `timeout`.
  [[nodiscard]] std::optional<slam::LogOddsGrid> copyMap(std::chrono::milliseconds timeout);

  /// Before run(): where each hypothesis's record goes (detections.jsonl).
  void setHypothesisSink(HypothesisSink* sink) noexcept {
    if (world_model_) world_model_->setSink(sink);
  }

  /// Before run(): the objects a restart found in the state folder, which
  /// the model starts from (anchored to no SLAM node: the pose graph is
  /// new), and the journal each change goes to from then on. `journal` may
  /// be null (no journal: nothing restored either).
  void attachJournal(WorldModelJournal* journal, const RestoredState& restored);

  /// Before run(): the map a restart of the mission found in the state
  /// folder. SLAM maps on from it once the scans have relocalised in it,
  /// searching around the robot's `last_pose` there and the mission's start
  /// (a robot restarted where it stopped, a simulation started again);
  /// until then localisation is "relocalizing" and no detection is placed.
  void resumeMap(const slam::LogOddsGrid& map, const Pose2D& last_pose);

  /// Any thread but this one: the operator's verdict on an object
  /// (kConfirmed or kDiscarded), applied by the fusion thread between
  /// samples; waits up to `timeout` for its answer. The snapshot published
  /// right after shows it.
  OperatorRequests::Outcome requestVerdict(std::uint32_t object_id, worldmodel::ObjectState verdict,
                                           std::chrono::milliseconds timeout);

 private:
  void dispatch(std::size_t source) noexcept;
  void fuse(const hal::WheelEncoderSample& s) noexcept;
  void fuse(const hal::ImuSample& s) noexcept;
  void fuse(const hal::LaserScan& s) noexcept;
  void fuse(const hal::DetectionBatch& s) noexcept;
  void noteTime(TimePoint t, std::size_t input) noexcept;
  /// False when no version could be published this time (see SharedSnapshots).
  bool publishSnapshot() noexcept;

  hal::Clock& clock_;
  FusionInputs inputs_;
  hal::Doorbell& doorbell_;
  SharedSnapshots<FusionSnapshot>& snapshots_;
  TrajectoryLog& trajectory_;
  bool real_time_;
  Duration max_latency_;
  Duration snapshot_period_;
  Duration trajectory_period_;
  TimePoint next_snapshot_{};
  TimePoint next_trajectory_{};

  void initialiseFilter(TimePoint t) noexcept;
  void handOverToLoopClosure(const slam::FrontEndResult& r, double time_s) noexcept;
  void applyLocalization(const slam::FrontEndResult& r, double time_s) noexcept;
  void checkMotionConsistency(const slam::FrontEndResult& r, double time_s) noexcept;
  /// Silence of each motion input, by sample time (see FusionSnapshot).
  void noteInputHealth(TimePoint t, std::size_t input) noexcept;

  DiffDriveOdometry odometry_;
  SlamConfig slam_config_;
  std::unique_ptr<slam::ScanMatchingFrontEnd> front_end_;
  std::unique_ptr<state::RobotStateEkf> ekf_;
  LoopClosureWorker* loop_closure_{nullptr};
  /// No scan for this long (five scan periods, at least 0.5 s): dead reckoning.
  double no_scan_timeout_s_{0.5};
  std::optional<TimePoint> last_scan_time_;
  /// Per motion input: no sample for this long while the others go on is silence.
  std::array<double, 3> silence_after_s_{0.5, 0.5, 0.5};
  std::array<std::optional<TimePoint>, 3> last_input_time_{};
  FusionSnapshot::Localization localization_before_gap_{FusionSnapshot::Localization::kInitializing};
  Pose2D correction_{};  ///< global = correction_ * front-end (EKF) frame
  /// The nodes the loop-closure worker took, which the world model anchors
  /// what it sees to.
  NodeAnchors anchors_;
  std::uint64_t reanchored_version_{0};
  /// Loop closure moved the map: the objects move with their nodes.
  void reanchorWorldModel() noexcept;
  Pose2D start_pose_{};
  std::vector<Eigen::Vector2d> scan_points_;
  bool filter_started_{false};
  std::optional<Pose2D> last_wheel_pose_;
  TimePoint last_wheel_time_{};
  double wheel_speed_sigma_{0.05};
  double wheel_yaw_rate_sigma_{0.05};
  static constexpr std::uint32_t kCompassLearningSamples = 100;
  static constexpr double kCompassSigmaRad = 0.1;
  std::optional<double> compass_offset_;  ///< map yaw minus compass yaw, learnt at the start
  Eigen::Vector2d offset_sum_{Eigen::Vector2d::Zero()};
  double field_reference_ut_{0.0};
  std::uint32_t field_samples_{0};
  /// The gyro, the wheels and the scans checked against each other; a
  /// suspect input is left out of the filter (and a suspect laser out of
  /// SLAM) until it agrees again.
  state::InputConsistency consistency_;
  hal::ImuSample last_imu_{};
  bool imu_seen_{false};
  std::array<float, hal::LaserScan::kMaxBeams> last_scan_ranges_{};
  std::uint32_t last_scan_beams_{0};
  std::optional<Pose2D> last_good_match_;
  double last_good_match_time_s_{0.0};
  double gyro_turn_since_scan_{0.0}, wheel_turn_since_scan_{0.0}, wheel_distance_since_scan_{0.0};
  std::uint32_t imu_since_scan_{0}, wheels_since_scan_{0};
  /// Good matches in a row the filter's gate rejected; at this many the
  /// filter is re-anchored on the match (a quarter of a second at 40 Hz).
  std::uint32_t slam_rejected_in_a_row_{0};
  /// Identical attitude outputs in a row while the gyro changes; at half a
  /// second of them (100 Hz) the attitude is frozen and not used.
  std::uint32_t attitude_frozen_run_{0};
  static constexpr std::uint32_t kFrozenAttitudeSamples = 50;
  static constexpr std::uint32_t kRejectionsBeforeReanchor = 10;
  /// The published poses of the last seconds, which detections are placed from.
  state::PoseHistory pose_history_;
  /// The world model, fed from the detection batches (null when disabled).
  std::unique_ptr<WorldModelFeed> world_model_;
  void publishWorldModel() noexcept;
  /// From a detection frame's time to the snapshot that shows the objects
  /// it changed (what a socket request then reads), less the detector's own
  /// time; and the detector's time itself. Measured only with real-time
  /// merging: a lockstep simulation delays placement on purpose.
  LatencyHistogram update_latency_;
  LatencyHistogram detector_time_;
  bool update_pending_{false};
  TimePoint pending_frame_time_{};
  double pending_processing_s_{0.0};
  OperatorRequests operator_requests_;
  /// Crash safety: each change to an object goes to the journal, found by
  /// comparing the model with what was last handed over (both by id).
  WorldModelJournal* journal_{nullptr};
  std::vector<worldmodel::WorldObject> journaled_;
  std::uint64_t journal_base_version_{0};  ///< the restored model's version: journal versions go on from it
  bool journal_resync_needed_{false};
  void journalChanges() noexcept;
  /// Applies the operator's waiting verdicts; true when there were any.
  bool serveOperator() noexcept;
  FusionSnapshot state_{};  ///< the fusion thread's working copy
  std::atomic<std::uint64_t> iterations_{0};
  std::atomic<bool> mission_complete_{false};
  OwnerPause map_pause_;  ///< readers of the map (saves) park the thread
};

}  // namespace usard::daemon
