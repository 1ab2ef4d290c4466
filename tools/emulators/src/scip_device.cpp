#include "usard/emulators/scip_device.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "usard/drivers/hokuyo/scip_codec.hpp"

namespace usard::emulators {

using drivers::hokuyo::encodeReply;
using drivers::hokuyo::encodeScanData;
using drivers::hokuyo::encodeScip;
using drivers::hokuyo::scipSum;

ScipModel urg04lx() {
  return {"URG-04LX(Hokuyo Automatic Co.,Ltd.)", 20, 5600, 1024, 44, 725, 384, 600, true, true, true};
}
ScipModel utm30lx() {
  return {"UTM-30LX", 23, 30000, 1440, 0, 1080, 540, 2400, false, false, true};
}
ScipModel ust10lx() {
  return {"UST-10LX", 20, 30000, 1440, 0, 1080, 540, 2400, false, false, false};
}

ScipDevice::ScipDevice(ScipDeviceOptions options) : options_(std::move(options)), rng_(options_.seed) {
  scip2_ = !options_.model.scip11_at_boot;
  // The motor's phase against the clock's millisecond ticks is arbitrary.
  motor_phase_ = Duration(std::uniform_int_distribution<std::int64_t>(100'000, 24'900'000)(rng_));
}

void ScipDevice::powerCycle(TimePoint now) {
  const ScipDeviceOptions options = options_;
  const auto seed = rng_();
  const std::vector<SentScan> sent = sent_scans_;
  *this = ScipDevice(options);
  rng_.seed(seed);
  sent_scans_ = sent;
  clock_epoch_ = now;
}

void ScipDevice::connectionClosed(TimePoint /*now*/) {
  streaming_ = false;
  laser_on_ = false;
  time_adjust_ = false;
  out_.clear();
  line_.clear();
}

double ScipDevice::sensorClockMs(TimePoint t) const {
  return options_.clock_start_ms + toSeconds(t - clock_epoch_) * 1e3 * (1 + options_.clock_drift_ppm * 1e-6);
}

std::uint32_t ScipDevice::stampAt(TimePoint t) const {
  const double ms = std::floor(sensorClockMs(t));
  return static_cast<std::uint32_t>(static_cast<std::int64_t>(ms) & 0xFFFFFF);
}

TimePoint ScipDevice::scanStep0(std::uint64_t index) const {
  // The motor turns at the nominal rate of the sensor's own clock.
  const double period_s = 60.0 / options_.model.rpm / (1 + options_.clock_drift_ppm * 1e-6);
  return clock_epoch_ + motor_phase_ + durationFromSeconds(period_s * static_cast<double>(index));
}

std::uint32_t ScipDevice::rangeAt(std::uint32_t step, const ScipModel& model) {
  // A 6 m x 4 m room around the sensor, off centre, and a few in-data error
  // codes (values below DMIN) where glass would be.
  if (step % 97 == 13) return model.dmin_mm > 1 ? model.dmin_mm - 1 : 0;
  const double angle = (static_cast<double>(step) - model.afrt) * 2 * std::numbers::pi / model.ares;
  const double c = std::cos(angle);
  const double s = std::sin(angle);
  double r = 1e9;
  if (c > 1e-9) r = std::min(r, 3.5 / c);
  if (c < -1e-9) r = std::min(r, -2.5 / c);
  if (s > 1e-9) r = std::min(r, 1.5 / s);
  if (s < -1e-9) r = std::min(r, -2.5 / s);
  return std::min<std::uint32_t>(static_cast<std::uint32_t>(r * 1000), model.dmax_mm);
}

void ScipDevice::queue(TimePoint due, std::string bytes) {
  if (!pending_garbage_.empty()) {
    bytes = pending_garbage_ + bytes;
    pending_garbage_.clear();
  }
  // Bytes leave in order: never before what is already queued.
  if (!out_.empty()) due = std::max(due, out_.back().due);
  out_.push_back({due, std::move(bytes)});
}

void ScipDevice::receive(std::span<const std::uint8_t> bytes, TimePoint now) {
  for (const std::uint8_t b : bytes) {
    if (b == '\n' || b == '\r') {
      if (!line_.empty()) handleLine(line_, now);
      line_.clear();
      continue;
    }
    if (line_.size() < 256) line_.push_back(static_cast<char>(b));
  }
}

namespace {

bool digits(std::string_view s, std::uint32_t& out) {
  if (s.empty()) return false;
  for (const char c : s)
    if (c < '0' || c > '9') return false;
  return std::from_chars(s.data(), s.data() + s.size(), out).ec == std::errc{};
}

std::string keyValue(const std::string& key, const std::string& value) {
  // The sum over "KEY:value", as URG firmware sends it.
  const std::string text = key + ":" + value;
  return text + ";" + scipSum(text) + "\n";
}

}  // namespace

void ScipDevice::handleLine(const std::string& line, TimePoint now) {
  if (silent_) return;
  ++commands_;
  const TimePoint due = now + options_.reply_latency;
  const std::string_view text(line);
  const auto semicolon = text.find(';');
  const std::string_view body = text.substr(0, semicolon);
  if (semicolon != std::string_view::npos && text.size() - semicolon - 1 > 16) {
    queue(due, encodeReply(line, "0G"));
    return;
  }
  if (body == "SCIP2.0") {
    scip2_ = true;
    queue(due, line + "\n0\n\n");
    return;
  }
  if (!scip2_) {
    queue(due, line + "\nE\n\n");
    return;
  }
  const std::string_view code = body.substr(0, 2);
  // Identity and parameter queries while streaming break the stream on real
  // units (urg_node's update_laser_status): the emulator does the same.
  const bool query = code == "VV" || code == "PP" || code == "II";
  if (query && streaming_) streaming_ = false;

  if (code == "QT") {
    streaming_ = false;
    laser_on_ = false;
    queue(due, encodeReply(line, "00"));
  } else if (code == "RS" || code == "RT") {
    streaming_ = false;
    laser_on_ = false;
    time_adjust_ = false;
    options_.clock_start_ms = 0;
    clock_epoch_ = now;
    queue(due, encodeReply(line, "00"));
  } else if (code == "RB") {
    if (now - rb_armed_at_ <= std::chrono::seconds(1)) {
      // The sensor reboots: its clock starts again when it is back.
      powerCycle(now + std::chrono::milliseconds(500));
      queue(due, encodeReply(line, "00"));
    } else {
      rb_armed_at_ = now;
      queue(due, encodeReply(line, "01"));
    }
  } else if (code == "BM") {
    queue(due, encodeReply(line, laser_on_ ? "02" : "00"));
    laser_on_ = true;
  } else if (code == "VV") {
    std::string reply = line + "\n00P\n";
    reply += keyValue("VEND", "Hokuyo Automatic Co.,Ltd.");
    reply += keyValue("PROD", options_.model.name);
    reply += keyValue("FIRM", "1.1.0(2026-12-01)");
    reply += keyValue("PROT", "SCIP 2.0");
    reply += keyValue("SERI", "H0000042");
    queue(due, reply + "\n");
  } else if (code == "PP") {
    const ScipModel& m = options_.model;
    std::string reply = line + "\n00P\n";
    reply += keyValue("MODL", m.name);
    reply += keyValue("DMIN", std::to_string(m.dmin_mm));
    reply += keyValue("DMAX", std::to_string(m.dmax_mm));
    reply += keyValue("ARES", std::to_string(m.ares));
    reply += keyValue("AMIN", std::to_string(m.amin));
    reply += keyValue("AMAX", std::to_string(m.amax));
    reply += keyValue("AFRT", std::to_string(m.afrt));
    reply += keyValue("SCAN", std::to_string(m.rpm));
    queue(due, reply + "\n");
  } else if (code == "II") {
    std::string reply = line + "\n00P\n";
    reply += keyValue("MODL", options_.model.name);
    reply += keyValue("LASR", laser_on_ ? "ON" : "OFF");
    reply += keyValue("SCSP", "Initial(" + std::to_string(options_.model.rpm) + "[rpm])");
    reply += keyValue("MESM", "Measuring by Normal Mode");
    reply += keyValue("SBPS", "USB only");
    char time[16];
    if (options_.model.ii_time_hex) {
      std::snprintf(time, sizeof time, "%06X", stampAt(now));
    } else {
      std::snprintf(time, sizeof time, "%s", encodeScip(stampAt(now), 4).c_str());
    }
    reply += keyValue("TIME", time);
    reply += keyValue("STAT", "Stable 000 no error.");
    queue(due, reply + "\n");
  } else if (code == "TM") {
    const char mode = body.size() >= 3 ? body[2] : '?';
    if (mode == '0') {
      if (streaming_) {
        queue(due, encodeReply(line, "10"));
      } else {
        queue(due, encodeReply(line, time_adjust_ ? "02" : "00"));
        time_adjust_ = true;
      }
    } else if (mode == '1') {
      if (!time_adjust_) {
        queue(due, encodeReply(line, "04"));
      } else {
        // The clock is read when the command is handled, half the reply
        // latency after it arrived.
        queue(due, encodeReply(line, "00", {encodeScip(stampAt(now + options_.reply_latency / 2), 4)}));
      }
    } else if (mode == '2') {
      queue(due, encodeReply(line, time_adjust_ ? "00" : "03"));
      time_adjust_ = false;
    } else {
      queue(due, encodeReply(line, "01"));
    }
  } else if (code == "SS") {
    std::uint32_t rate = 0;
    if (!options_.model.supports_ss) {
      queue(due, encodeReply(line, "0F"));
    } else if (!digits(body.substr(2), rate)) {
      queue(due, encodeReply(line, "01"));
    } else {
      const bool valid = rate == 19200 || rate == 38400 || rate == 57600 || rate == 115200 || rate == 250000 ||
                         rate == 500000 || rate == 750000;
      queue(due, encodeReply(line, valid ? "00" : "02"));
    }
  } else if (code == "MD" || code == "MS" || code == "ME" || code == "GD" || code == "GS" || code == "GE") {
    const bool continuous = code[0] == 'M';
    const std::size_t expected = continuous ? 15 : 12;
    std::uint32_t first = 0;
    std::uint32_t last = 0;
    std::uint32_t cluster = 0;
    std::uint32_t interval = 0;
    std::uint32_t scans = 0;
    if (body.size() != expected) {
      queue(due, encodeReply(line, "0C"));
      return;
    }
    if (!digits(body.substr(2, 4), first)) return queue(due, encodeReply(line, "01"));
    if (!digits(body.substr(6, 4), last)) return queue(due, encodeReply(line, "02"));
    if (!digits(body.substr(10, 2), cluster)) return queue(due, encodeReply(line, "03"));
    if (last > options_.model.amax) return queue(due, encodeReply(line, "04"));
    if (last < first) return queue(due, encodeReply(line, "05"));
    if (continuous) {
      if (!digits(body.substr(12, 1), interval)) return queue(due, encodeReply(line, "06"));
      if (!digits(body.substr(13, 2), scans)) return queue(due, encodeReply(line, "07"));
    } else if (!laser_on_) {
      return queue(due, encodeReply(line, "10"));
    }
    md_code_ = std::string(code);
    md_tag_ = semicolon == std::string_view::npos ? std::string() : std::string(text.substr(semicolon));
    md_first_ = first;
    md_last_ = last;
    md_cluster_ = std::max<std::uint32_t>(cluster, 1);
    md_interval_ = interval;
    md_forever_ = !continuous ? false : scans == 0;
    md_remaining_ = continuous ? static_cast<int>(scans) : 1;
    if (continuous) {
      queue(due, encodeReply(line, "00"));
      laser_on_ = true;
    }
    streaming_ = true;
    scans_seen_ = 0;
    // The first scan to send is the first whose step 0 comes after now.
    const double period_s = 60.0 / options_.model.rpm / (1 + options_.clock_drift_ppm * 1e-6);
    next_scan_index_ =
        static_cast<std::uint64_t>(std::max(0.0, std::ceil(toSeconds(now - clock_epoch_ - motor_phase_) / period_s)));
  } else {
    queue(due, encodeReply(line, "0E"));
  }
}

void ScipDevice::injectStatus(std::string code, int scans) {
  injected_status_ = std::move(code);
  injected_scans_ = scans;
}

std::string ScipDevice::scanReply(std::uint32_t stamp_ms) {
  // The echo carries the scans still to come in place of the count.
  std::string echo = md_code_;
  char params[24];
  if (md_code_[0] == 'M') {
    const int remaining = md_forever_ ? 0 : md_remaining_;
    std::snprintf(params, sizeof params, "%04u%04u%02u%01u%02d", md_first_, md_last_, md_cluster_, md_interval_,
                  remaining);
  } else {
    std::snprintf(params, sizeof params, "%04u%04u%02u", md_first_, md_last_, md_cluster_);
  }
  echo += params;
  echo += md_tag_;
  if (injected_scans_ > 0) {
    --injected_scans_;
    if (injected_scans_ == 0) send_recovered_ = true;
    return encodeReply(echo, injected_status_);
  }
  const char* status = md_code_[0] == 'M' ? "99" : "00";
  if (send_recovered_) {
    send_recovered_ = false;
    status = "98";
  }
  std::vector<std::uint32_t> values;
  const bool intensity = md_code_[1] == 'E';
  for (std::uint32_t step = md_first_; step <= md_last_; step += md_cluster_) {
    std::uint32_t r = std::numeric_limits<std::uint32_t>::max();
    for (std::uint32_t k = step; k < std::min(step + md_cluster_, md_last_ + 1); ++k)
      r = std::min(r, rangeAt(k, options_.model));  // a cluster reports its nearest
    values.push_back(md_code_[1] == 'S' ? std::min<std::uint32_t>(r, 4095) : r);
    if (intensity) values.push_back(1000 + step % 500);
  }
  std::string reply = encodeReply(echo, status, encodeScanData(stamp_ms, values, md_code_[1] == 'S' ? 2 : 3));
  if (truncate_next_ > 0) {
    reply.resize(std::min(reply.size(), truncate_next_));
    truncate_next_ = 0;
  }
  return reply;
}

void ScipDevice::scheduleScans(TimePoint until) {
  const ScipModel& m = options_.model;
  const double period_s = 60.0 / m.rpm / (1 + options_.clock_drift_ppm * 1e-6);
  const auto data_done = durationFromSeconds(period_s * (m.amax + 1) / m.ares);
  std::uniform_int_distribution<std::int64_t> jitter(0, std::max<std::int64_t>(options_.scan_jitter.count(), 0));
  while (streaming_) {
    const TimePoint step0 = scanStep0(next_scan_index_);
    const TimePoint leaves = step0 + data_done + options_.scan_latency;
    if (leaves > until) return;
    ++next_scan_index_;
    if (silent_) continue;
    if (scans_seen_++ % (md_interval_ + 1) != 0) continue;
    if (!md_forever_) --md_remaining_;
    const std::uint32_t stamp = stampAt(step0);
    sent_scans_.push_back({step0, stamp});
    queue(leaves + Duration(jitter(rng_)), scanReply(stamp));
    if (!md_forever_ && md_remaining_ <= 0) streaming_ = false;
  }
}

void ScipDevice::transmitDue(TimePoint now, std::vector<std::uint8_t>& out) {
  scheduleScans(now);
  while (!out_.empty() && out_.front().due <= now) {
    out.insert(out.end(), out_.front().bytes.begin(), out_.front().bytes.end());
    out_.pop_front();
  }
}

TimePoint ScipDevice::nextDue() const {
  TimePoint next = out_.empty() ? TimePoint::max() : out_.front().due;
  if (streaming_ && !silent_) {
    const ScipModel& m = options_.model;
    const double period_s = 60.0 / m.rpm / (1 + options_.clock_drift_ppm * 1e-6);
    const TimePoint leaves =
        scanStep0(next_scan_index_) + durationFromSeconds(period_s * (m.amax + 1) / m.ares) + options_.scan_latency;
    next = std::min(next, leaves);
  }
  return next;
}

}  // namespace usard::emulators
