#include "usard/hal/sim/sim_backends.hpp"

#include "usard/drivers/canopen/codec.hpp"
#include "usard/hal/sim/camera_models.hpp"
#include "usard/hal/sim/laser_caster.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>
#include <random>
#include <vector>

namespace usard::hal::sim {

std::uint64_t deviceSeed(std::uint64_t run_seed, std::string_view device_id) noexcept {
  // FNV-1a over the id, mixed with the run seed by splitmix64.
  std::uint64_t h = 1469598103934665603ULL;
  for (const char c : device_id) h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
  std::uint64_t z = run_seed + h + 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30U)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27U)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31U);
}

namespace {

/// A device clock that starts at a random offset and runs a few ppm off, as
/// real devices' clocks do; the device time the drivers will map back.
struct DeviceClockModel {
  std::int64_t offset_ns{0};
  double drift{0.0};
  std::int64_t at(TimePoint t) const noexcept {
    return offset_ns + static_cast<std::int64_t>(static_cast<double>(toNanos(t)) * (1.0 + drift));
  }
};

DeviceClockModel makeDeviceClock(std::mt19937_64& rng) {
  std::uniform_int_distribution<std::int64_t> offset(0, 3'600'000'000'000LL);
  std::uniform_real_distribution<double> drift(-50e-6, 50e-6);
  DeviceClockModel c;
  c.offset_ns = offset(rng);
  c.drift = drift(rng);
  return c;
}

/// Samples at t = k * period until the mission ends. Subclasses only say
/// what one sample looks like.
template <typename Iface>
class PeriodicSimDevice : public Iface {
 public:
  PeriodicSimDevice(const typename Iface::Options& options, typename Iface::Publisher& publisher,
                    const SimContext& context, std::string_view device_class)
      : publisher_(publisher),
        context_(context),
        period_(durationFromSeconds(1.0 / options.rate_hz)),
        rng_(deviceSeed(context.seed, options.id)),
        device_clock_(makeDeviceClock(rng_)),
        fault_rng_(deviceSeed(context.seed, options.id + "/faults")) {
    const auto it = context.faults.find(std::string(device_class));
    if (it != context.faults.end()) {
      faults_ = FaultSchedule(it->second, deviceSeed(context.seed, options.id + "/schedule"), context.fault_horizon);
    }
    for (const auto& w : faults_.windows()) keep_last_ = keep_last_ || w.mode == FaultMode::kStuck;
  }

  std::string_view backendName() const noexcept override { return "sim"; }

  Status open() override {
    publisher_.core().setState(DeviceState::kOpening);
    // Simulated time starts at 0 for every device. On the monotonic clock (a
    // bench run mixing simulated and real devices) the stream starts now.
    const Clock& clock = publisher_.core().clock();
    start_ = clock.isSimulated() ? TimePoint{} : clock.now();
    index_ = 0;
    publisher_.advanceWatermark(nextTime());
    return {};
  }

  StepResult step(const std::stop_token& stop) noexcept override {
    const TimePoint t = nextTime();
    if (t >= context_.mission_end) {
      publisher_.finish();
      return StepResult::kFinished;
    }
    if (!publisher_.core().clock().sleepUntil(t, stop)) return StepResult::kOk;  // stopping
    const TimePoint world_time = TimePoint{} + (t - start_);
    const FaultWindow* fault = faults_.activeAt(world_time.time_since_epoch());
    publisher_.core().health().injected_fault.store(fault != nullptr ? fault->mode : FaultMode::kNone,
                                                    std::memory_order_relaxed);
    sample(t, world_time, fault, stop);
    ++index_;
    publisher_.advanceWatermark(nextTime());
    return StepResult::kOk;
  }

  void close() noexcept override {}

