#include "usard/drivers/hokuyo/hokuyo_laser.hpp"

#include <cmath>
#include <limits>

namespace usard::drivers::hokuyo {

HokuyoLaser::HokuyoLaser(std::string backend, TransportFactory open_transport, ScipSessionOptions options,
                         Publisher& publisher)
    : backend_(std::move(backend)),
      open_transport_(std::move(open_transport)),
      options_(std::move(options)),
      publisher_(publisher) {}

Status HokuyoLaser::open() {
  publisher_.core().setState(hal::DeviceState::kOpening);
  session_.reset();
  transport_.reset();
  auto transport = open_transport_();
  if (!transport) return fail(transport.error());
  transport_ = std::move(*transport);
  session_ = std::make_unique<ScipSession>(*transport_, publisher_.core().clock(), options_);
  warnings_seen_ = 0;
  bad_scans_seen_ = 0;
  streaming_reported_ = false;
  if (auto started = session_->start(); !started) return fail(started.error());
  return {};
}

hal::StepResult HokuyoLaser::step(const std::stop_token& stop) noexcept {
  if (!session_) return hal::StepResult::kFailed;
  // Wait at most one scan period (25 ms on UTM/UST, 100 ms on URG).
  const double period_s = session_->parameters().scanPeriodS();
  const Duration max_wait = period_s > 0
                                ? std::min<Duration>(durationFromSeconds(period_s), std::chrono::milliseconds(50))
                                : std::chrono::milliseconds(20);
  const Status status = session_->step(max_wait, [&](const ScipScan& scan) { publishScan(scan, stop); });
  reportHealth();
  if (!status) {
    publisher_.core().noteError(status.error().message);
    return hal::StepResult::kFailed;
  }
  if (session_->state() == ScipSession::State::kStreaming) {
    // No scan whose step 0 is older than two periods plus the link's slack
    // can still arrive: fusion need not wait for one.
    const Duration bound = 2 * durationFromSeconds(period_s) + session_->scanLatency() + std::chrono::milliseconds(20);
    publisher_.advanceWatermark(publisher_.core().clock().now() - bound);
  }
  return hal::StepResult::kOk;
}

void HokuyoLaser::publishScan(const ScipScan& scan, const std::stop_token& stop) noexcept {
  const SensorParameters& p = session_->parameters();
  const std::uint32_t cluster = session_->options().cluster;
  const double step_rad = p.stepAngleRad();
  const double step_s = p.scanPeriodS() / p.steps_per_turn;
  hal::LaserScan& out = publisher_.draft();
  const std::size_t beams = std::min(scan.data->ranges_mm.size(), hal::LaserScan::kMaxBeams);
  out.beam_count = static_cast<std::uint32_t>(beams);
  // A cluster's angle is the middle of its steps.
  const double first = session_->firstStep() + (cluster - 1) / 2.0;
  out.angle_min_rad = static_cast<float>((first - p.front_step) * step_rad);
  out.angle_increment_rad = static_cast<float>(cluster * step_rad);
  out.time_increment_s = static_cast<float>(cluster * step_s);
  out.scan_time_s = static_cast<float>(p.scanPeriodS() * (session_->options().interval + 1));
  out.range_min_m = static_cast<float>(p.min_range_mm) * 1e-3F;
  out.range_max_m = static_cast<float>(p.max_range_mm) * 1e-3F;
  const bool has_intensity = scan.data->intensities.size() == beams;
  for (std::size_t i = 0; i < beams; ++i) {
    const std::uint32_t mm = scan.data->ranges_mm[i];
    out.ranges[i] = isReturn(mm, p) ? static_cast<float>(mm) * 1e-3F : std::numeric_limits<float>::infinity();
    out.intensities[i] = has_intensity ? static_cast<float>(scan.data->intensities[i]) : 0.0F;
  }
  // The message's time is its first beam's, as in sensor_msgs/LaserScan.
  const TimePoint first_beam = scan.step0_time + durationFromSeconds(first * step_s);
  (void)publisher_.publish(first_beam, scan.device_ns, stop);
}

void HokuyoLaser::reportHealth() noexcept {
  hal::DeviceHealth& health = publisher_.core().health();
  const ScipSession& s = *session_;
  if (s.state() == ScipSession::State::kStreaming && !streaming_reported_) {
    publisher_.core().setState(hal::DeviceState::kStreaming);
    streaming_reported_ = true;
    health.setDeviceInfo(s.identity());
  }
  if (s.warnings() != warnings_seen_) {
    warnings_seen_ = s.warnings();
    publisher_.core().noteError(s.lastWarning());
  }
  const std::uint64_t lost = s.badScans() + s.faultStatuses();
  if (lost != bad_scans_seen_) {
    publisher_.core().countDeviceDrops(lost - bad_scans_seen_);
    bad_scans_seen_ = lost;
  }
  const DeviceClockMapper& clock = s.clockMapper();
  if (clock.valid()) {
    health.clock_drift_ppm.store(clock.driftEstimated() ? clock.driftPpm() : std::nan(""), std::memory_order_relaxed);
    health.clock_jitter_ms.store(clock.meanExcessDelayS() * 1e3, std::memory_order_relaxed);
    health.clock_jumps.store(clock.jumps(), std::memory_order_relaxed);
    health.clock_latency_ms.store(toSeconds(s.scanLatency()) * 1e3, std::memory_order_relaxed);
    health.clock_source.store(s.latencyFromRoundTrips() ? hal::ClockSource::kRoundTrips : hal::ClockSource::kStream,
                              std::memory_order_relaxed);
  }
}

void HokuyoLaser::close() noexcept {
  if (session_) session_->stop();
  if (transport_) transport_->close();
  session_.reset();
  transport_.reset();
}

}  // namespace usard::drivers::hokuyo
