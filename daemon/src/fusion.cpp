#include "usard/daemon/fusion.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <thread>

#include "usard/core/time_ordered_merge.hpp"
#include "usard/core/worldmodel/grid_map_query.hpp"

namespace usard::daemon {
namespace {
constexpr auto kFusionIdleWait = std::chrono::milliseconds(20);
/// A simulation fuses each detection batch this long after its frame, in
/// lockstep with the other inputs (so that the same seed gives the same
/// world model): the poses on both sides of the frame's time are then known.
constexpr auto kSimulatedPlacementDelay = std::chrono::milliseconds(50);
/// How far past the newest pose a detection is still placed from it (a
/// real robot whose motion inputs are silent for a moment).
constexpr double kMaxPoseExtrapolationS = 0.25;
/// Samples fused between two looks at the snapshot clock when busy.
constexpr int kBatch = 64;
}  // namespace

Fusion::Fusion(const DaemonConfig& config, hal::Clock& clock, FusionInputs inputs, hal::Doorbell& doorbell,
               SharedSnapshots<FusionSnapshot>& snapshots, TrajectoryLog& trajectory, LoopClosureWorker* loop_closure)
    : clock_(clock),
      inputs_(inputs),
      doorbell_(doorbell),
      snapshots_(snapshots),
      trajectory_(trajectory),
      real_time_(!clock.isSimulated() || config.simulation.real_time_merge),
      max_latency_(durationFromSeconds(config.fusion.max_sensor_latency_s)),
      snapshot_period_(durationFromSeconds(1.0 / config.fusion.snapshot_rate_hz)),
      trajectory_period_(durationFromSeconds(1.0 / config.outputs.trajectory_rate_hz)),
      odometry_(config.diffDrive()),
      slam_config_(config.slam),
      loop_closure_(loop_closure),
      no_scan_timeout_s_(std::max(0.5, 5.0 / std::max(config.laser.rate_hz, 1e-3))),
      silence_after_s_{std::max(0.5, 5.0 / std::max(config.imu.rate_hz, 1e-3)),
                       std::max(0.5, 5.0 / std::max(config.wheel_encoders.rate_hz, 1e-3)), no_scan_timeout_s_} {
  state_ = FusionSnapshot::reserved();
  if (config.world_model.enabled) {
    WorldModelFeedOptions o;
    o.person_box_height_m = config.world_model.person_box_height_m;
    o.visual_detection_range_m = config.world_model.visual_detection_range_m;
    o.thermal_detection_range_m = config.world_model.thermal_detection_range_m;
    o.max_hotter_border_share = config.world_model.thermal_max_hotter_border_share;
    o.use_visual = config.world_model.use_visual;
    o.use_thermal = config.world_model.use_thermal;
    for (auto& sensor : o.model.sensors) sensor.negative_evidence = config.world_model.negative_evidence;
    o.model.triangulation.enabled = config.world_model.triangulation;
    o.model.sensors[static_cast<std::size_t>(worldmodel::Sensor::kVisual)].miss_probability =
        config.world_model.visual_miss_probability;
    o.model.sensors[static_cast<std::size_t>(worldmodel::Sensor::kThermal)].miss_probability =
        config.world_model.thermal_miss_probability;
    o.model.reserve_objects = FusionSnapshot::kReservedObjects;
    world_model_ = std::make_unique<WorldModelFeed>(*config.robot, o);
  }
  wheel_speed_sigma_ = config.fusion.wheel_speed_sigma_m_s;
  wheel_yaw_rate_sigma_ = config.fusion.wheel_yaw_rate_sigma_rad_s;
  if (config.slam.enabled) {
    slam::FrontEndOptions o;
    o.grid.resolution_m = config.slam.resolution_m;
    o.levels = config.slam.levels;
    o.update_distance_m = config.slam.update_distance_m;
    o.update_angle_rad = config.slam.update_angle_deg * std::numbers::pi / 180.0;
    o.laser_in_robot = config.laserInRobot();
    if (loop_closure_ != nullptr) {
      o.submap_scans = config.slam.submap_scans;
      o.matching_scans = config.slam.matching_scans;
    }
    o.lost_score = config.slam.localization_min_fit;
    // Only a pose the match confirms goes into the map.
    o.min_insert_score = config.slam.min_match_score;
    front_end_ = std::make_unique<slam::ScanMatchingFrontEnd>(o);
    if (config.slam.localization_only && config.slam.map) {
      start_pose_ = {config.slam.start_x_m, config.slam.start_y_m,
                     config.slam.start_yaw_deg * std::numbers::pi / 180.0};
      front_end_->useFixedMap(*config.slam.map, start_pose_);
      state_.localization_only = true;
      loop_closure_ = nullptr;
    }
    state::EkfOptions ekf;
    // Mapping: the map frame is the robot's first pose, known exactly.
    // Localisation: the start pose is a guess, relocalised before it is used.
    ekf.initial_position_sigma = 1e-3;
    ekf.initial_yaw_sigma = 1e-3;
    // The gyro's white noise is the device's own (its datasheet, or the
    // simulator's setting).
    ekf.gyro_noise = std::max(config.imu.gyro_noise_rad_s, 1e-4);
    ekf.compass_bias_sigma = config.fusion.compass_bias_deg * std::numbers::pi / 180.0;
    ekf.compass_bias_time_s = config.fusion.compass_bias_time_s;
    ekf_ = std::make_unique<state::RobotStateEkf>(ekf);
    scan_points_.reserve(hal::LaserScan::kMaxBeams);
    state_.localization = FusionSnapshot::Localization::kInitializing;
  }
}

void Fusion::initialiseFilter(TimePoint t) noexcept {
  if (filter_started_ || !ekf_) return;
  ekf_->reset(toSeconds(t), start_pose_.x, start_pose_.y, start_pose_.yaw);
  filter_started_ = true;
}

std::optional<slam::LogOddsGrid> Fusion::copyMap(std::chrono::milliseconds timeout) {
  if (!front_end_) return std::nullopt;
  std::optional<slam::LogOddsGrid> copy;
  (void)map_pause_.whilePaused([&] { copy.emplace(front_end_->map(0)); }, timeout, &doorbell_);
  return copy;
}

void Fusion::run(const std::stop_token& stop) noexcept {
  map_pause_.setRunning(true);
  while (!stop.stop_requested()) {
    // A reader copying the map parks the thread here, between samples.
    map_pause_.safePoint();
    iterations_.fetch_add(1, std::memory_order_relaxed);
    const std::uint32_t ticket = doorbell_.ticket();
    if (serveOperator()) publishSnapshot();
    int fused = 0;
    // An object's update goes out at once, not at the next snapshot period.
    while (fused < kBatch && !update_pending_) {
      std::array<MergeSource, 4> views{inputs_.wheels.mergeView(), inputs_.imu.mergeView(), inputs_.laser.mergeView(),
                                       inputs_.detections.mergeView()};
      MergeSource& detections = views[kDetectionInput];
      if (real_time_) {
        // A real sensor that is late (or gone) must not hold up the others
        // for longer than its latency bound.
        const TimePoint now = clock_.now();
        for (std::size_t i = 0; i < kDetectionInput; ++i) {
          views[i].watermark = std::max(views[i].watermark, now - max_latency_);
        }
        // The detections never hold the pose back. A batch goes once the
        // motion inputs have passed its frame's time, so that the pose
        // history holds the pose the frame was taken from.
        detections.watermark = TimePoint::max();
      } else {
        if (detections.head) *detections.head += kSimulatedPlacementDelay;
        detections.watermark += kSimulatedPlacementDelay;
      }
      std::size_t blocker = std::numeric_limits<std::size_t>::max();
      const auto next = selectNextSource(views, &blocker);
      state_.blocking_stream =
          next || blocker == std::numeric_limits<std::size_t>::max() ? -1 : static_cast<int>(blocker);
      if (!next) {
        const bool all_done =
            std::all_of(views.begin(), views.end(), [](const MergeSource& v) { return v.finished && !v.head; });
        if (all_done && !mission_complete_.load(std::memory_order_relaxed)) {
          state_.mission_complete = true;
          // Readers hold a version for microseconds: the last one goes out
          // before the flag does.
          for (int tries = 0; tries < 10'000 && !publishSnapshot(); ++tries) std::this_thread::yield();
          // release: the final snapshot is published before anyone sees the flag.
          mission_complete_.store(true, std::memory_order_release);
        }
        break;
      }
      dispatch(*next);
      ++fused;
    }
    if (state_.fused_until >= next_snapshot_ || fused == 0 || update_pending_) publishSnapshot();
    if (fused == 0) doorbell_.waitFor(ticket, kFusionIdleWait);
  }
  map_pause_.setRunning(false);
}

namespace {
template <typename Msg, typename Fuse>
void fuseFront(hal::SensorStream<Msg>& stream, Fuse&& fuse) noexcept {
  if (Msg* msg = stream.ring.front()) {  // the merger saw a head, so it is there
    fuse(*msg);
    stream.ring.pop();
  }
}
}  // namespace

void Fusion::dispatch(std::size_t source) noexcept {
  auto into = [this](const auto& msg) { fuse(msg); };
  switch (source) {
    case kWheelInput: fuseFront(inputs_.wheels, into); break;
    case kImuInput: fuseFront(inputs_.imu, into); break;
    case kLaserInput: fuseFront(inputs_.laser, into); break;
    default: fuseFront(inputs_.detections, into); break;
  }
}

void Fusion::noteTime(TimePoint t, std::size_t input) noexcept {
  if (t < state_.fused_until) {
    ++state_.late_samples;
    ++state_.late_by_input[input];
    state_.worst_lateness_ms = std::max(state_.worst_lateness_ms, toSeconds(state_.fused_until - t) * 1e3);
    return;
  }
  state_.fused_until = t;
  clock_.advanceTo(t);  // a free-running simulation's notion of now
  if (ekf_ && filter_started_) {
    // The EKF's estimate is the robot's pose in the front end's frame; loop
    // closure's correction takes it to the optimised map frame, rotating the
    // covariance over (x, y, yaw) with it.
    const auto& x = ekf_->state();
    state_.pose.pose = slam::compose(correction_, {x[state::kX], x[state::kY], normalizeAngle(x[state::kYaw])});
    const int idx[3] = {state::kX, state::kY, state::kYaw};
    Eigen::Matrix3d local;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) local(i, j) = ekf_->covariance()(idx[i], idx[j]);
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    rotation.topLeftCorner<2, 2>() << std::cos(correction_.yaw), -std::sin(correction_.yaw), std::sin(correction_.yaw),
        std::cos(correction_.yaw);
    state_.pose.covariance = rotation * local * rotation.transpose();
    state_.forward_speed_m_s = x[state::kVx];
    state_.yaw_rate_rad_s = x[state::kWz];
    state_.gyro_bias_z_rad_s = x[state::kBz];
    state_.slam_poses_gated = ekf_->counters(state::MeasurementKind::kSlamPose).gated;
    for (std::size_t k = 0; k < state_.ekf_gated.size(); ++k) {
      state_.ekf_gated[k] = ekf_->counters(static_cast<state::MeasurementKind>(k)).gated;
    }
    state_.compass_disturbed = ekf_->counters(state::MeasurementKind::kCompass).disturbed;
  }
  // The world model places hypotheses only from poses that are not guesses.
  if (state_.localization != FusionSnapshot::Localization::kRelocalizing) pose_history_.add(toSeconds(t), state_.pose);
  noteInputHealth(t, input);
  for (std::size_t i = 0; i < state::kMotionInputs; ++i) {
    const auto motion = static_cast<state::MotionInput>(i);
    const bool suspect = consistency_.suspect(motion);
    if (suspect && !state_.suspect[i] && std::isnan(state_.first_suspect_s[i])) {
      state_.first_suspect_s[i] = toSeconds(state_.fused_until);
    }
    if (!suspect && state_.suspect[i]) state_.trusted_again_s[i] = toSeconds(state_.fused_until);
    state_.suspect[i] = suspect;
    state_.suspicions[i] = consistency_.suspicions(motion);
    const std::string_view why = consistency_.reason(motion);
    const std::size_t n = std::min(why.size(), state_.suspect_reason[i].size() - 1);
    std::copy_n(why.data(), n, state_.suspect_reason[i].data());
    state_.suspect_reason[i][n] = '\0';
  }
  if (front_end_) state_.unconfirmed_scans = front_end_->unconfirmedScans();
  if (last_scan_time_) {
    state_.scan_age_s = toSeconds(state_.fused_until - *last_scan_time_);
    // The filter goes on with the IMU and the wheels; it is not tracking
    // the map while no scan comes.
    if (front_end_ && state_.scan_age_s > no_scan_timeout_s_ &&
        state_.localization != FusionSnapshot::Localization::kDeadReckoning) {
      localization_before_gap_ = state_.localization;
      state_.localization = FusionSnapshot::Localization::kDeadReckoning;
    }
  }
  if (t >= next_trajectory_) {
    (void)trajectory_.append({t, state_.pose.pose, state_.pose.covariance});
    next_trajectory_ = t + trajectory_period_;
  }
}

void Fusion::noteInputHealth(TimePoint t, std::size_t input) noexcept {
  // Fusion input order (wheels, imu, laser) to motion-input order (imu, wheels, laser).
  static constexpr std::array<int, 4> kMotion{1, 0, 2, -1};
  const int self = kMotion[input];
  if (self < 0) return;
  const auto i = static_cast<std::size_t>(self);
  if (state_.silent[i]) {
    state_.silent[i] = false;
    state_.resumed_s[i] = toSeconds(t);
  }
  last_input_time_[i] = t;
  for (std::size_t j = 0; j < last_input_time_.size(); ++j) {
    if (j == i || !last_input_time_[j] || state_.silent[j]) continue;
    if (toSeconds(t - *last_input_time_[j]) > silence_after_s_[j]) {
      state_.silent[j] = true;
      if (std::isnan(state_.first_silent_s[j])) state_.first_silent_s[j] = toSeconds(t);
    }
  }
}

void Fusion::fuse(const hal::WheelEncoderSample& s) noexcept {
  odometry_.update(s.left_ticks, s.right_ticks);
  const PoseWithCovariance2D odom = odometry_.estimate();
  if (!ekf_) state_.pose = odom;
  state_.distance_travelled_m = odometry_.distanceTravelledM();
  if (ekf_) {
    initialiseFilter(s.header.sample_time);
    // Wheel odometry enters as velocities (robot_localization's convention).
    const double dt = last_wheel_pose_ ? toSeconds(s.header.sample_time - last_wheel_time_) : 0.0;
    if (last_wheel_pose_ && dt > 1e-4 && dt < 1.0) {
      const Pose2D d = slam::between(*last_wheel_pose_, odom.pose);
      wheel_turn_since_scan_ += d.yaw;
      wheel_distance_since_scan_ += std::hypot(d.x, d.y);
      ++wheels_since_scan_;
      // Wheels that slip, or are stuck, would drag the filter off the scans.
      if (!consistency_.suspect(state::MotionInput::kWheels)) {
        ekf_->addWheels(toSeconds(s.header.sample_time), d.x / dt, d.yaw / dt, wheel_speed_sigma_,
                        wheel_yaw_rate_sigma_);
      }
    }
    last_wheel_pose_ = odom.pose;
    last_wheel_time_ = s.header.sample_time;
  }
  ++state_.wheel_samples;
  noteTime(s.header.sample_time, kWheelInput);
}

void Fusion::fuse(const hal::ImuSample& s) noexcept {
  if (s.has_orientation) {
    const auto& q = s.orientation_wxyz;  // w, x, y, z
    state_.roll_rad = std::atan2(2.0 * (q[0] * q[1] + q[2] * q[3]), 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]));
    state_.pitch_rad = std::asin(std::clamp(2.0 * (q[0] * q[2] - q[3] * q[1]), -1.0, 1.0));
  }
  double yaw_from_east = 0.0;
  if (s.has_magnetic_field) {
    // Level body frame (x forward, y left) in ENU: the field's body components
    // give the yaw from east; the compass heading runs clockwise from north.
    yaw_from_east = std::atan2(s.magnetic_field_ut[0], s.magnetic_field_ut[1]);
    state_.compass_heading_rad = normalizeAngle(std::numbers::pi / 2.0 - yaw_from_east);
  }
  if (ekf_) {
    initialiseFilter(s.header.sample_time);
    const double t = toSeconds(s.header.sample_time);
    const Eigen::Vector3d gyro{s.angular_velocity_rad_s[0], s.angular_velocity_rad_s[1], s.angular_velocity_rad_s[2]};
    // A real IMU's samples always differ in their last bits.
    const auto same = [](const auto& a, const auto& b) { return std::memcmp(a.data(), b.data(), sizeof a) == 0; };
    const bool identical = imu_seen_ && same(s.angular_velocity_rad_s, last_imu_.angular_velocity_rad_s) &&
                           same(s.orientation_wxyz, last_imu_.orientation_wxyz) &&
                           same(s.magnetic_field_ut, last_imu_.magnetic_field_ut);
    consistency_.noteIdentical(state::MotionInput::kGyro, identical);
    // The gyro's turn since the last scan, for the consistency check: the
    // reading less the filter's bias, held over the interval it starts.
    if (imu_seen_) {
      const double dt = toSeconds(s.header.sample_time - last_imu_.header.sample_time);
      if (dt > 0.0 && dt < 0.2) {
        gyro_turn_since_scan_ += (last_imu_.angular_velocity_rad_s[2] - ekf_->state()[state::kBz]) * dt;
        ++imu_since_scan_;
      }
    }
    const bool imu_seen_before = imu_seen_;
    const auto previous_orientation = last_imu_.orientation_wxyz;
    last_imu_ = s;
    imu_seen_ = true;
    // A suspect IMU is left out: the filter turns on the wheels and the
    // scans (its gyro times out after gyro_timeout_s), and its attitude and
    // compass are not used either.
    if (consistency_.suspect(state::MotionInput::kGyro)) {
      ++state_.imu_samples;
      noteTime(s.header.sample_time, kImuInput);
      return;
    }
    // An attitude output that freezes while the gyro goes on is not used:
    // its update is made negligible (sigma 1000 rad) rather than trusted.
    const bool attitude_same = s.has_orientation && imu_seen_before && same(s.orientation_wxyz, previous_orientation);
    attitude_frozen_run_ = attitude_same ? attitude_frozen_run_ + 1 : 0;
    const bool attitude_frozen = attitude_frozen_run_ >= kFrozenAttitudeSamples;
    state_.attitude_frozen = attitude_frozen;
    ekf_->addImu(t, gyro, state_.roll_rad, state_.pitch_rad, attitude_frozen ? 1e3 : 0.02);
    if (s.has_magnetic_field) {
      const double field = std::hypot(s.magnetic_field_ut[0], s.magnetic_field_ut[1], s.magnetic_field_ut[2]);
      // The map frame starts at the robot's first pose. The compass's offset
      // to it, and the field's usual magnitude, are learnt over the first
      // kCompassLearningSamples readings: the offset against the filter's
      // own yaw (the gyro's, a second after the start), as a circular mean.
      // Taken from one reading, its noise (about 0.025 rad here) stays in
      // every later update as a bias the filter does not know about.
      const auto& x = ekf_->state();
      if (field_samples_ < kCompassLearningSamples) {
        ++field_samples_;
        field_reference_ut_ += (field - field_reference_ut_) / field_samples_;
        const double offset = x[state::kYaw] - yaw_from_east;
        offset_sum_ += Eigen::Vector2d(std::cos(offset), std::sin(offset));
        if (field_samples_ == kCompassLearningSamples) compass_offset_ = std::atan2(offset_sum_.y(), offset_sum_.x());
      }
      if (compass_offset_) {
        const double ratio = field_reference_ut_ > 0.0 ? field / field_reference_ut_ : 1.0;
        ekf_->addCompass(t, normalizeAngle(yaw_from_east + *compass_offset_), kCompassSigmaRad, ratio);
      }
    }
  }
  ++state_.imu_samples;
  noteTime(s.header.sample_time, kImuInput);
}