 protected:
  /// Produces and publishes the sample at `t`, as the active fault allows.
  void sample(TimePoint t, TimePoint world_time, const FaultWindow* fault, const std::stop_token& stop) noexcept {
    const FaultMode mode = fault != nullptr ? fault->mode : FaultMode::kNone;
    switch (mode) {
      case FaultMode::kOff: return;
      case FaultMode::kGarbage:
        // What a real driver does with a sample that fails its checks.
        publisher_.core().noteError("corrupt sample (injected fault: garbage)");
        publisher_.core().countDeviceDrops(1);
        return;
      case FaultMode::kSlow:
        if (index_ % static_cast<std::uint64_t>(fault->slow_factor) != 0) return;
        break;
      case FaultMode::kIntermittent:
        if (std::uniform_real_distribution<double>(0.0, 1.0)(fault_rng_) < fault->drop_probability) {
          publisher_.core().countDeviceDrops(1);
          return;
        }
        break;
      default: break;
    }
    const bool ready = mode == FaultMode::kStuck && has_last_ ? repeatLast() : produce(t, world_time);
    if (!ready) return;
    if (keep_last_ && mode != FaultMode::kStuck) rememberLast();
    has_last_ = true;
    if (mode == FaultMode::kDelayed) {
      if (!publisher_.core().clock().sleepUntil(t + durationFromSeconds(fault->delay_s), stop)) return;
    }
    (void)publisher_.publish(t, device_clock_.at(t), stop);
  }

  /// Refills the draft with the last sample's content. Fixed-size messages
  /// still hold it; cameras override this to copy their last frame.
  virtual bool repeatLast() noexcept { return true; }
  /// Keeps what repeatLast() needs (only called when a stuck fault is scheduled).
  virtual void rememberLast() noexcept {}

  /// Fills the publisher's draft for the sample at daemon time `t`, which
  /// is `world_time` into the scenario; false to skip the sample.
  virtual bool produce(TimePoint t, TimePoint world_time) noexcept = 0;

  TimePoint nextTime() const noexcept { return start_ + period_ * static_cast<std::int64_t>(index_); }

  typename Iface::Publisher& publisher_;
  SimContext context_;
  Duration period_;
  std::mt19937_64 rng_;
  DeviceClockModel device_clock_;
  std::uint64_t index_{0};
  TimePoint start_{};
  std::mt19937_64 fault_rng_;
  FaultSchedule faults_;
  bool keep_last_{false};
  bool has_last_{false};
  std::normal_distribution<double> gauss_{0.0, 1.0};
};

class SimLaser final : public PeriodicSimDevice<LaserScanner> {
 public:
  SimLaser(const LaserOptions& o, Publisher& p, const SimContext& c)
      : PeriodicSimDevice(o, p, c, "laser"),
        options_(o),
        caster_(c.world->scene(), c.world->sensors().laser.position.z()) {
    options_.range_noise_m = c.world->noise().laser_range_m.value_or(o.range_noise_m);
  }

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    const SensorMount& mount = context_.world->sensors().laser;
    const Eigen::Isometry3d pose = context_.world->sensorPose(world_time, mount);
    const Eigen::Vector2d origin = pose.translation().head<2>();
    const double heading = context_.world->robotAt(world_time).pose.yaw + mount.yaw_rad;
    caster_.prepare(origin, options_.range_max_m);
    LaserScan& scan = publisher_.draft();
    const int beams = std::min<int>(options_.beams, static_cast<int>(LaserScan::kMaxBeams));
    const double fov = options_.fov_deg * std::numbers::pi / 180.0;
    const double increment = beams > 1 ? fov / (beams - 1) : 0.0;
    scan.beam_count = static_cast<std::uint32_t>(beams);
    scan.angle_min_rad = static_cast<float>(-fov / 2.0);
    scan.angle_increment_rad = static_cast<float>(increment);
    scan.scan_time_s = static_cast<float>(toSeconds(period_));
    scan.time_increment_s = static_cast<float>(toSeconds(period_) / (fov / (2.0 * std::numbers::pi)) / beams);
    scan.range_min_m = static_cast<float>(options_.range_min_m);
    scan.range_max_m = static_cast<float>(options_.range_max_m);
    const auto& materials = context_.world->scene().materials();
    for (int i = 0; i < beams; ++i) {
      const double angle = heading - fov / 2.0 + increment * i;
      // The beam has a footprint: two rays across it. Where they disagree the
      // beam straddles an edge and the range comes out mixed.
      const LaserHit a = caster_.cast(angle - increment / 4);
      const LaserHit b = caster_.cast(angle + increment / 4);
      LaserHit hit = a.range <= b.range ? a : b;
      double r = hit.range;
      const double near = std::min(a.range, b.range), far = std::max(a.range, b.range);
      if (std::isfinite(near) && far - near > 0.05 + 0.01 * near) {
        const double u = uniform_(rng_);
        if (!std::isfinite(far)) {
          r = u < 0.5 ? near : std::numeric_limits<double>::infinity();
        } else if (u < 0.2) {
          r = near + (far - near) * uniform_(rng_);  // a phantom point between the two
        } else {
          r = u < 0.7 ? near : far;
          if (r == far) hit = a.range <= b.range ? b : a;
        }
      } else if (std::isfinite(far)) {
        r = (a.range + b.range) / 2;
      }
      float intensity = 0;
      if (std::isfinite(r)) {
        // Dark surfaces return only at short range, and very dark ones often not at all.
        const double reflectivity = materials[hit.material].laser_reflectivity;
        const double reach = options_.range_max_m * std::min(1.0, std::sqrt(reflectivity / 0.5));
        if (r > reach || (reflectivity < 0.1 && uniform_(rng_) < 0.5)) {
          r = std::numeric_limits<double>::infinity();
        } else {
          r += options_.range_noise_m * gauss_(rng_);
          intensity = static_cast<float>(4000.0 * reflectivity / (1.0 + r));
        }
      }
      const bool valid = std::isfinite(r) && r >= options_.range_min_m && r <= options_.range_max_m;
      scan.ranges[static_cast<std::size_t>(i)] = valid ? static_cast<float>(r) : std::numeric_limits<float>::infinity();
      scan.intensities[static_cast<std::size_t>(i)] = valid ? intensity : 0.0F;
    }
    return true;
  }

