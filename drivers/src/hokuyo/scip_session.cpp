#include "usard/drivers/hokuyo/scip_session.hpp"

#include <algorithm>

namespace usard::drivers::hokuyo {
namespace {

constexpr std::size_t kReadChunk = 4096;

std::string_view trimmed(std::string_view s) {
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  return s;
}

}  // namespace

ScipSession::ScipSession(ByteTransport& transport, const hal::Clock& clock, ScipSessionOptions options)
    : transport_(transport), clock_(clock), options_(std::move(options)), buffer_(kReadChunk), mapper_([] {
        DeviceClockOptions o;
        o.device_resolution = std::chrono::milliseconds(1);
        o.capacity = 4096;  // 60 s at 40 Hz, with room
        return o;
      }()) {}

Duration ScipSession::scanPeriod() const noexcept {
  return durationFromSeconds(params_.scanPeriodS());
}

void ScipSession::warn(std::string message) {
  ++warnings_;
  last_warning_ = std::move(message);
}

Status ScipSession::send(std::string_view command) {
  last_command_ = std::string(command);
  command_sent_ = clock_.now();
  const auto* bytes = reinterpret_cast<const std::uint8_t*>(command.data());
  return transport_.write({bytes, command.size()});
}

Status ScipSession::start() {
  encoding_ = encodingOf(options_.measurement);
  if (!encoding_ || options_.measurement.size() != 2 || options_.measurement[0] != 'M' || encoding_->multi_echo)
    return fail(Error::config("measurement '" + options_.measurement + "' is not MD, ME or MS"));
  if (options_.cluster < 1 || options_.cluster > 99) return fail(Error::config("cluster must be 1..99"));
  if (options_.interval > 9) return fail(Error::config("interval must be 0..9"));
  state_ = State::kStopping;
  assembler_.clear();
  transport_.flushInput();
  resends_ = 0;
  tried_scip2_ = false;
  round_trips_.clear();
  tm_offset_.reset();
  latency_fixed_ = false;
  latency_from_round_trips_ = false;
  unwrap_.reset();
  mapper_.reset();
  bad_in_a_row_ = 0;
  return send("QT\n");
}

void ScipSession::stop() noexcept {
  if (state_ == State::kFailed) return;
  const char qt[] = "QT\n";
  (void)transport_.write({reinterpret_cast<const std::uint8_t*>(qt), 3});
}

Status ScipSession::sendNext(std::string_view command) {
  resends_ = 0;
  return send(command);
}

Status ScipSession::startStream() {
  state_ = State::kLaserOn;
  return sendNext("BM\n");
}

Status ScipSession::startMeasurement() {
  measurement_echo_ =
      measurementCommand(options_.measurement, first_step_, last_step_, options_.cluster, options_.interval, 0);
  // Until the round trips say better: the scan leaves when its last step
  // is measured.
  latency_ = durationFromSeconds(params_.scanPeriodS() * (last_step_ + 1) / params_.steps_per_turn);
  state_ = State::kStartingStream;
  const Status sent = sendNext(measurement_echo_);
  measurement_echo_.pop_back();  // the LF
  return sent;
}

Status ScipSession::handle(const ReplyAssembler::Block& /*block*/, const ScipReply& reply, TimePoint now,
                           const ScipScan** scan) {
  const std::string_view command = reply.command();
  const bool ok = reply.has_status && reply.status.is("00");
  const auto refused = [&](std::string_view what) {
    return fail(Error::protocol(std::string(what) + " refused: " + describeStatus(command, reply.status)));
  };
  switch (state_) {
    case State::kStopping:
      if (command != "QT") {
        ++ignored_replies_;  // scans of a stream left running
        return {};
      }
      if (reply.legacy_status == 'E' && !tried_scip2_) {
        tried_scip2_ = true;
        state_ = State::kSwitchingProtocol;
        return sendNext("SCIP2.0\n");
      }
      if (!ok) return refused("QT");
      // RS: back to the power-on settings (motor speed, bit rate) that a
      // previous client may have changed.
      if (!options_.reset_on_start) {
        state_ = State::kVersion;
        return sendNext("VV\n");
      }
      state_ = State::kResetting;
      return sendNext("RS\n");

    case State::kResetting:
      if (command != "RS") {
        ++ignored_replies_;
        return {};
      }
      if (!ok) warn("RS: " + describeStatus("RS", reply.status) + "; keeping the sensor's current settings");
      state_ = State::kVersion;
      return sendNext("VV\n");

    case State::kSwitchingProtocol:
      if (reply.echo != "SCIP2.0") {
        ++ignored_replies_;
        return {};
      }
      state_ = State::kStopping;
      return sendNext("QT\n");

    case State::kVersion: {
      if (command != "VV") {
        ++ignored_replies_;
        return {};
      }
      if (!ok) return refused("VV");
      std::string product;
      std::string serial;
      std::string firmware;
      std::string protocol;
      for (const KeyValue& kv : parseKeyValues(reply)) {
        if (kv.key == "PROD") product = kv.value;
        if (kv.key == "SERI") serial = kv.value;
        if (kv.key == "FIRM") firmware = kv.value;
        if (kv.key == "PROT") protocol = kv.value;
      }
      identity_ = product + ", serial " + serial + ", firmware " + firmware + ", " + protocol;
      state_ = State::kParameters;
      return sendNext("PP\n");
    }

    case State::kParameters: {
      if (command != "PP") {
        ++ignored_replies_;
        return {};
      }
      if (!ok) return refused("PP");
      std::string why;
      const auto params = parseParameters(parseKeyValues(reply), &why);
      if (!params) return fail(Error::protocol(why));
      params_ = *params;
      first_step_ = options_.first_step.value_or(params_.first_step);
      last_step_ = options_.last_step.value_or(params_.last_step);
      if (last_step_ > params_.last_step || first_step_ > last_step_)
        return fail(Error::config("steps " + std::to_string(first_step_) + ".." + std::to_string(last_step_) +
                                  " are outside the sensor's " + std::to_string(params_.first_step) + ".." +
                                  std::to_string(params_.last_step)));
      const std::uint32_t beams = (last_step_ - first_step_) / options_.cluster + 1;
      if (beams > hal::LaserScan::kMaxBeams)
        return fail(Error::config(std::to_string(beams) + " beams per scan; at most " +
                                  std::to_string(hal::LaserScan::kMaxBeams) + " fit a LaserScan"));
      state_ = State::kStatus;
      return sendNext("II\n");
    }

    case State::kStatus: {
      if (command != "II") {
        ++ignored_replies_;
        return {};
      }
      if (ok) {
        for (const KeyValue& kv : parseKeyValues(reply)) {
          if (kv.key == "STAT") identity_ += ", status: " + kv.value;
        }
      } else {
        warn("II: " + describeStatus("II", reply.status));
      }
      if (options_.time_sync_round_trips <= 0) return startStream();
      state_ = State::kTimeAdjustOn;
      return sendNext("TM0\n");
    }

    case State::kTimeAdjustOn:
      if (command != "TM") {
        ++ignored_replies_;
        return {};
      }
      if (!(ok || (reply.has_status && reply.status.is("02")))) {
        warn("no clock round trips (TM0: " + describeStatus("TM0", reply.status) + "); latency from the geometry");
        return startStream();
      }
      state_ = State::kTimeAdjust;
      return sendNext("TM1\n");

    case State::kTimeAdjust:
      if (command != "TM") {
        ++ignored_replies_;
        return {};
      }
      if (ok && reply.bad_data_sums == 0 && reply.data.size() == 1 && reply.data[0].size() == 4) {
        if (const auto ms = decodeScip(reply.data[0])) {
          round_trips_.push_back({command_sent_, now, unwrap_.unwrap(*ms) * 1'000'000});
        }
      } else {
        warn("a TM1 reply was unusable");
      }
      if (static_cast<int>(round_trips_.size()) < options_.time_sync_round_trips) return sendNext("TM1\n");
      state_ = State::kTimeAdjustOff;
      return sendNext("TM2\n");

    case State::kTimeAdjustOff:
      if (command != "TM") {
        ++ignored_replies_;
        return {};
      }
      tm_offset_ = estimateOffset(round_trips_.data(), round_trips_.size(), std::chrono::milliseconds(1));
      if (tm_offset_) tm_device_ns_ = round_trips_.back().device_ns;
      return startStream();

    case State::kLaserOn:
      if (command != "BM") {
        ++ignored_replies_;
        return {};
      }
      // 02: the laser was on already. 01: it cannot be switched on.
      if (reply.has_status && reply.status.is("01")) return refused("BM (laser malfunction)");
      if (!ok && !(reply.has_status && reply.status.is("02"))) warn("BM: " + describeStatus("BM", reply.status));
      return startMeasurement();

    case State::kStartingStream:
      if (command != std::string_view(options_.measurement)) {
        ++ignored_replies_;
        return {};
      }
      if (!ok) return refused(measurement_echo_);
      state_ = State::kStreaming;
      last_scan_arrival_ = now;
      bad_in_a_row_ = 0;
      return {};

    case State::kStreaming: return handleStreaming(reply, now, scan);

    case State::kFailed: return failure_;
  }
  return {};
}

Status ScipSession::handleStreaming(const ScipReply& reply, TimePoint now, const ScipScan** scan) {
  if (reply.command() != std::string_view(options_.measurement)) {
    ++ignored_replies_;
    return {};
  }
  // Any reply to the measurement shows the sensor is alive; a sensor that
  // reports faults is not stalled (the bad-scan budget covers it).
  last_scan_arrival_ = now;
  const bool data = reply.has_status && (reply.status.is("99") || (reply.status.is("98") && !reply.data.empty()));
  if (!data) {
    ++bad_in_a_row_;
    if (reply.has_status && isHardwareFault(reply.status)) ++fault_statuses_;
    if (!reply.has_status || !reply.status.is("98")) warn(describeStatus(reply.command(), reply.status));
    return {};
  }
  if (const auto error = decodeScan(reply, *encoding_, hal::LaserScan::kMaxBeams, scan_)) {
    ++bad_scans_;
    ++bad_in_a_row_;
    warn(std::string(toString(*error)));
    return {};
  }
  const std::size_t expected = (last_step_ - first_step_) / options_.cluster + 1;
  if (scan_.ranges_mm.size() != expected) {
    ++bad_scans_;
    ++bad_in_a_row_;
    warn("a scan had " + std::to_string(scan_.ranges_mm.size()) + " steps, not " + std::to_string(expected));
    return {};
  }
  bad_in_a_row_ = 0;
  const std::int64_t device_ns = unwrap_.unwrap(scan_.timestamp_ms) * 1'000'000;
  if (mapper_.add(device_ns, now) == DeviceClockMapper::Update::kJumped) {
    // The round trips were against the clock before the jump.
    tm_offset_.reset();
    latency_fixed_ = false;
    latency_from_round_trips_ = false;
    warn("the sensor clock jumped; its mapping restarted");
  }
  const TimePoint envelope = *mapper_.toHost(device_ns);
  if (tm_offset_ && !latency_fixed_) {
    // The envelope holds the scan's latency (step 0 to arrival); the round
    // trips hold none. Their difference, once the envelope has 10 s of
    // scans, is that latency; afterwards the envelope alone follows drift.
    const double since_tm_s = static_cast<double>(device_ns - tm_device_ns_) * 1e-9;
    const auto drift_ns = static_cast<std::int64_t>(mapper_.driftPpm() * 1e-6 * since_tm_s * 1e9);
    // A stamp d means the scan began in [d, d + 1 ms): the middle, as the
    // envelope assumes too.
    const std::int64_t half_tick_ns = 500'000;
    const Duration latency{toNanos(envelope) - (device_ns + half_tick_ns + tm_offset_->offset_ns + drift_ns)};
    if (latency >= Duration::zero() && latency <= 2 * scanPeriod()) {
      latency_ = latency;
      latency_from_round_trips_ = true;
    }
    if (since_tm_s >= 10.0) latency_fixed_ = true;
  }
  event_ = {&scan_, device_ns, envelope - latency_};
  *scan = &event_;
  return {};
}

Status ScipSession::checkTimeouts(TimePoint now) {
  if (state_ == State::kStreaming) {
    const Duration period = scanPeriod() * (options_.interval + 1);
    const Duration limit = std::max<Duration>(period * options_.stall_periods, std::chrono::milliseconds(100));
    if (now - last_scan_arrival_ > limit)
      return fail(Error::unavailable("no scan for " + std::to_string((now - last_scan_arrival_).count() / 1'000'000) +
                                     " ms: the sensor stalled"));
    if (bad_in_a_row_ > options_.max_bad_scans_in_a_row)
      return fail(Error::protocol(std::to_string(bad_in_a_row_) + " bad scans in a row (last: " + last_warning_ + ")"));
    return {};
  }
  if (state_ == State::kFailed || now - command_sent_ <= options_.command_timeout) return {};
  const std::string command(trimmed(std::string_view(last_command_).substr(0, last_command_.size() - 1)));
  if (resends_ < 1) {
    ++resends_;
    return send(last_command_);
  }
  if (state_ == State::kStopping)
    return fail(Error::unavailable("no answer to QT, twice in " +
                                   std::to_string(options_.command_timeout.count() / 1'000'000) +
                                   " ms (is it powered, a SCIP 2.0 sensor, on this port?)"));
  return fail(Error::unavailable("no reply to " + command + " within " +
                                 std::to_string(options_.command_timeout.count() / 1'000'000) + " ms, twice"));
}

}  // namespace usard::drivers::hokuyo