void Fusion::fuse(const hal::LaserScan& s) noexcept {
  float nearest = std::numeric_limits<float>::infinity();
  std::uint32_t valid = 0;
  for (std::uint32_t i = 0; i < s.beam_count; ++i) {
    const float r = s.ranges[i];
    if (!std::isfinite(r)) continue;
    ++valid;
    nearest = std::min(nearest, r);
  }
  state_.nearest_obstacle_m = nearest;
  state_.latest_scan_valid_beams = valid;
  if (!last_scan_time_ || s.header.sample_time > *last_scan_time_) last_scan_time_ = s.header.sample_time;
  if (state_.localization == FusionSnapshot::Localization::kDeadReckoning) {
    state_.localization = localization_before_gap_;  // this scan's match decides below
  }
  // A robot with a laser alone (a scan-only recording) starts its filter on
  // the first scan; with wheels or an IMU, their first sample comes first.
  initialiseFilter(s.header.sample_time);
  if (front_end_) {
    // Bit for bit (NaN beams included).
    const bool identical = last_scan_beams_ == s.beam_count && s.beam_count > 0 &&
                           std::memcmp(s.ranges.data(), last_scan_ranges_.data(), s.beam_count * sizeof(float)) == 0;
    consistency_.noteIdentical(state::MotionInput::kLaser, identical);
    std::copy(s.ranges.begin(), s.ranges.begin() + s.beam_count, last_scan_ranges_.begin());
    last_scan_beams_ = s.beam_count;
  }
  // A laser that repeats its scan would hold the pose still and draw the
  // walls where they were: it is left out until its scans change again.
  const bool laser_trusted = !consistency_.suspect(state::MotionInput::kLaser);
  // The world model's laser distances come from trusted scans only.
  if (world_model_ && laser_trusted) world_model_->addScan(s);
  if (front_end_ && filter_started_ && laser_trusted) {
    const auto start = std::chrono::steady_clock::now();
    slam::rangesToPoints({s.ranges.data(), s.beam_count}, s.angle_min_rad, s.angle_increment_rad,
                         std::max(0.05, static_cast<double>(s.range_min_m)), s.range_max_m,
                         front_end_->options().laser_in_robot, scan_points_);
    const auto& x = ekf_->state();
    const Pose2D prediction{x[state::kX], x[state::kY], normalizeAngle(x[state::kYaw])};
    const bool resuming = front_end_->resuming();
    const slam::FrontEndResult r = front_end_->addScan(scan_points_, prediction);
    state_.match_score = r.score;
    if (front_end_->localizationOnly() || resuming) {
      applyLocalization(r, toSeconds(s.header.sample_time));
      if (resuming && !front_end_->resuming()) state_.map_relocalized_s = toSeconds(s.header.sample_time);
    } else if (r.matched && r.score >= slam_config_.min_match_score && state_.wheel_samples == 0 &&
               state_.imu_samples == 0) {
      // Scan-only (a laser alone, as in many public bags): nothing predicts
      // the motion, so the filter cannot carry the yaw between scans and
      // would gate every turn out. The match is the pose, and the next
      // scan is matched from it (hector_slam's scan-only mode).
      ekf_->reset(toSeconds(s.header.sample_time), r.pose.pose.x, r.pose.pose.y, r.pose.pose.yaw);
      state_.localization = FusionSnapshot::Localization::kTracking;
    } else if (r.matched && r.score >= slam_config_.min_match_score) {
      // The match's covariance, with a floor: neighbouring scans share map
      // cells, so the residuals are not independent and sigma^2 H^-1 is
      // optimistic.
      Eigen::Matrix3d c = r.pose.covariance;
      c(0, 0) = std::max(c(0, 0), 0.02 * 0.02);
      c(1, 1) = std::max(c(1, 1), 0.02 * 0.02);
      c(2, 2) = std::max(c(2, 2), 0.01 * 0.01);
      const double t = toSeconds(s.header.sample_time);
      const std::uint64_t gated_before = ekf_->counters(state::MeasurementKind::kSlamPose).gated;
      ekf_->addSlamPose(t, r.pose.pose.x, r.pose.pose.y, r.pose.pose.yaw, c);
      checkMotionConsistency(r, t);
      // Good matches the filter keeps rejecting: a dead-reckoning input led
      // it astray faster than its covariance admits. Put it back on the scans.
      if (ekf_->counters(state::MeasurementKind::kSlamPose).gated > gated_before) {
        if (++slam_rejected_in_a_row_ >= kRejectionsBeforeReanchor) {
          ekf_->reanchor(t, r.pose.pose.x, r.pose.pose.y, r.pose.pose.yaw, c);
          ++state_.filter_reanchors;
          slam_rejected_in_a_row_ = 0;
          // The vote goes on: it compares the scans' own motion with the
          // inputs', which the re-anchoring does not change.
        }
      } else {
        slam_rejected_in_a_row_ = 0;
      }
      state_.localization = FusionSnapshot::Localization::kTracking;
    } else if (r.matched) {
      state_.localization = FusionSnapshot::Localization::kLost;
    }
    if (r.map_updated) ++state_.map_updates;
    if (loop_closure_ != nullptr) handOverToLoopClosure(r, toSeconds(s.header.sample_time));
    state_.match_searches = front_end_->searches();
    const slam::LogOddsGrid& map = front_end_->map(0);
    state_.map_width_m = map.bounds().width() * map.resolution();
    state_.map_height_m = map.bounds().height() * map.resolution();
    state_.front_end_ms_last =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  }
  ++state_.laser_scans;
  noteTime(s.header.sample_time, kLaserInput);
}