 private:
  LaserOptions options_;
  LaserCaster caster_;
  std::uniform_real_distribution<double> uniform_{0.0, 1.0};
};

class SimImu final : public PeriodicSimDevice<Imu> {
 public:
  SimImu(const ImuOptions& o, Publisher& p, const SimContext& c) : PeriodicSimDevice(o, p, c, "imu"), options_(o) {
    const SensorNoise& n = c.world->noise();
    options_.gyro_noise_rad_s = n.imu_gyro_rad_s.value_or(o.gyro_noise_rad_s);
    options_.accel_noise_m_s2 = n.imu_accel_m_s2.value_or(o.accel_noise_m_s2);
    options_.attitude_noise_rad = n.imu_attitude_rad.value_or(o.attitude_noise_rad);
    options_.magnetic_noise_ut = n.imu_magnetic_ut.value_or(o.magnetic_noise_ut);
  }

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    const RobotMotion m = context_.world->robotAt(world_time);
    const double dt = toSeconds(period_);
    ImuSample& s = publisher_.draft();
    const double roll = m.roll_rad + options_.attitude_noise_rad * gauss_(rng_);
    const double pitch = m.pitch_rad + options_.attitude_noise_rad * gauss_(rng_);
    const double yaw = m.pose.yaw + options_.attitude_noise_rad * gauss_(rng_);
    // ZYX Euler angles to a quaternion.
    const double cr = std::cos(roll / 2), sr = std::sin(roll / 2);
    const double cp = std::cos(pitch / 2), sp = std::sin(pitch / 2);
    const double cy = std::cos(yaw / 2), sy = std::sin(yaw / 2);
    s.orientation_wxyz = {cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                          cr * cp * sy - sr * sp * cy};
    // The gyro's bias wanders (a random walk), as MEMS gyros' do.
    constexpr double kBiasWalk = 2e-4;  // rad/s per sqrt(s)
    for (double& b : gyro_bias_) b += kBiasWalk * std::sqrt(dt) * gauss_(rng_);
    s.angular_velocity_rad_s = {gyro_bias_[0] + options_.gyro_noise_rad_s * gauss_(rng_),
                                gyro_bias_[1] + options_.gyro_noise_rad_s * gauss_(rng_),
                                m.yaw_rate_rad_s + gyro_bias_[2] + options_.gyro_noise_rad_s * gauss_(rng_)};
    // Specific force in the body frame: gravity tilted by roll and pitch, plus the base's accelerations.
    const Eigen::Matrix3d body = (Eigen::AngleAxisd(m.pose.yaw, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(m.pitch_rad, Eigen::Vector3d::UnitY()) *
                                  Eigen::AngleAxisd(m.roll_rad, Eigen::Vector3d::UnitX()))
                                     .toRotationMatrix();
    constexpr double kGravity = 9.80665;
    const double forward_accel = index_ == 0 ? 0.0 : (m.speed_m_s - last_speed_) / dt;
    last_speed_ = m.speed_m_s;
    const Eigen::Vector3d gravity = body.transpose() * Eigen::Vector3d(0, 0, kGravity);
    s.linear_acceleration_m_s2 = {
        gravity.x() + forward_accel + options_.accel_noise_m_s2 * gauss_(rng_),
        gravity.y() + m.speed_m_s * m.yaw_rate_rad_s + options_.accel_noise_m_s2 * gauss_(rng_),
        gravity.z() + options_.accel_noise_m_s2 * gauss_(rng_)};
    // Earth's field (magnetic north along world +y, ENU) plus what metal nearby adds, seen in the body frame.
    constexpr double kNorthUt = 20.0, kDownUt = -42.0;
    const Eigen::Vector2d disturbance = context_.world->scene().magneticDisturbance({m.pose.x, m.pose.y});
    const Eigen::Vector3d field =
        body.transpose() * Eigen::Vector3d(disturbance.x(), kNorthUt + disturbance.y(), kDownUt);
    s.magnetic_field_ut = {field.x() + options_.magnetic_noise_ut * gauss_(rng_),
                           field.y() + options_.magnetic_noise_ut * gauss_(rng_),
                           field.z() + options_.magnetic_noise_ut * gauss_(rng_)};
    s.has_orientation = true;
    s.has_magnetic_field = true;
    return true;
  }

