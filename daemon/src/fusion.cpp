#include "usard/daemon/fusion.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>

#include "usard/core/time_ordered_merge.hpp"

namespace usard::daemon {
namespace {
constexpr auto kIdleWait = std::chrono::milliseconds(20);
/// Samples fused between two looks at the snapshot clock when busy.
constexpr int kBatch = 64;
}  // namespace

Fusion::Fusion(const DaemonConfig& config, hal::Clock& clock, FusionInputs inputs, hal::Doorbell& doorbell,
               SnapshotMailbox<FusionSnapshot>& snapshots, TrajectoryLog& trajectory)
    : clock_(clock),
      inputs_(inputs),
      doorbell_(doorbell),
      snapshots_(snapshots),
      trajectory_(trajectory),
      real_time_(!clock.isSimulated()),
      max_latency_(durationFromSeconds(config.fusion.max_sensor_latency_s)),
      snapshot_period_(durationFromSeconds(1.0 / config.fusion.snapshot_rate_hz)),
      trajectory_period_(durationFromSeconds(1.0 / config.outputs.trajectory_rate_hz)),
      odometry_(config.diffDrive()) {}

void Fusion::run(const std::stop_token& stop) noexcept {
  while (!stop.stop_requested()) {
    iterations_.fetch_add(1, std::memory_order_relaxed);
    const std::uint32_t ticket = doorbell_.ticket();
    int fused = 0;
    while (fused < kBatch) {
      std::array<MergeSource, 4> views{inputs_.wheels.mergeView(), inputs_.imu.mergeView(), inputs_.laser.mergeView(),
                                       inputs_.detections.mergeView()};
      if (real_time_) {
        // A real sensor that is late (or gone) must not hold up the others
        // for longer than the latency bound.
        const TimePoint bound = clock_.now() - max_latency_;
        for (auto& v : views) v.watermark = std::max(v.watermark, bound);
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
          publishSnapshot();
          // release: the final snapshot is published before anyone sees the flag.
          mission_complete_.store(true, std::memory_order_release);
        }
        break;
      }
      dispatch(*next);
      ++fused;
    }
    if (state_.fused_until >= next_snapshot_ || fused == 0) publishSnapshot();
    if (fused == 0) doorbell_.waitFor(ticket, kIdleWait);
  }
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
    case 0: fuseFront(inputs_.wheels, into); break;
    case 1: fuseFront(inputs_.imu, into); break;
    case 2: fuseFront(inputs_.laser, into); break;
    default: fuseFront(inputs_.detections, into); break;
  }
}

void Fusion::noteTime(TimePoint t) noexcept {
  if (t < state_.fused_until) {
    ++state_.late_samples;
    return;
  }
  state_.fused_until = t;
  clock_.advanceTo(t);  // a free-running simulation's notion of now
  if (t >= next_trajectory_) {
    (void)trajectory_.append({t, state_.pose.pose});
    next_trajectory_ = t + trajectory_period_;
  }
}

void Fusion::fuse(const hal::WheelEncoderSample& s) noexcept {
  odometry_.update(s.left_ticks, s.right_ticks);
  state_.pose = odometry_.estimate();
  state_.distance_travelled_m = odometry_.distanceTravelledM();
  ++state_.wheel_samples;
  noteTime(s.header.sample_time);
}

void Fusion::fuse(const hal::ImuSample& s) noexcept {
  if (s.has_orientation) {
    const auto& q = s.orientation_wxyz;  // w, x, y, z
    state_.roll_rad = std::atan2(2.0 * (q[0] * q[1] + q[2] * q[3]), 1.0 - 2.0 * (q[1] * q[1] + q[2] * q[2]));
    state_.pitch_rad = std::asin(std::clamp(2.0 * (q[0] * q[2] - q[3] * q[1]), -1.0, 1.0));
  }
  if (s.has_magnetic_field) {
    // Level body frame (x forward, y left) in ENU: the field's body components
    // give the yaw from east; the compass heading runs clockwise from north.
    const double yaw_from_east = std::atan2(s.magnetic_field_ut[0], s.magnetic_field_ut[1]);
    state_.compass_heading_rad = normalizeAngle(std::numbers::pi / 2.0 - yaw_from_east);
  }
  ++state_.imu_samples;
  noteTime(s.header.sample_time);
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
  ++state_.laser_scans;
  noteTime(s.header.sample_time);
}

void Fusion::fuse(const hal::DetectionBatch& s) noexcept {
  if (s.source == hal::DetectionBatch::Source::kThermal) {
    state_.latest_hotspots = s.hotspot_count;
    state_.hotspots_seen += s.hotspot_count;
  }
  ++state_.detection_batches;
  noteTime(s.header.sample_time);
}

void Fusion::publishSnapshot() noexcept {
  state_.loop_iterations = iterations_.load(std::memory_order_relaxed);
  if (snapshots_.tryPublish(state_)) next_snapshot_ = state_.fused_until + snapshot_period_;
}

}  // namespace usard::daemon