void Fusion::checkMotionConsistency(const slam::FrontEndResult& r, double time_s) noexcept {
  // Between this good match and the last one: what the scans, the gyro and
  // the wheels each say the robot did.
  if (last_good_match_) {
    const double dt = time_s - last_good_match_time_s_;
    const Pose2D d = slam::between(*last_good_match_, r.pose.pose);
    consistency_.addInterval(dt, d.yaw, std::hypot(d.x, d.y),
                             imu_since_scan_ > 0 ? std::optional<double>(gyro_turn_since_scan_) : std::nullopt,
                             wheels_since_scan_ > 0 ? std::optional<double>(wheel_turn_since_scan_) : std::nullopt,
                             wheels_since_scan_ > 0 ? std::optional<double>(wheel_distance_since_scan_) : std::nullopt);
  }
  last_good_match_ = r.pose.pose;
  last_good_match_time_s_ = time_s;
  gyro_turn_since_scan_ = wheel_turn_since_scan_ = wheel_distance_since_scan_ = 0.0;
  imu_since_scan_ = wheels_since_scan_ = 0;
}

void Fusion::applyLocalization(const slam::FrontEndResult& r, double time_s) noexcept {
  using L = FusionSnapshot::Localization;
  const L before = state_.localization;
  switch (front_end_->localizationState()) {
    case slam::LocalizationState::kTracking: state_.localization = L::kTracking; break;
    case slam::LocalizationState::kLost: state_.localization = L::kLost; break;
    // A restart's search is over: mapping on from the relocalised pose.
    case slam::LocalizationState::kMapping: state_.localization = L::kTracking; break;
    default: state_.localization = L::kRelocalizing; break;
  }
  if (!r.matched) return;
  if (before != L::kTracking) {
    // A relocalisation: the filter's pose was a guess, and the match would
    // fail its chi-square gate. Restart it at the match, so that the next
    // prediction (which confirms this match) starts there.
    ekf_->reset(time_s, r.pose.pose.x, r.pose.pose.y, r.pose.pose.yaw);
    return;
  }
  Eigen::Matrix3d c = r.pose.covariance;
  c(0, 0) = std::max(c(0, 0), 0.02 * 0.02);
  c(1, 1) = std::max(c(1, 1), 0.02 * 0.02);
  c(2, 2) = std::max(c(2, 2), 0.01 * 0.01);
  ekf_->addSlamPose(time_s, r.pose.pose.x, r.pose.pose.y, r.pose.pose.yaw, c);
}