 private:
  ImuOptions options_;
  std::array<double, 3> gyro_bias_{};
  double last_speed_{0};
};

/// Two CANopen motor controllers (node 1 left, node 2 right) sending TPDO1
/// (position, velocity) on every SYNC. The frames go through the CANopen
/// codec the SocketCAN driver uses.
class SimWheelEncoders final : public PeriodicSimDevice<WheelEncoders> {
 public:
  static constexpr std::uint8_t kLeftNode = 1;
  static constexpr std::uint8_t kRightNode = 2;

  SimWheelEncoders(const WheelEncoderOptions& o, Publisher& p, const SimContext& c)
      : PeriodicSimDevice(o, p, c, "wheel_encoders"), options_(o) {
    // The position registers start anywhere, as real controllers' do.
    std::uniform_int_distribution<std::int32_t> any(std::numeric_limits<std::int32_t>::min(),
                                                    std::numeric_limits<std::int32_t>::max());
    left_offset_ = any(rng_);
    right_offset_ = any(rng_);
    // The scenario's base is the truth; without one the config's calibration is.
    const RobotBase& base = c.world->robot().base;
    if (base.given) {
      options_.wheel_radius_m = base.wheel_radius_m;
      options_.track_width_m = base.track_width_m;
      options_.ticks_per_revolution = base.ticks_per_revolution;
      options_.slip_noise = base.slip;
    }
  }

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    const RobotMotion m = context_.world->robotAt(world_time);
    const double half_track = options_.track_width_m / 2.0;
    const double v_left = m.speed_m_s - m.yaw_rate_rad_s * half_track;
    const double v_right = m.speed_m_s + m.yaw_rate_rad_s * half_track;
    const double ticks_per_m = options_.ticks_per_revolution / (2.0 * std::numbers::pi * options_.wheel_radius_m);
    // Each wheel's travel since the last sample, with slip: the encoders
    // count what the wheel turned, not what the base moved.
    const double dt = index_ == 0 ? 0.0 : toSeconds(period_);
    left_m_ += v_left * dt * (1.0 + options_.slip_noise * gauss_(rng_));
    right_m_ += v_right * dt * (1.0 + options_.slip_noise * gauss_(rng_));
    const auto left_ticks = static_cast<std::int64_t>(std::floor(left_m_ * ticks_per_m));
    const auto right_ticks = static_cast<std::int64_t>(std::floor(right_m_ * ticks_per_m));

