#include "usard/emulators/xsens_device.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "usard/drivers/xsens/xbus_codec.hpp"

namespace usard::emulators {

namespace xb = drivers::xsens;

XsensDevice::XsensDevice(XsensDeviceOptions options) : options_(std::move(options)) {
  outputs_ = options_.stored_outputs;
}

void XsensDevice::powerCycle(TimePoint now) {
  const XsensDeviceOptions options = options_;
  *this = XsensDevice(options);
  power_on_ = now;
  // The WakeUp goes out after boot; without a WakeUpAck within 500 ms the
  // device measures with its stored outputs.
  send(now + std::chrono::milliseconds(50), xb::mid::kWakeUp);
  wakeup_deadline_ = now + std::chrono::milliseconds(550);
}

TimePoint XsensDevice::sampleTime(std::uint64_t k) const {
  // The device samples on its own crystal.
  return power_on_ + durationFromSeconds(static_cast<double>(k) / rateHz() / (1 + options_.clock_drift_ppm * 1e-6));
}

double XsensDevice::rateHz() const {
  double rate = 0;
  for (const auto& [xdi, hz] : outputs_)
    if (hz != 0xFFFF) rate = std::max<double>(rate, hz);
  return rate > 0 ? rate : 100.0;
}

void XsensDevice::send(TimePoint ready, std::uint8_t mid, std::span<const std::uint8_t> payload) {
  std::vector<std::uint8_t> bytes = xb::encodeMessage(mid, payload);
  // The serial line takes its time, and bytes leave in order.
  TimePoint due = ready + durationFromSeconds(static_cast<double>(bytes.size()) * 10.0 / options_.baud);
  if (!out_.empty()) due = std::max(due, out_.back().due);
  if (options_.burst_period > Duration::zero()) {
    const auto since = (due - power_on_).count();
    const auto period = options_.burst_period.count();
    due = power_on_ + Duration(((since + period - 1) / period) * period);
  }
  out_.push_back({due, std::move(bytes)});
}

void XsensDevice::receive(std::span<const std::uint8_t> bytes, TimePoint now) {
  in_.insert(in_.end(), bytes.begin(), bytes.end());
  xb::XbusFramer framer;  // the host's messages: small, and whole per write in practice
  std::vector<std::pair<std::uint8_t, std::vector<std::uint8_t>>> messages;
  // Host messages use BID FF like the device's, so the same framer reads them.
  framer.feed(in_, [&](const xb::XbusFramer::Message& m) {
    messages.emplace_back(m.mid, std::vector<std::uint8_t>(m.payload.begin(), m.payload.end()));
  });
  in_.clear();
  for (const auto& [mid, payload] : messages) handle(mid, payload, now);
}

void XsensDevice::handle(std::uint8_t mid, std::span<const std::uint8_t> payload, TimePoint now) {
  if (silent_) return;
  const TimePoint ready = now + std::chrono::microseconds(500);
  if (options_.unsupported.count(mid) != 0) {
    const std::uint8_t code = 0x04;
    send(ready, xb::mid::kError, {&code, 1});
    return;
  }
  switch (mid) {
    case xb::mid::kWakeUpAck:
      if (now <= wakeup_deadline_) {
        awake_acked_ = true;
        measuring_ = false;
      }
      return;
    case xb::mid::kGoToConfig:
      if (measuring_ && go_to_config_seen_++ < options_.ignored_go_to_config) return;
      measuring_ = false;
      go_to_config_seen_ = 0;
      send(ready, xb::mid::kGoToConfigAck);
      return;
    case xb::mid::kGoToMeasurement:
      if (measuring_) return send(ready, xb::mid::kGoToMeasurementAck);
      measuring_ = true;
      send(ready, xb::mid::kGoToMeasurementAck);
      next_sample_ = static_cast<std::uint64_t>(std::ceil(toSeconds(now - power_on_) * rateHz()));
      return;
    default: break;
  }
  if (measuring_) {
    // Anything else is refused while measuring.
    const std::uint8_t code = 0x04;
    return send(ready, xb::mid::kError, {&code, 1});
  }
  switch (mid) {
    case xb::mid::kReqDid: {
      const std::uint32_t id = options_.device_id;
      const std::uint8_t bytes[4] = {static_cast<std::uint8_t>(id >> 24U), static_cast<std::uint8_t>(id >> 16U),
                                     static_cast<std::uint8_t>(id >> 8U), static_cast<std::uint8_t>(id)};
      return send(ready, xb::mid::kDeviceId, bytes);
    }
    case xb::mid::kReqProductCode: {
      const std::vector<std::uint8_t> code(options_.product_code.begin(), options_.product_code.end());
      return send(ready, xb::mid::kProductCode, code);
    }
    case xb::mid::kReqFwRev: {
      const std::uint8_t rev[3] = {1, 12, 4};
      return send(ready, xb::mid::kFirmwareRev, rev);
    }
    case xb::mid::kSetOutputConfiguration: {
      if (payload.size() % 4 != 0 || payload.empty()) {
        const std::uint8_t code = 0x21;
        return send(ready, xb::mid::kError, {&code, 1});
      }
      outputs_.clear();
      for (std::size_t i = 0; i + 3 < payload.size(); i += 4)
        outputs_.emplace_back(static_cast<std::uint16_t>((payload[i] << 8U) | payload[i + 1]),
                              static_cast<std::uint16_t>((payload[i + 2] << 8U) | payload[i + 3]));
      return send(ready, xb::mid::kOutputConfiguration, payload);
    }
    default: {
      const std::uint8_t code = 0x04;
      return send(ready, xb::mid::kError, {&code, 1});
    }
  }
}

std::vector<std::uint8_t> XsensDevice::samplePayload(std::uint64_t k) const {
  std::vector<std::uint8_t> p;
  const double t = static_cast<double>(k) / rateHz();
  const double yaw = yawAt(t);
  const auto kind = [&](std::uint16_t type) {
    return static_cast<std::uint16_t>(type | options_.frame_bits | options_.precision);
  };
  const bool ned = options_.frame_bits == 0x4;
  for (const auto& [xdi, hz] : outputs_) {
    switch (xdi & 0xFFF0U) {
      case xb::xdi::kPacketCounter:
        xb::appendItemU16(p, xb::xdi::kPacketCounter, static_cast<std::uint16_t>(options_.packet_counter_start + k));
        break;
      case xb::xdi::kSampleTimeFine: {
        // 10 kHz ticks of the device's own clock.
        const auto ticks = static_cast<std::uint64_t>(std::llround(static_cast<double>(k) * 1e4 / rateHz()));
        xb::appendItemU32(p, xb::xdi::kSampleTimeFine,
                          static_cast<std::uint32_t>(options_.sample_time_fine_start + ticks));
        break;
      }
      case xb::xdi::kQuaternion: {
        // A turn about the vertical: ENU yaw from east, counter-clockwise.
        double q[4] = {std::cos(yaw / 2), 0, 0, std::sin(yaw / 2)};
        if (ned) {
          // q_NED<-FRD for the same physical attitude as q_ENU<-FLU with yaw:
          // heading from north = pi/2 - yaw.
          const double psi = std::numbers::pi / 2 - yaw;
          q[0] = std::cos(psi / 2);
          q[3] = std::sin(psi / 2);
        }
        xb::appendItem(p, kind(xb::xdi::kQuaternion), q);
        break;
      }
      case xb::xdi::kAcceleration: {
        const double a[3] = {0.0, 0.0, ned ? -9.81 : 9.81};
        xb::appendItem(p, kind(xb::xdi::kAcceleration), a);
        break;
      }
      case xb::xdi::kRateOfTurn: {
        const double w[3] = {0.0, 0.0, ned ? -0.3 : 0.3};
        xb::appendItem(p, kind(xb::xdi::kRateOfTurn), w);
        break;
      }
      case xb::xdi::kMagneticField: {
        // Horizontal field towards magnetic north, in the body frame.
        // FLU: (0.4 sin yaw, 0.4 cos yaw, -0.9); FRD flips y and z.
        const double m[3] = {0.4 * std::sin(yaw), (ned ? -0.4 : 0.4) * std::cos(yaw), ned ? 0.9 : -0.9};
        xb::appendItem(p, kind(xb::xdi::kMagneticField), m);
        break;
      }
      case xb::xdi::kStatusWord: xb::appendItemU32(p, xb::xdi::kStatusWord, 0x3); break;
      default: break;
    }
  }
  return p;
}

void XsensDevice::emitSamples(TimePoint until) {
  if (!measuring_ && !awake_acked_ && power_on_ != TimePoint{} && until > wakeup_deadline_ &&
      wakeup_deadline_ != TimePoint{}) {
    // Nobody acknowledged the WakeUp: measure with the stored outputs.
    measuring_ = true;
    next_sample_ = static_cast<std::uint64_t>(std::ceil(toSeconds(wakeup_deadline_ - power_on_) * rateHz()));
    wakeup_deadline_ = TimePoint{};
  }
  while (measuring_ && !silent_) {
    const TimePoint t = sampleTime(next_sample_);
    if (t > until) return;
    const std::uint64_t k = next_sample_++;
    if (drop_samples_ > 0) {
      --drop_samples_;
      continue;
    }
    if (inject_overflow_) {
      inject_overflow_ = false;
      const std::uint8_t code = 0x29;
      send(t, xb::mid::kError, {&code, 1});
    }
    send(t, xb::mid::kMtData2, samplePayload(k));
    ++samples_sent_;
  }
}

void XsensDevice::transmitDue(TimePoint now, std::vector<std::uint8_t>& out) {
  emitSamples(now);
  while (!out_.empty() && out_.front().due <= now) {
    out.insert(out.end(), out_.front().bytes.begin(), out_.front().bytes.end());
    out_.pop_front();
  }
}

TimePoint XsensDevice::nextDue() const {
  TimePoint next = out_.empty() ? TimePoint::max() : out_.front().due;
  if (measuring_ && !silent_) next = std::min(next, sampleTime(next_sample_));
  if (!measuring_ && !awake_acked_ && wakeup_deadline_ != TimePoint{}) next = std::min(next, wakeup_deadline_);
  return next;
}

}  // namespace usard::emulators
