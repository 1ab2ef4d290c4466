#pragma once

#include <array>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <mutex>
#include <optional>

#include <vector>

#include "usard/core/pose.hpp"
#include "usard/core/time.hpp"
#include "usard/core/worldmodel/object_class.hpp"
#include "usard/core/worldmodel/world_model.hpp"

namespace usard::daemon {

/// One object of the world model (a victim or a hazmat sign) as the
/// operator sees it.
struct ObjectSummary {
  std::uint32_t id{0};
  worldmodel::ObjectClass object_class{worldmodel::ObjectClass::kVictim};
  worldmodel::ObjectState state{worldmodel::ObjectState::kPending};
  double x_m{0}, y_m{0}, z_m{0};  ///< map frame
  /// Position covariance: xx, xy, xz, yy, yz, zz [m^2].
  std::array<double, 6> covariance{};
  double confidence{0};  ///< pi, the label confidence
  std::array<std::uint32_t, worldmodel::kSensors> hits{};
  std::array<std::uint32_t, worldmodel::kSensors> misses{};
  double first_seen_s{0}, last_update_s{0};
  std::array<char, 32> label{};  ///< hazmat signs: the best label; empty for none
};

/// A vector whose copies keep the source's reserved capacity: copying a
/// snapshot into a slot that already holds as many objects allocates
/// nothing (std::vector's copy would shrink the capacity to the size).
template <typename T>
class ReservedVector {
 public:
  ReservedVector() = default;
  ReservedVector(const ReservedVector& other) {
    items_.reserve(other.items_.capacity());
    items_.assign(other.items_.begin(), other.items_.end());
  }
  ReservedVector& operator=(const ReservedVector& other) {
    if (this == &other) return *this;
    if (items_.capacity() < other.items_.capacity()) items_.reserve(other.items_.capacity());
    items_.assign(other.items_.begin(), other.items_.end());
    return *this;
  }
  ReservedVector(ReservedVector&&) noexcept = default;
  ReservedVector& operator=(ReservedVector&&) noexcept = default;
  ~ReservedVector() = default;

  void reserve(std::size_t n) { items_.reserve(n); }
  void clear() noexcept { items_.clear(); }
  /// Adds `item`; true when that outgrew the reservation (an allocation,
  /// which the caller counts: nothing is ever left out).
  bool push(const T& item) {
    const bool grows = items_.size() == items_.capacity();
    items_.push_back(item);
    return grows;
  }
  [[nodiscard]] std::size_t size() const noexcept { return items_.size(); }
  [[nodiscard]] std::size_t capacity() const noexcept { return items_.capacity(); }
  [[nodiscard]] bool empty() const noexcept { return items_.empty(); }
  const T& operator[](std::size_t i) const noexcept { return items_[i]; }
  [[nodiscard]] auto begin() const noexcept { return items_.begin(); }
  [[nodiscard]] auto end() const noexcept { return items_.end(); }

 private:
  std::vector<T> items_;
};

/// Everything the fusion thread tells the rest of the process, as of one
/// moment. Published as immutable versions (SharedSnapshots); its object
/// lists are reserved once (kReservedObjects) and never truncated.
struct FusionSnapshot {
  /// Room for this many objects of each class before a list must grow
  /// (allocate, in the fusion thread; counted in object_list_growths).
  static constexpr std::size_t kReservedObjects = 1024;

  TimePoint fused_until{};  ///< sample time of the newest sample fused
  std::uint64_t loop_iterations{0};
  std::uint64_t laser_scans{0};
  std::uint64_t imu_samples{0};
  std::uint64_t wheel_samples{0};
  std::uint64_t detection_batches{0};
  std::uint64_t late_samples{0};                 ///< real mode: arrived after newer samples were fused
  std::array<std::uint64_t, 4> late_by_input{};  ///< the same, by kFusionInputNames
  double worst_lateness_ms{0.0};                 ///< how far behind fused_until the latest-arriving one was

  PoseWithCovariance2D pose;  ///< robot pose in the map frame
  double distance_travelled_m{0};
  double roll_rad{0}, pitch_rad{0};  ///< from the IMU
  double compass_heading_rad{0};     ///< from the magnetometer, clockwise from magnetic north
  float nearest_obstacle_m{0};       ///< in the latest scan
  std::uint32_t latest_scan_valid_beams{0};
  std::uint32_t latest_hotspots{0};
  std::uint64_t hotspots_seen{0};
  std::uint32_t latest_people{0};  ///< people in the latest visual frame (after NMS)
  std::uint64_t people_seen{0};
  /// Detections placed from the pose at their frame's time; without one (the
  /// frame is older than the pose history, or far newer than its newest
  /// pose); found but not carried by their batch (more than it holds).
  std::uint64_t detections_placed{0};
  std::uint64_t detections_unplaced{0};
  std::uint64_t detections_overflow{0};