    namespace co = drivers::canopen;
    const hal::CanFrame frames[2] = {
        co::encode(co::PositionVelocity{kLeftNode, wrap(left_offset_, left_ticks),
                                        static_cast<std::int32_t>(std::lround(v_left * ticks_per_m))}),
        co::encode(co::PositionVelocity{kRightNode, wrap(right_offset_, right_ticks),
                                        static_cast<std::int32_t>(std::lround(v_right * ticks_per_m))})};
    WheelEncoderSample& s = publisher_.draft();
    for (const hal::CanFrame& frame : frames) {
      const auto decoded = co::decode(frame);
      const auto* msg = std::get_if<co::Message>(&decoded);
      const auto* pv = msg != nullptr ? std::get_if<co::PositionVelocity>(msg) : nullptr;
      if (pv == nullptr) {
        publisher_.core().noteError("undecodable wheel encoder frame");
        return false;
      }
      if (pv->node == kLeftNode) {
        s.left_ticks = left_unwrap_.update(pv->position);
        s.left_ticks_per_s = pv->velocity;
      } else {
        s.right_ticks = right_unwrap_.update(pv->position);
        s.right_ticks_per_s = pv->velocity;
      }
    }
    heartbeats(world_time);
    return true;
  }

  /// The controllers' heartbeats (boot-up, then operational, once a second),
  /// consumed as the SocketCAN driver will: a controller silent for three
  /// heartbeat periods, or out of the operational state, is an error.
  void heartbeats(TimePoint world_time) noexcept {
    namespace co = drivers::canopen;
    for (int k = 0; k < 2; ++k) {
      const auto node = static_cast<std::uint8_t>(k == 0 ? kLeftNode : kRightNode);
      if (world_time >= next_heartbeat_[k]) {
        next_heartbeat_[k] = world_time + kHeartbeatPeriod;
        const co::NmtState state = booted_[k] ? co::NmtState::kOperational : co::NmtState::kBootUp;
        booted_[k] = true;
        const auto decoded = co::decode(co::encode(co::Heartbeat{node, state}));
        const auto* msg = std::get_if<co::Message>(&decoded);
        const auto* hb = msg != nullptr ? std::get_if<co::Heartbeat>(msg) : nullptr;
        if (hb == nullptr || hb->node != node) {
          publisher_.core().noteError("undecodable motor controller heartbeat");
          continue;
        }
        if (has_heartbeat_[k] && world_time - last_heartbeat_[k] > 3 * kHeartbeatPeriod) {
          publisher_.core().noteError(k == 0 ? "left motor controller (node 1): heartbeat was lost"
                                             : "right motor controller (node 2): heartbeat was lost");
        }
        if (hb->state != co::NmtState::kOperational && hb->state != co::NmtState::kBootUp) {
          publisher_.core().noteError("a motor controller left the operational state");
        }
        has_heartbeat_[k] = true;
        last_heartbeat_[k] = world_time;
      }
    }
  }

 private:
  static std::int32_t wrap(std::int32_t offset, std::int64_t ticks) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(offset) + static_cast<std::uint32_t>(ticks));
  }

  static constexpr Duration kHeartbeatPeriod = std::chrono::seconds(1);
  WheelEncoderOptions options_;
  std::array<TimePoint, 2> next_heartbeat_{};
  std::array<TimePoint, 2> last_heartbeat_{};
  std::array<bool, 2> has_heartbeat_{};
  std::array<bool, 2> booted_{};
  double left_m_{0.0};
  double right_m_{0.0};
  std::int32_t left_offset_{0};
  std::int32_t right_offset_{0};
  drivers::canopen::PositionUnwrapper left_unwrap_;
  drivers::canopen::PositionUnwrapper right_unwrap_;
};

/// A camera keeps a copy of its last frame when a stuck fault is scheduled,
/// since the published buffer belongs to the consumer.
template <typename Iface>
class SimCameraDevice : public PeriodicSimDevice<Iface> {
 public:
  SimCameraDevice(const typename Iface::Options& o, typename Iface::Publisher& p, const SimContext& c,
                  std::string_view device_class)
      : PeriodicSimDevice<Iface>(o, p, c, device_class) {
    if (this->keep_last_) last_frame_.resize(p.frameBytes());
  }