void Fusion::handOverToLoopClosure(const slam::FrontEndResult& r, double time_s) noexcept {
  // Finished submaps first, then the node (the worker reads them in that
  // order too). A full queue drops the newest item and counts it.
  while (auto submap = front_end_->popFinishedSubmap()) (void)loop_closure_->pushSubmap(std::move(submap));
  if (r.inserted_count > 0) {
    LoopClosureNode& node = loop_closure_->scratchNode();
    fillLoopClosureNode(node, r, scan_points_, time_s);
    bool pushed = true;
    if (real_time_) {
      pushed = loop_closure_->pushNode(node);
      if (!pushed) ++state_.loop_nodes_dropped;
    } else {
      // A simulation runs in lockstep with loop closure, so that the same
      // scenario and seed give the same corrections at the same scans.
      while (!loop_closure_->pushNode(node)) std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    if (pushed) anchors_.nodePushed(node.local_pose, correction_);
    if (!real_time_) {
      while (loop_closure_->nodesProcessed() < anchors_.pushed())
        std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  }
  if (const auto c = loop_closure_->takeCorrection()) {
    correction_ = c->correction;
    state_.loop_correction = correction_;
    ++state_.loop_corrections;
    reanchorWorldModel();
  }
}

void Fusion::reanchorWorldModel() noexcept {
  if (!world_model_ || loop_closure_->optimizedNodesVersion() == reanchored_version_) return;
  reanchored_version_ = loop_closure_->optimizedNodesVersion();
  const auto nodes = loop_closure_->optimizedNodes();
  const std::vector<Pose2D>& optimized = nodes->poses;
  world_model_->model().reanchor([&](std::int64_t id) { return anchors_.poseAfter(id, optimized, correction_); });
  anchors_.corrected(optimized, correction_);
  ++state_.world_model_reanchors;
  publishWorldModel();
}

void Fusion::fuse(const hal::DetectionBatch& s) noexcept {
  // Not noteTime: a batch does not move the fused time. It is placed from
  // the pose the robot had when its frame was taken.
  const TimePoint frame_time = s.header.sample_time;
  if (frame_time < state_.fused_until - (real_time_ ? max_latency_ : Duration(kSimulatedPlacementDelay))) {
    ++state_.late_samples;
    ++state_.late_by_input[kDetectionInput];
    state_.worst_lateness_ms = std::max(state_.worst_lateness_ms, toSeconds(state_.fused_until - frame_time) * 1e3);
  }
  const std::uint32_t count = std::min<std::uint32_t>(s.count, hal::DetectionBatch::kMaxDetections);
  if (s.source == hal::DetectionBatch::Source::kThermal) {
    state_.latest_hotspots = s.found;
    state_.hotspots_seen += s.found;
  } else {
    state_.latest_people = s.found;
    state_.people_seen += s.found;
  }
  state_.detections_overflow += s.overflow();
  ++state_.detection_batches;
  // A pose that is only a guess (relocalising on a map) places nothing.
  if (state_.localization == FusionSnapshot::Localization::kRelocalizing ||
      !pose_history_.at(toSeconds(frame_time), kMaxPoseExtrapolationS)) {
    state_.detections_unplaced += count;
    return;
  }
  state_.detections_placed += count;
  if (!world_model_) return;
  // The map as the world model sees it: the front end's grid, whose frame
  // is the published (map) frame before loop closure's correction.
  std::optional<worldmodel::GridMapQuery> map;
  if (front_end_ && !front_end_->map(0).empty()) {
    map.emplace(front_end_->map(0), slam::between(correction_, Pose2D{}));
  }
  const std::uint64_t version_before = world_model_->model().version();
  (void)world_model_->addBatch(s, pose_history_, kMaxPoseExtrapolationS, map ? &*map : nullptr, anchors_.current());
  publishWorldModel();
  if (world_model_->model().version() != version_before && !update_pending_) {
    update_pending_ = true;
    pending_frame_time_ = frame_time;
    pending_processing_s_ = s.processing_time_s;
  }
}

OperatorRequests::Outcome Fusion::requestVerdict(std::uint32_t object_id, worldmodel::ObjectState verdict,
                                                 std::chrono::milliseconds timeout) {
  return operator_requests_.request(object_id, verdict, doorbell_, timeout);
}

bool Fusion::serveOperator() noexcept {
  const bool any = operator_requests_.serve([&](const VerdictRequest& r) {
    VerdictReply reply;
    reply.time_s = toSeconds(state_.fused_until);
    if (!world_model_) return reply;  // kUnknownId: there are no objects
    reply.result = world_model_->model().setVerdict(r.object_id, r.verdict);
    if (const worldmodel::WorldObject* o = world_model_->model().find(r.object_id)) reply.state = o->state;
    return reply;
  });
  if (any && world_model_) publishWorldModel();
  return any;
}

namespace {
bool sameObjectState(const worldmodel::WorldObject& a, const worldmodel::WorldObject& b) noexcept {
  return a.id == b.id && a.object_class == b.object_class && a.state == b.state && a.position == b.position &&
         a.covariance == b.covariance && a.confidence == b.confidence && a.hits == b.hits && a.misses == b.misses &&
         a.last_seen_s == b.last_seen_s && a.first_seen_s == b.first_seen_s && a.last_update_s == b.last_update_s &&
         a.label_votes == b.label_votes && a.anchor_node == b.anchor_node && a.anchor_offset == b.anchor_offset &&
         a.anchor_pose.x == b.anchor_pose.x && a.anchor_pose.y == b.anchor_pose.y &&
         a.anchor_pose.yaw == b.anchor_pose.yaw;
}
}  // namespace

void Fusion::attachJournal(WorldModelJournal* journal, const RestoredState& restored) {
  journal_ = journal;
  if (!world_model_ || journal_ == nullptr) return;
  journaled_.reserve(FusionSnapshot::kReservedObjects);
  for (worldmodel::WorldObject o : restored.objects) {
    o.anchor_node = -1;  // the nodes were the old pose graph's
    world_model_->model().restore(o);
  }
  // What is restored is in the journal's first snapshot already.
  journaled_.assign(world_model_->model().objects().begin(), world_model_->model().objects().end());
  journal_base_version_ = restored.model_version;
  state_.world_model_restored = restored.objects.size();
  publishWorldModel();
  // The thread has not started: this is still the only writer. Readers see
  // the restored objects from the first request on.
  (void)publishSnapshot();
}

void Fusion::resumeMap(const slam::LogOddsGrid& map, const Pose2D& last_pose) {
  if (!front_end_ || front_end_->localizationOnly()) return;
  const std::array<Pose2D, 2> guesses{last_pose, start_pose_};
  front_end_->resumeMapping(map, guesses);
  state_.map_resumed = true;
  state_.localization = FusionSnapshot::Localization::kRelocalizing;
  (void)publishSnapshot();
}

void Fusion::journalChanges() noexcept {
  if (journal_ == nullptr || !world_model_) return;
  const auto& objects = world_model_->model().objects();
  const std::uint64_t version = journal_base_version_ + world_model_->model().version();
  if (journal_resync_needed_) {
    // Every object again, after a clear: only when the queue has room for all.
    if (journal_->room() < objects.size() + 1) return;
    bool ok = journal_->push({JournalRecordType::kClear, version, {}});
    for (const auto& o : objects) ok = ok && journal_->push({JournalRecordType::kObject, version, o});
    if (!ok) return;
    journaled_.assign(objects.begin(), objects.end());
    journal_resync_needed_ = false;
    journal_->noteResynced();
    return;
  }
  // Both lists are sorted by id: new ids are the largest, merges only erase.
  bool ok = true;
  std::size_t i = 0, j = 0;
  while (ok && (i < objects.size() || j < journaled_.size())) {
    if (j >= journaled_.size() || (i < objects.size() && objects[i].id < journaled_[j].id)) {
      ok = journal_->push({JournalRecordType::kObject, version, objects[i++]});
    } else if (i >= objects.size() || journaled_[j].id < objects[i].id) {
      worldmodel::WorldObject gone;
      gone.id = journaled_[j++].id;
      ok = journal_->push({JournalRecordType::kRemoved, version, gone});
    } else {
      if (!sameObjectState(objects[i], journaled_[j]))
        ok = journal_->push({JournalRecordType::kObject, version, objects[i]});
      ++i;
      ++j;
    }
  }
  if (!ok) {
    // The queue is full: degraded until a full resync gets through.
    journal_resync_needed_ = true;
    journal_->noteDegraded();
    return;
  }
  journaled_.assign(objects.begin(), objects.end());
}

void Fusion::publishWorldModel() noexcept {
  const worldmodel::WorldModel& model = world_model_->model();
  const WorldModelFeedCounters& c = world_model_->counters();
  state_.world_model_frames = c.frames;
  state_.world_model_hypotheses = c.hypotheses;
  state_.hypotheses_laser_distance = c.with_laser_distance;
  state_.hypotheses_box_distance = c.with_box_distance;
  state_.hypotheses_bearing_only = c.bearing_only;
  state_.hypothesis_outcomes = c.outcomes;
  state_.world_model_merges = model.merges();
  // The object lists (and the journal) only when an object changed; a
  // resync waits for room.
  if (journal_resync_needed_) journalChanges();
  if (model.version() == state_.world_model_version) return;
  state_.world_model_version = model.version();
  state_.world_model_journal_version = journal_base_version_ + model.version();
  journalChanges();
  state_.victims.clear();
  state_.hazmats.clear();
  for (const worldmodel::WorldObject& o : model.objects()) {
    ObjectSummary s;
    s.id = o.id;
    s.object_class = o.object_class;
    s.state = o.state;
    s.x_m = o.position.x();
    s.y_m = o.position.y();
    s.z_m = o.position.z();
    s.covariance = {o.covariance(0, 0), o.covariance(0, 1), o.covariance(0, 2),
                    o.covariance(1, 1), o.covariance(1, 2), o.covariance(2, 2)};
    s.confidence = o.confidence;
    s.hits = o.hits;
    s.misses = o.misses;
    s.first_seen_s = o.first_seen_s;
    s.last_update_s = o.last_update_s;
    auto& list = o.object_class == worldmodel::ObjectClass::kVictim ? state_.victims : state_.hazmats;
    if (list.push(s)) ++state_.object_list_growths;
  }
}

bool Fusion::publishSnapshot() noexcept {
  state_.loop_iterations = iterations_.load(std::memory_order_relaxed);
  FusionSnapshot* draft = snapshots_.draft();
  if (draft == nullptr) return false;
  *draft = state_;
  if (!snapshots_.publish()) return false;
  next_snapshot_ = state_.fused_until + snapshot_period_;
  if (update_pending_) {
    update_pending_ = false;
    if (real_time_) {
      // This version is visible now; the next snapshot reports the sample.
      const double detector_ms = 1e3 * pending_processing_s_;
      update_latency_.add(1e3 * toSeconds(clock_.now() - pending_frame_time_) - detector_ms);
      detector_time_.add(detector_ms);
      state_.update_latency_p50_ms = update_latency_.quantileMs(0.5);
      state_.update_latency_p99_ms = update_latency_.quantileMs(0.99);
      state_.update_latency_max_ms = update_latency_.maxMs();
      state_.update_latency_samples = update_latency_.count();
      state_.detector_time_p50_ms = detector_time_.quantileMs(0.5);
      state_.detector_time_p99_ms = detector_time_.quantileMs(0.99);
    }
  }
  return true;
}

}  // namespace usard::daemon
