#include "usard/drivers/xsens/xsens_imu.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <numbers>

namespace usard::drivers::xsens {
namespace {

constexpr auto kGoToConfigInterval = std::chrono::milliseconds(100);

std::string hexMid(std::uint8_t mid) {
  char text[8];
  std::snprintf(text, sizeof text, "0x%02X", mid);
  return text;
}

// The device's frame to ours: world ENU, body forward-left-up.
Eigen::Quaterniond toEnuFlu(const Eigen::Quaterniond& q, CoordinateFrame frame) {
  switch (frame) {
    case CoordinateFrame::kEnu: return q;
    case CoordinateFrame::kNed: {
      const Eigen::Quaterniond enu_from_ned(0, std::sqrt(0.5), std::sqrt(0.5), 0);
      const Eigen::Quaterniond frd_from_flu(0, 1, 0, 0);
      return enu_from_ned * q * frd_from_flu;
    }
    case CoordinateFrame::kNwu: {
      const Eigen::Quaterniond enu_from_nwu(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()));
      return enu_from_nwu * q;
    }
  }
  return q;
}

std::array<double, 3> bodyToFlu(const std::array<double, 3>& v, CoordinateFrame frame) {
  if (frame == CoordinateFrame::kNed) return {v[0], -v[1], -v[2]};
  return v;
}

}  // namespace

XsensImu::XsensImu(TransportFactory open_transport, XsensOptions options, Publisher& publisher)
    : open_transport_(std::move(open_transport)), options_(options), publisher_(publisher), buffer_(4096), mapper_([] {
        DeviceClockOptions o;
        o.device_resolution = std::chrono::microseconds(100);
        o.capacity = 8192;  // 60 s at 100 Hz, with room
        return o;
      }()) {}

Status XsensImu::send(std::uint8_t mid, std::span<const std::uint8_t> payload) {
  last_mid_ = mid;
  command_sent_ = publisher_.core().clock().now();
  if (mid == mid::kGoToConfig) ++go_to_config_sent_;
  const std::vector<std::uint8_t> bytes = encodeMessage(mid, payload);
  return transport_->write(bytes);
}

Status XsensImu::open() {
  publisher_.core().setState(hal::DeviceState::kOpening);
  transport_.reset();
  auto transport = open_transport_();
  if (!transport) return fail(transport.error());
  transport_ = std::move(*transport);
  transport_->flushInput();
  framer_.clear();
  state_ = State::kEnteringConfig;
  resends_ = 0;
  identity_.clear();
  stored_outputs_ = false;
  go_to_config_sent_ = 0;
  sample_time_.reset();
  packet_counter_.reset();
  have_counter_ = false;
  mapper_.reset();
  return send(mid::kGoToConfig);
}

Status XsensImu::advanceAfter(State next) {
  state_ = next;
  resends_ = 0;
  switch (next) {
    case State::kDeviceId: return send(mid::kReqDid);
    case State::kProductCode: return send(mid::kReqProductCode);
    case State::kFirmware: return send(mid::kReqFwRev);
    case State::kOutputConfig: {
      const auto rate = static_cast<std::uint16_t>(options_.rate_hz);
      const std::pair<std::uint16_t, std::uint16_t> outputs[] = {
          {xdi::kPacketCounter, 0xFFFF}, {xdi::kSampleTimeFine, 0xFFFF}, {xdi::kQuaternion, rate},
          {xdi::kAcceleration, rate},    {xdi::kRateOfTurn, rate},       {xdi::kMagneticField, rate},
          {xdi::kStatusWord, 0xFFFF}};
      return send(mid::kSetOutputConfiguration, outputConfiguration(outputs));
    }
    case State::kEnteringMeasurement: return send(mid::kGoToMeasurement);
    default: return {};
  }
}