 protected:
  bool repeatLast() noexcept override {
    std::byte* pixels = this->publisher_.beginFrame();
    if (pixels == nullptr) return false;
    std::memcpy(pixels, last_frame_.data(), last_frame_.size());
    return true;
  }
  void rememberLast() noexcept override {
    if (const std::byte* pixels = this->publisher_.beginFrame()) {  // the frame just produced
      std::memcpy(last_frame_.data(), pixels, last_frame_.size());
    }
  }

 private:
  std::vector<std::byte> last_frame_;  // sized once, at construction
};

class SimVisualCamera final : public SimCameraDevice<VisualCamera> {
 public:
  SimVisualCamera(const VisualCameraOptions& o, Publisher& p, const SimContext& c)
      : SimCameraDevice(o, p, c, "visual_camera"),
        options_(o),
        renderer_(CameraIntrinsics::fromModel(c.world->description().visual_camera.model, o.width, o.height)),
        noise_seed_(deviceSeed(c.seed, o.id + "/pixels")) {}

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    std::byte* pixels = publisher_.beginFrame();
    if (pixels == nullptr) {
      publisher_.core().countDeviceDrops(1);
      return false;
    }
    const VisualFrame frame =
        renderVisualFrame(*context_.world, renderer_, world_time, noise_seed_, reinterpret_cast<std::uint8_t*>(pixels),
                          static_cast<std::size_t>(options_.width) * 3);
    publisher_.draft().exposure_s = frame.exposure_s;
    return true;
  }

 private:
  VisualCameraOptions options_;
  SceneRenderer renderer_;
  std::uint64_t noise_seed_;
};

class SimThermalCamera final : public SimCameraDevice<ThermalCamera> {
 public:
  SimThermalCamera(const ThermalCameraOptions& o, Publisher& p, const SimContext& c)
      : SimCameraDevice(o, p, c, "thermal_camera"),
        options_(o),
        renderer_(CameraIntrinsics::fromModel(c.world->description().thermal_camera.model, o.width, o.height),
                  kThermalSupersample),
        noise_seed_(deviceSeed(c.seed, o.id + "/pixels")),
        column_offsets_(thermalColumnOffsets(deviceSeed(c.seed, o.id + "/columns"), o.width)) {
    options_.noise_celsius = c.world->noise().thermal_celsius.value_or(o.noise_celsius);
  }

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    std::byte* pixels = publisher_.beginFrame();
    if (pixels == nullptr) {
      publisher_.core().countDeviceDrops(1);
      return false;
    }
    renderThermalFrame(*context_.world, renderer_, world_time, noise_seed_, options_.noise_celsius, column_offsets_,
                       reinterpret_cast<std::uint16_t*>(pixels), static_cast<std::size_t>(options_.width));
    publisher_.draft().telemetry_frame_counter = static_cast<std::uint32_t>(index_);
    return true;
  }

 private:
  ThermalCameraOptions options_;
  SceneRenderer renderer_;
  std::uint64_t noise_seed_;
  std::vector<float> column_offsets_;
};

template <typename Concrete, typename Iface>
BackendRegistry::Factory<Iface> makeFactory(const SimContext& context) {
  return [context](const typename Iface::Options& options,
                   typename Iface::Publisher& publisher) -> Expected<std::unique_ptr<Iface>> {
    if (!(options.rate_hz > 0.0)) return fail(Error::config("device '" + options.id + "': rate_hz must be > 0"));
    return std::unique_ptr<Iface>(std::make_unique<Concrete>(options, publisher, context));
  };
}

}  // namespace

void registerSimBackends(BackendRegistry& registry, const SimContext& context) {
  registry.add<LaserScanner>("sim", makeFactory<SimLaser, LaserScanner>(context));
  registry.add<Imu>("sim", makeFactory<SimImu, Imu>(context));
  registry.add<WheelEncoders>("sim", makeFactory<SimWheelEncoders, WheelEncoders>(context));
  registry.add<VisualCamera>("sim", makeFactory<SimVisualCamera, VisualCamera>(context));
  registry.add<ThermalCamera>("sim", makeFactory<SimThermalCamera, ThermalCamera>(context));
}

}  // namespace usard::hal::sim
