#include "usard/hal/sim/sim_backends.hpp"

#include "usard/drivers/canopen/codec.hpp"

#include <algorithm>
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

/// Cheap deterministic per-pixel noise for rendered images.
class XorShift32 {
 public:
  explicit XorShift32(std::uint32_t seed) : state_(seed == 0 ? 0x1234567U : seed) {}
  std::uint32_t next() noexcept {
    state_ ^= state_ << 13U;
    state_ ^= state_ >> 17U;
    state_ ^= state_ << 5U;
    return state_;
  }

 private:
  std::uint32_t state_;
};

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
      : PeriodicSimDevice(o, p, c, "laser"), options_(o) {}

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    constexpr double kMountForwardM = 0.2;  // laser ahead of the base centre
    const RobotMotion m = context_.world->robotAt(world_time);
    const Eigen::Vector2d origin(m.pose.x + kMountForwardM * std::cos(m.pose.yaw),
                                 m.pose.y + kMountForwardM * std::sin(m.pose.yaw));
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
    for (int i = 0; i < beams; ++i) {
      const double angle = m.pose.yaw - fov / 2.0 + increment * i;
      double r = context_.world->castRay(origin, angle, options_.range_max_m);
      if (std::isfinite(r)) r += options_.range_noise_m * gauss_(rng_);
      const bool valid = std::isfinite(r) && r >= options_.range_min_m && r <= options_.range_max_m;
      scan.ranges[static_cast<std::size_t>(i)] = valid ? static_cast<float>(r) : std::numeric_limits<float>::infinity();
      scan.intensities[static_cast<std::size_t>(i)] = valid ? static_cast<float>(1000.0 / (1.0 + r)) : 0.0F;
    }
    return true;
  }

 private:
  LaserOptions options_;
};

class SimImu final : public PeriodicSimDevice<Imu> {
 public:
  SimImu(const ImuOptions& o, Publisher& p, const SimContext& c) : PeriodicSimDevice(o, p, c, "imu"), options_(o) {}

 protected:
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    const RobotMotion m = context_.world->robotAt(world_time);
    ImuSample& s = publisher_.draft();
    const double roll = options_.attitude_noise_rad * gauss_(rng_);
    const double pitch = options_.attitude_noise_rad * gauss_(rng_);
    const double yaw = m.pose.yaw + options_.attitude_noise_rad * gauss_(rng_);
    // ZYX Euler angles to a quaternion.
    const double cr = std::cos(roll / 2), sr = std::sin(roll / 2);
    const double cp = std::cos(pitch / 2), sp = std::sin(pitch / 2);
    const double cy = std::cos(yaw / 2), sy = std::sin(yaw / 2);
    s.orientation_wxyz = {cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                          cr * cp * sy - sr * sp * cy};
    s.angular_velocity_rad_s = {options_.gyro_noise_rad_s * gauss_(rng_), options_.gyro_noise_rad_s * gauss_(rng_),
                                m.yaw_rate_rad_s + options_.gyro_noise_rad_s * gauss_(rng_)};
    constexpr double kGravity = 9.80665;
    s.linear_acceleration_m_s2 = {options_.accel_noise_m_s2 * gauss_(rng_),
                                  m.speed_m_s * m.yaw_rate_rad_s + options_.accel_noise_m_s2 * gauss_(rng_),
                                  kGravity + options_.accel_noise_m_s2 * gauss_(rng_)};
    // Earth's field, magnetic north along world +y (ENU), seen in the body frame.
    constexpr double kNorthUt = 20.0, kDownUt = -42.0;
    s.magnetic_field_ut = {kNorthUt * std::sin(m.pose.yaw) + options_.magnetic_noise_ut * gauss_(rng_),
                           kNorthUt * std::cos(m.pose.yaw) + options_.magnetic_noise_ut * gauss_(rng_),
                           kDownUt + options_.magnetic_noise_ut * gauss_(rng_)};
    s.has_orientation = true;
    s.has_magnetic_field = true;
    return true;
  }

 private:
  ImuOptions options_;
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
    return true;
  }

 private:
  static std::int32_t wrap(std::int32_t offset, std::int64_t ticks) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(offset) + static_cast<std::uint32_t>(ticks));
  }

  WheelEncoderOptions options_;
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
        noise_(static_cast<std::uint32_t>(deviceSeed(c.seed, o.id))) {}

 protected:
  // A coarse stand-in rendering: wall and floor shades whose vertical stripes
  // move with the robot's heading, plus pixel noise.
  bool produce(TimePoint, TimePoint world_time) noexcept override {
    std::byte* pixels = publisher_.beginFrame();
    if (pixels == nullptr) {
      publisher_.core().countDeviceDrops(1);
      return false;
    }
    const RobotMotion m = context_.world->robotAt(world_time);
    const int w = options_.width, h = options_.height;
    const int shift = static_cast<int>(m.pose.yaw / (2.0 * std::numbers::pi) * 4.0 * w);
    for (int y = 0; y < h; ++y) {
      std::byte* row = pixels + static_cast<std::ptrdiff_t>(y) * w * 3;
      const bool floor = y > h / 2;
      for (int x = 0; x < w; ++x) {
        const bool stripe = (((x + shift) / 40) & 1) != 0;
        int base = floor ? 90 : (stripe ? 200 : 170);
        base += static_cast<int>(noise_.next() & 15U) - 8;
        const auto v = static_cast<std::uint8_t>(std::clamp(base, 0, 255));
        row[3 * x + 0] = std::byte{v};
        row[3 * x + 1] = std::byte{static_cast<std::uint8_t>(floor ? v : v - 10)};
        row[3 * x + 2] = std::byte{static_cast<std::uint8_t>(floor ? v - 20 : v - 30)};
      }
    }
    publisher_.draft().exposure_s = 1.0F / 60.0F;
    return true;
  }

 private:
  VisualCameraOptions options_;
  XorShift32 noise_;
};

class SimThermalCamera final : public SimCameraDevice<ThermalCamera> {
 public:
  SimThermalCamera(const ThermalCameraOptions& o, Publisher& p, const SimContext& c)
      : SimCameraDevice(o, p, c, "thermal_camera"),
        options_(o),
        noise_(static_cast<std::uint32_t>(deviceSeed(c.seed, o.id))) {}

 protected:
  // Room temperature background (20 °C) with sensor noise, in centi-kelvin.
  bool produce(TimePoint, TimePoint) noexcept override {
    std::byte* pixels = publisher_.beginFrame();
    if (pixels == nullptr) {
      publisher_.core().countDeviceDrops(1);
      return false;
    }
    const std::size_t n = static_cast<std::size_t>(options_.width) * static_cast<std::size_t>(options_.height);
    const double noise_ck = options_.noise_celsius * 100.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double u = static_cast<double>(noise_.next() & 0xFFFFU) / 65535.0 - 0.5;  // uniform, std 1/sqrt(12)
      const auto ck = static_cast<std::uint16_t>(29315.0 + u * noise_ck * 3.464);
      std::memcpy(pixels + 2 * i, &ck, sizeof ck);
    }
    publisher_.draft().telemetry_frame_counter = static_cast<std::uint32_t>(index_);
    return true;
  }

 private:
  ThermalCameraOptions options_;
  XorShift32 noise_;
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