Status XsensImu::handle(const XbusFramer::Message& m, TimePoint now, const std::stop_token& stop) {
  if (m.mid == mid::kError) {
    ++device_errors_;
    const std::uint8_t code = m.payload.empty() ? 0 : m.payload[0];
    const std::string what = "device error " + hexMid(code) + ": " + std::string(describeError(code));
    publisher_.core().noteError(what);
    if (code != 0x04) return {};
    // A request this model lacks: go on without it.
    switch (state_) {
      case State::kDeviceId: return advanceAfter(State::kProductCode);
      case State::kProductCode: return advanceAfter(State::kFirmware);
      case State::kFirmware: return advanceAfter(State::kOutputConfig);
      case State::kOutputConfig: stored_outputs_ = true; return advanceAfter(State::kEnteringMeasurement);
      default: return {};
    }
  }
  if (m.mid == mid::kWakeUp) {
    if (state_ == State::kMeasuring) return fail(Error::unavailable("the IMU reset itself (WakeUp while measuring)"));
    // A device that just booted: the acknowledgement keeps it in Config.
    if (auto sent = send(mid::kWakeUpAck); !sent) return sent;
    return advanceAfter(State::kDeviceId);
  }
  switch (state_) {
    case State::kEnteringConfig:
      if (m.mid == mid::kGoToConfigAck) return advanceAfter(State::kDeviceId);
      return {};  // the MTData2 flood hides the acknowledgement: keep asking
    case State::kDeviceId:
      if (m.mid == mid::kGoToConfigAck) return {};  // a late one from the retries
      if (m.mid != mid::kDeviceId) return {};
      if (m.payload.size() >= 4) {
        char id[16];
        std::snprintf(id, sizeof id, "%02X%02X%02X%02X", m.payload[0], m.payload[1], m.payload[2], m.payload[3]);
        identity_ = std::string("device ") + id;
      }
      return advanceAfter(State::kProductCode);
    case State::kProductCode:
      if (m.mid != mid::kProductCode) return {};
      {
        std::string code(m.payload.begin(), m.payload.end());
        while (!code.empty() && (code.back() == ' ' || code.back() == '\0')) code.pop_back();
        identity_ = code + (identity_.empty() ? "" : ", " + identity_);
      }
      return advanceAfter(State::kFirmware);
    case State::kFirmware:
      if (m.mid != mid::kFirmwareRev) return {};
      if (m.payload.size() >= 3)
        identity_ += ", firmware " + std::to_string(m.payload[0]) + "." + std::to_string(m.payload[1]) + "." +
                     std::to_string(m.payload[2]);
      return advanceAfter(State::kOutputConfig);
    case State::kOutputConfig:
      if (m.mid != mid::kOutputConfiguration) return {};
      return advanceAfter(State::kEnteringMeasurement);
    case State::kEnteringMeasurement:
      if (m.mid != mid::kGoToMeasurementAck) return {};
      state_ = State::kMeasuring;
      last_sample_ = now;
      publisher_.core().setState(hal::DeviceState::kStreaming);
      publisher_.core().health().setDeviceInfo(identity_ + (stored_outputs_ ? ", stored outputs" : ""));
      return {};
    case State::kMeasuring:
      if (m.mid != mid::kMtData2) return {};
      if (const auto error = parseMtData2(m.payload, data_)) {
        publisher_.core().noteError(toString(*error));
        publisher_.core().countDeviceDrops(1);
        return {};
      }
      publishSample(data_, now, m.payload.size() + 5, stop);
      return {};
    case State::kFailed: return {};
  }
  return {};
}

