#include "usard/daemon/detection_log.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include <fmt/format.h>

#include "usard/daemon/persistence.hpp"

namespace usard::daemon {
namespace {

constexpr auto kWriterIdleWait = std::chrono::milliseconds(100);

std::string_view kindName(hal::Detection::Kind k) noexcept {
  switch (k) {
    case hal::Detection::Kind::kPerson: return "person";
    case hal::Detection::Kind::kHotspot: return "hotspot";
    case hal::Detection::Kind::kSign: return "sign";
  }
  return "?";
}

std::string_view distanceSourceName(worldmodel::DistanceSource s) noexcept {
  switch (s) {
    case worldmodel::DistanceSource::kLaser: return "laser";
    case worldmodel::DistanceSource::kBoxPrior: return "box_prior";
    case worldmodel::DistanceSource::kNone: return "none";
  }
  return "?";
}

/// A number for JSON: NaN and infinities become null.
std::string num(double v, int digits = 4) {
  return std::isfinite(v) ? fmt::format("{:.{}f}", v, digits) : std::string("null");
}

}  // namespace

std::string hypothesisRecordLine(const HypothesisRecord& r) {
  std::string line = fmt::format(
      R"({{"t":{},"sensor":"{}","kind":"{}","class":"{}","box":[{},{},{},{}],"detector_score":{},"probability":{},)",
      num(r.time_s, 3), worldmodel::sensorName(r.sensor), kindName(r.kind), worldmodel::objectClassName(r.object_class),
      num(r.box[0], 1), num(r.box[1], 1), num(r.box[2], 1), num(r.box[3], 1), num(r.detector_score),
      r.probability < 0.0F ? std::string("null") : num(r.probability));
  if (r.kind == hal::Detection::Kind::kHotspot) {
    line += fmt::format(R"("mean_celsius":{},"hotter_border_share":{},)", num(r.mean_celsius, 2),
                        num(r.hotter_border_share, 3));
  }
  line +=
      fmt::format(R"("s":{},"z":{{"d_m":{},"bearing_rad":{},"elevation_rad":{}}},"z_sigma":[{},{},{}],)", num(r.score),
                  num(r.z[0], 3), num(r.z[1]), num(r.z[2]), num(r.z_sigma[0], 3), num(r.z_sigma[1]), num(r.z_sigma[2]));
  line += fmt::format(R"("distance":"{}",)", distanceSourceName(r.distance_source));
  if (r.distance_source == worldmodel::DistanceSource::kLaser) {
    line += fmt::format(R"("laser_range_m":{},)", num(r.laser_range_m, 3));
  }
  if (r.placed) {
    line += fmt::format(R"("map_xyz":[{},{},{}],)", num(r.map_position[0], 3), num(r.map_position[1], 3),
                        num(r.map_position[2], 3));
  }
  line += fmt::format(R"("outcome":"{}",)", worldmodel::hypothesisOutcomeName(r.outcome));
  line += r.object_id != 0 ? fmt::format(R"("object":{},)", r.object_id) : std::string(R"("object":null,)");
  line += fmt::format(R"("phi":{},"psi":{},"lambda":{},"d2":{},"robot":[{},{},{}]}})", num(r.phi), num(r.psi),
                      num(r.lambda), num(r.mahalanobis2, 3), num(r.robot.x, 3), num(r.robot.y, 3), num(r.robot.yaw));
  return line;
}

Expected<std::unique_ptr<DetectionLog>> DetectionLog::create(const std::string& path, bool free_running) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  if (fd < 0) {
    return fail(Error::io(fmt::format("cannot open '{}' for the detection log: {}", path, std::strerror(errno))));
  }
  return std::unique_ptr<DetectionLog>(new DetectionLog(path, fd, free_running));
}

DetectionLog::DetectionLog(std::string path, int fd, bool free_running)
    : path_(std::move(path)), fd_(fd), free_running_(free_running), queue_(kQueueCapacity) {
  buffer_.reserve(1 << 16);
}

DetectionLog::~DetectionLog() {
  if (fd_ >= 0) ::close(fd_);
}