  /// The world model: every object, by class, and how the detections fared.
  ReservedVector<ObjectSummary> victims;
  ReservedVector<ObjectSummary> hazmats;
  std::uint64_t object_list_growths{0};  ///< a list outgrew its reservation (an allocation)
  std::uint64_t world_model_version{0};
  std::uint64_t world_model_frames{0};
  std::uint64_t world_model_hypotheses{0};
  std::uint64_t hypotheses_laser_distance{0}, hypotheses_box_distance{0}, hypotheses_bearing_only{0};
  std::array<std::uint64_t, worldmodel::kHypothesisOutcomes>
      hypothesis_outcomes{};  ///< by worldmodel::HypothesisOutcome
  std::uint64_t world_model_merges{0};
  std::uint64_t world_model_reanchors{0};        ///< loop-closure corrections the objects moved with
  std::uint64_t world_model_restored{0};         ///< objects a restart found in the state folder
  std::uint64_t world_model_journal_version{0};  ///< this version's number in the journal
  /// Frame time to the snapshot showing its update, less the detector's time
  /// (real-time merging only; NaN before the first).
  double update_latency_p50_ms{NAN}, update_latency_p99_ms{NAN}, update_latency_max_ms{NAN};
  std::uint64_t update_latency_samples{0};
  double detector_time_p50_ms{NAN}, detector_time_p99_ms{NAN};

  /// A snapshot whose object lists are reserved (the initial version).
  static FusionSnapshot reserved() {
    FusionSnapshot s;
    s.victims.reserve(kReservedObjects);
    s.hazmats.reserve(kReservedObjects);
    return s;
  }

  /// SLAM: the last scan match and the map.
  /// kDeadReckoning: the filter runs on the IMU and the wheels alone because
  /// no scan has come for a while (scan_age_s says how long).
  enum class Localization : std::uint8_t { kOff, kInitializing, kTracking, kRelocalizing, kLost, kDeadReckoning };
  Localization localization{Localization::kOff};
  bool localization_only{false};  ///< on a saved map, which never changes
  bool map_resumed{false};        ///< a restart maps on from the mission's saved map
  double map_relocalized_s{NAN};  ///< when the scans relocalised in it
  /// Loop closure: the correction from the front end's frame to the
  /// optimised map frame that the published pose includes.
  Pose2D loop_correction{};
  std::uint64_t loop_corrections{0};
  std::uint64_t loop_nodes_dropped{0};
  double match_score{0.0};
  std::uint64_t map_updates{0};
  std::uint64_t match_searches{0};
  std::uint64_t slam_poses_gated{0};
  /// Sample time since the last scan reached fusion [s]; negative before the first.
  double scan_age_s{-1.0};
  /// The robot-state EKF's rejections by its chi-square gate, by input:
  /// IMU attitude, wheels, compass, SLAM pose; and compass readings left out
  /// because the field's magnitude was off (iron nearby).
  std::array<std::uint64_t, 4> ekf_gated{};
  std::uint64_t compass_disturbed{0};
  /// Motion inputs fusion leaves out because they disagree with the others
  /// (state::MotionInput order: imu, wheel_encoders, laser), why, and how
  /// often each became suspect.
  std::array<bool, 3> suspect{};
  std::array<std::array<char, 80>, 3> suspect_reason{};
  std::array<std::uint64_t, 3> suspicions{};
  /// Times the filter was put back on the scan matches after rejecting a
  /// run of good ones; scans matched too poorly to go into the map.
  std::uint64_t filter_reanchors{0};
  bool attitude_frozen{false};  ///< the IMU's roll and pitch have not changed for 0.5 s: not used
  std::uint64_t unconfirmed_scans{0};
  /// By sample time, per motion input (the same order): when it first fell
  /// silent (no sample for five periods, at least 0.5 s, while the others
  /// went on) and when it last came back; when it first became suspect and
  /// when it was last trusted again. NaN: never.
  std::array<double, 3> first_silent_s{NAN, NAN, NAN};
  std::array<double, 3> resumed_s{NAN, NAN, NAN};
  std::array<bool, 3> silent{};
  std::array<double, 3> first_suspect_s{NAN, NAN, NAN};
  std::array<double, 3> trusted_again_s{NAN, NAN, NAN};
  double map_width_m{0.0}, map_height_m{0.0};
  double map_known_m2{0.0};
  double front_end_ms_last{0.0};
  /// The EKF's velocities and gyro bias.
  double forward_speed_m_s{0.0};
  double yaw_rate_rad_s{0.0};
  double gyro_bias_z_rad_s{0.0};

  bool mission_complete{false};
  std::int32_t blocking_stream{-1};  ///< the input fusion is waiting for, -1 for none
};

/// Hands the latest snapshot from the fusion thread to readers. The writer
/// never waits: if a reader holds the lock it skips this publication and the
/// next one goes through (ArduPilot's take_nonblocking pattern). Readers
/// copy out under the lock and so always see a whole snapshot.
template <typename T>
class SnapshotMailbox {
 public:
  /// Writer (the one owning thread). Returns false when skipped.
  bool tryPublish(const T& value) noexcept {
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock()) return false;
    value_ = value;
    version_.fetch_add(1, std::memory_order_relaxed);  // relaxed: ordered by the mutex
    return true;
  }
  /// Readers: a copy of the latest publication.
  void read(T& out) const {
    std::lock_guard lock(mutex_);
    out = value_;
  }
  std::uint64_t version() const noexcept { return version_.load(std::memory_order_relaxed); }

 private:
  mutable std::mutex mutex_;
  T value_{};
  std::atomic<std::uint64_t> version_{0};
};

}  // namespace usard::daemon