void XsensImu::publishSample(const MtData2& data, TimePoint now, std::size_t packet_bytes,
                             const std::stop_token& stop) noexcept {
  last_sample_ = now;
  if (!data.sample_time_fine) {
    publisher_.core().noteError("an MTData2 packet without SampleTimeFine");
    publisher_.core().countDeviceDrops(1);
    return;
  }
  if (data.packet_counter) {
    const std::int64_t counter = packet_counter_.unwrap(*data.packet_counter);
    if (have_counter_ && counter > last_counter_ + 1)
      lost_samples_ += static_cast<std::uint64_t>(counter - last_counter_ - 1);
    have_counter_ = true;
    last_counter_ = counter;
  }
  const std::int64_t device_ns = sample_time_.unwrap(*data.sample_time_fine) * 100'000;
  mapper_.add(device_ns, now);
  // The packet is sampled before its bytes cross the serial line.
  const Duration on_the_wire = durationFromSeconds(static_cast<double>(packet_bytes) * 10.0 / options_.baud);
  const TimePoint sample_time = *mapper_.toHost(device_ns) - on_the_wire;

  hal::ImuSample& out = publisher_.draft();
  out.has_orientation = data.quaternion_wxyz.has_value() || data.euler_deg.has_value();
  if (data.quaternion_wxyz) {
    const auto& q = *data.quaternion_wxyz;
    const Eigen::Quaterniond enu = toEnuFlu(Eigen::Quaterniond(q[0], q[1], q[2], q[3]).normalized(), data.frame);
    out.orientation_wxyz = {enu.w(), enu.x(), enu.y(), enu.z()};
  } else if (data.euler_deg) {
    const double d = std::numbers::pi / 180;
    const auto& e = *data.euler_deg;
    const Eigen::Quaterniond q = Eigen::AngleAxisd(e[2] * d, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(e[1] * d, Eigen::Vector3d::UnitY()) *
                                 Eigen::AngleAxisd(e[0] * d, Eigen::Vector3d::UnitX());
    const Eigen::Quaterniond enu = toEnuFlu(q, data.frame);
    out.orientation_wxyz = {enu.w(), enu.x(), enu.y(), enu.z()};
  }
  if (data.rate_of_turn_rad_s) out.angular_velocity_rad_s = bodyToFlu(*data.rate_of_turn_rad_s, data.frame);
  if (data.acceleration_m_s2) out.linear_acceleration_m_s2 = bodyToFlu(*data.acceleration_m_s2, data.frame);
  out.has_magnetic_field = data.magnetic_field_au.has_value();
  if (data.magnetic_field_au) {
    const auto m = bodyToFlu(*data.magnetic_field_au, data.frame);
    for (int i = 0; i < 3; ++i) out.magnetic_field_ut[i] = m[i] * options_.magnetic_field_ut_per_unit;
  }
  (void)publisher_.publish(sample_time, device_ns, stop);
}

void XsensImu::reportHealth() noexcept {
  hal::DeviceHealth& health = publisher_.core().health();
  if (lost_samples_ != reported_lost_) {
    publisher_.core().countDeviceDrops(lost_samples_ - reported_lost_);
    reported_lost_ = lost_samples_;
  }
  if (mapper_.valid()) {
    health.clock_source.store(hal::ClockSource::kStream, std::memory_order_relaxed);
    health.clock_drift_ppm.store(mapper_.driftEstimated() ? mapper_.driftPpm() : std::nan(""),
                                 std::memory_order_relaxed);
    health.clock_jitter_ms.store(mapper_.meanExcessDelayS() * 1e3, std::memory_order_relaxed);
    health.clock_jumps.store(mapper_.jumps(), std::memory_order_relaxed);
  }
}

hal::StepResult XsensImu::step(const std::stop_token& stop) noexcept {
  if (!transport_ || state_ == State::kFailed) return hal::StepResult::kFailed;
  const hal::Clock& clock = publisher_.core().clock();
  const Duration period = durationFromSeconds(1.0 / std::max(options_.rate_hz, 1));
  auto got = transport_->read(buffer_, std::min<Duration>(period, std::chrono::milliseconds(20)));
  const auto failed = [&](const Error& e) {
    state_ = State::kFailed;
    publisher_.core().noteError(e.message);
    return hal::StepResult::kFailed;
  };
  if (!got) return failed(got.error());
  const TimePoint now = clock.now();
  Status status;
  framer_.feed(std::span<const std::uint8_t>(buffer_.data(), *got), [&](const XbusFramer::Message& m) {
    if (status) status = handle(m, now, stop);
  });
  reportHealth();
  if (!status) return failed(status.error());

  if (state_ == State::kMeasuring) {
    const Duration limit = std::max<Duration>(period * options_.stall_periods, std::chrono::milliseconds(200));
    if (now - last_sample_ > limit)
      return failed(Error::unavailable("no IMU data for " + std::to_string((now - last_sample_).count() / 1'000'000) +
                                       " ms: the device stalled"));
    // A sample can still arrive up to a USB-serial latency burst late.
    publisher_.advanceWatermark(now - std::max<Duration>(3 * period, std::chrono::milliseconds(50)));
    return hal::StepResult::kOk;
  }
  if (state_ == State::kEnteringConfig) {
    if (now - command_sent_ < kGoToConfigInterval) return hal::StepResult::kOk;
    if (static_cast<int>(go_to_config_sent_) >= options_.go_to_config_attempts)
      return failed(Error::unavailable("no acknowledgement of GoToConfig after " + std::to_string(go_to_config_sent_) +
                                       " tries (a wedged device needs a power cycle)"));
    if (auto sent = send(mid::kGoToConfig); !sent) return failed(sent.error());
    return hal::StepResult::kOk;
  }
  if (now - command_sent_ > options_.command_timeout) {
    if (resends_++ < 1) {
      const std::uint8_t mid = last_mid_;
      Status sent;
      if (mid == mid::kSetOutputConfiguration) {
        sent = advanceAfter(State::kOutputConfig);
        resends_ = 1;
      } else {
        sent = send(mid);
      }
      if (!sent) return failed(sent.error());
      return hal::StepResult::kOk;
    }
    return failed(Error::unavailable("no reply to message " + hexMid(last_mid_) + " within " +
                                     std::to_string(options_.command_timeout.count() / 1'000'000) + " ms, twice"));
  }
  return hal::StepResult::kOk;
}

void XsensImu::close() noexcept {
  if (transport_) transport_->close();
  transport_.reset();
}

}  // namespace usard::drivers::xsens