void DetectionLog::record(const HypothesisRecord& r) noexcept {
  if (free_running_) {
    // A simulation's log is whole: wait for the writer.
    while (!queue_.tryPush(r)) {
      doorbell_.ring();
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  } else if (!queue_.tryPush(r)) {
    dropped_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a statistic, read by the writer for its note
    return;
  }
  // release: flush() sees the count only with the record queued before it.
  const std::uint64_t handed = handed_over_.fetch_add(1, std::memory_order_release) + 1;
  if (handed % (kQueueCapacity / 8) == 0) doorbell_.ring();  // otherwise the writer's 100 ms wait
}

void DetectionLog::reopenIfGone() noexcept {
  struct stat at_path {};
  struct stat open_file {};
  const bool same = ::stat(path_.c_str(), &at_path) == 0 && ::fstat(fd_, &open_file) == 0 &&
                    at_path.st_dev == open_file.st_dev && at_path.st_ino == open_file.st_ino;
  if (same) return;
  const int fd = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  if (fd < 0) {
    std::lock_guard lock(error_mutex_);
    error_ = fmt::format("'{}' is gone and cannot be made again: {}", path_, std::strerror(errno));
    return;  // keep writing into the old file: nothing is lost that could be kept
  }
  ::close(fd_);
  fd_ = fd;
  reopened_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a statistic
}

std::size_t DetectionLog::drainOnce() noexcept {
  // acquire: pairs with flush()'s release; nothing else to order.
  if (check_path_.exchange(false, std::memory_order_acquire)) reopenIfGone();
  buffer_.clear();
  std::size_t n = 0;
  try {
    const std::uint64_t dropped = dropped_.load(std::memory_order_relaxed);
    if (dropped != dropped_noted_) {
      buffer_ += fmt::format(R"({{"dropped":{},"why":"the queue to the writer was full"}})", dropped - dropped_noted_);
      buffer_ += '\n';
      dropped_noted_ = dropped;
    }
    while (const HypothesisRecord* r = queue_.front()) {
      buffer_ += hypothesisRecordLine(*r);
      buffer_ += '\n';
      queue_.pop();
      ++n;
      if (buffer_.size() > (1 << 16)) break;
    }
  } catch (const std::exception& e) {  // formatting's allocations: this thread is not real-time
    std::lock_guard lock(error_mutex_);
    error_ = e.what();
  }
  const WriteResult w = writeAll(fd_, buffer_);
  bytes_.fetch_add(w.written, std::memory_order_relaxed);  // relaxed: a statistic
  if (w.error != 0) {
    write_failures_.fetch_add(1, std::memory_order_relaxed);
    std::lock_guard lock(error_mutex_);
    error_ = fmt::format("cannot write '{}': {}", path_, writeErrorText(w.error));
  }
  // release: pairs with flush()'s acquire; the bytes are written first.
  written_.fetch_add(n, std::memory_order_release);
  passes_.fetch_add(1, std::memory_order_release);
  return n;
}

void DetectionLog::run(const std::stop_token& stop) noexcept {
  running_.store(true, std::memory_order_release);
  while (!stop.stop_requested()) {
    const std::uint32_t ticket = doorbell_.ticket();
    if (drainOnce() > 0) continue;
    doorbell_.waitFor(ticket, kWriterIdleWait);
  }
  while (drainOnce() > 0) {
  }
  (void)::fdatasync(fd_);
  running_.store(false, std::memory_order_release);
}

bool DetectionLog::flush(std::chrono::milliseconds timeout) {
  const std::uint64_t target = handed_over_.load(std::memory_order_acquire);
  const std::uint64_t passes = passes_.load(std::memory_order_acquire);
  const auto until = std::chrono::steady_clock::now() + timeout;
  check_path_.store(true, std::memory_order_release);
  doorbell_.ring();
  // Done once every record handed over is written and a running writer has
  // been round once since (so that it checked the path); a writer that has
  // stopped drained its queue on the way out (acquire: pairs with run()'s
  // release then).
  for (;;) {
    const bool written = written_.load(std::memory_order_acquire) >= target;
    const bool running = running_.load(std::memory_order_acquire);
    if (written && (!running || passes_.load(std::memory_order_acquire) != passes)) return true;
    if (std::chrono::steady_clock::now() >= until) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
}

nlohmann::json DetectionLog::status() const {
  std::lock_guard lock(error_mutex_);
  return {{"path", path_},
          {"records", written_.load(std::memory_order_relaxed)},
          {"dropped", dropped_.load(std::memory_order_relaxed)},
          {"bytes", bytes_.load(std::memory_order_relaxed)},
          {"write_failures", write_failures_.load(std::memory_order_relaxed)},
          {"reopened", reopened_.load(std::memory_order_relaxed)},
          {"last_error", error_}};
}

}  // namespace usard::daemon
