#include "usard/daemon/recorder.hpp"

#include <time.h>

#include <cstring>
#include <filesystem>
#include <thread>
#include <vector>

#include <spdlog/spdlog.h>

#include "usard/core/spsc_ring.hpp"

namespace usard::daemon {
namespace {
constexpr auto kRecorderIdleWait = std::chrono::milliseconds(100);
constexpr auto kRoomPoll = std::chrono::microseconds(50);

std::int64_t realtimeNs() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000LL + ts.tv_nsec;
}
}  // namespace

// Named rather than anonymous: Recorder::Queues, a member of a class with
// external linkage, holds them.
namespace recorder_queues {

/// One device's samples on their way to the file.
template <typename Msg>
class SampleQueue final : public hal::SampleTap<Msg> {
 public:
  SampleQueue(std::size_t capacity, bool free_running, hal::Doorbell& bell)
      : ring_(capacity), free_running_(free_running), bell_(bell) {}

  void offer(const Msg& sample, const std::stop_token& stop) noexcept override {
    if (free_running_) {
      while (!ring_.hasRoom()) {
        if (stop.stop_requested()) return;
        std::this_thread::sleep_for(kRoomPoll);
      }
    }
    // relaxed: a statistic.
    if (!ring_.tryPush(sample)) dropped_.fetch_add(1, std::memory_order_relaxed);
    bell_.ring();
  }

  // --- recorder thread ---
  const Msg* front() noexcept { return ring_.front(); }
  void pop() noexcept { ring_.pop(); }
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

 private:
  SpscFifo<Msg> ring_;
  bool free_running_;
  hal::Doorbell& bell_;
  std::atomic<std::uint64_t> dropped_{0};
};

/// One camera's frames: a pool of pixel buffers that the device thread
/// fills and the recorder thread gives back once written.
struct QueuedFrame {
  hal::FrameRef frame{};
  std::uint32_t slot{0};
};

class FrameQueue final : public hal::FrameTap {
 public:
  using Queued = QueuedFrame;

  FrameQueue(std::size_t slots, std::size_t frame_bytes, bool free_running, hal::Doorbell& bell)
      : frame_bytes_(frame_bytes),
        pool_(std::make_unique<std::byte[]>(slots * frame_bytes)),
        ready_(slots),
        returned_(slots),
        free_running_(free_running),
        bell_(bell) {
    free_.reserve(slots);
    for (std::uint32_t i = 0; i < slots; ++i) free_.push_back(i);
  }

  void offer(const hal::FrameRef& frame, const std::byte* pixels, const std::stop_token& stop) noexcept override {
    const std::size_t bytes = static_cast<std::size_t>(frame.stride_bytes) * static_cast<std::size_t>(frame.height);
    if (bytes > frame_bytes_) {
      dropped_.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    reclaim();
    while (free_.empty()) {
      if (!free_running_ || stop.stop_requested()) {
        dropped_.fetch_add(1, std::memory_order_relaxed);
        return;
      }
      std::this_thread::sleep_for(kRoomPoll);
      reclaim();
    }
    const std::uint32_t slot = free_.back();
    free_.pop_back();
    std::memcpy(pool_.get() + slot * frame_bytes_, pixels, bytes);
    (void)ready_.tryPush(Queued{frame, slot});  // never full: one entry per slot
    bell_.ring();
  }

  // --- recorder thread ---
  const Queued* front() noexcept { return ready_.front(); }
  const std::byte* pixels(std::uint32_t slot) const noexcept { return pool_.get() + slot * frame_bytes_; }
  void pop() noexcept {
    const std::uint32_t slot = ready_.front()->slot;
    ready_.pop();
    (void)returned_.tryPush(slot);
  }
  std::uint64_t dropped() const noexcept { return dropped_.load(std::memory_order_relaxed); }

 private:
  void reclaim() noexcept {
    std::uint32_t slot = 0;
    while (returned_.tryPop(slot)) free_.push_back(slot);
  }

  std::size_t frame_bytes_;
  std::unique_ptr<std::byte[]> pool_;
  SpscFifo<Queued> ready_;
  SpscFifo<std::uint32_t> returned_;
  std::vector<std::uint32_t> free_;  ///< device-thread-owned; capacity fixed at construction
  bool free_running_;
  hal::Doorbell& bell_;
  std::atomic<std::uint64_t> dropped_{0};
};

}  // namespace recorder_queues

struct Recorder::Queues {
  Queues(const Options& o, bool free_running, hal::Doorbell& bell)
      : laser(o.sample_queue, free_running, bell),
        imu(o.sample_queue, free_running, bell),
        wheels(o.sample_queue, free_running, bell),
        visual(o.frame_queue, o.visual_frame_bytes, free_running, bell),
        thermal(o.frame_queue, o.thermal_frame_bytes, free_running, bell) {}
  recorder_queues::SampleQueue<hal::LaserScan> laser;
  recorder_queues::SampleQueue<hal::ImuSample> imu;
  recorder_queues::SampleQueue<hal::WheelEncoderSample> wheels;
  recorder_queues::FrameQueue visual;
  recorder_queues::FrameQueue thermal;
};

Expected<std::unique_ptr<Recorder>> Recorder::create(const Options& options, const hal::Clock& clock) {
  hal::replay::RecordingHeader header;
  header.simulated = clock.isSimulated();
  header.description = options.description;
  if (header.simulated) {
    header.clock_offset_ns = hal::replay::kSimulatedEpochNs;
    header.start_ns = 0;
  } else {
    const std::int64_t now = toNanos(clock.now());
    header.clock_offset_ns = realtimeNs() - now;
    header.start_ns = now;
  }
  auto writer = hal::replay::BagWriter::create(options.path, header, options.compression);
  if (!writer) return fail(Error::io("--record: " + writer.error().message));
  return std::unique_ptr<Recorder>(new Recorder(options, std::move(*writer), clock.isFreeRunning()));
}

Recorder::Recorder(const Options& options, std::unique_ptr<hal::replay::BagWriter> writer, bool free_running)
    : options_(options),
      writer_(std::move(writer)),
      queues_(std::make_unique<Queues>(options, free_running, doorbell_)) {}

Recorder::~Recorder() = default;

hal::SampleTap<hal::LaserScan>& Recorder::laserTap() noexcept {
  return queues_->laser;
}
hal::SampleTap<hal::ImuSample>& Recorder::imuTap() noexcept {
  return queues_->imu;
}
hal::SampleTap<hal::WheelEncoderSample>& Recorder::wheelTap() noexcept {
  return queues_->wheels;
}
hal::FrameTap& Recorder::visualTap() noexcept {
  return queues_->visual;
}
hal::FrameTap& Recorder::thermalTap() noexcept {
  return queues_->thermal;
}

void Recorder::noteWriteError(const Error& e) noexcept {
  // relaxed: a statistic.
  if (write_failures_.fetch_add(1, std::memory_order_relaxed) == 0) spdlog::error("recording stopped: {}", e.message);
  std::lock_guard lock(error_mutex_);
  error_ = e.message;
}

std::size_t Recorder::drainOnce(std::size_t max_per_queue) noexcept {
  std::size_t n = 0;
  // After a write error the recording has stopped: samples are still taken
  // off the queues (a free-running device would wait on them otherwise) and
  // counted as failures.
  auto written = [this](const Status& ok) {
    if (ok) {
      written_.fetch_add(1, std::memory_order_relaxed);
    } else {
      noteWriteError(ok.error());
    }
  };
  const bool writing = write_failures_.load(std::memory_order_relaxed) == 0;
  auto drain = [&](auto& queue, auto&& write) {
    for (std::size_t i = 0; i < max_per_queue; ++i) {
      const auto* item = queue.front();
      if (item == nullptr) break;
      if (writing) {
        written(write(*item));
      } else {
        write_failures_.fetch_add(1, std::memory_order_relaxed);
      }
      queue.pop();
      ++n;
    }
  };
  drain(queues_->wheels,
        [this](const hal::WheelEncoderSample& s) { return writer_->write(s, options_.ticks_per_revolution); });
  drain(queues_->imu, [this](const hal::ImuSample& s) { return writer_->write(s); });
  drain(queues_->laser, [this](const hal::LaserScan& s) { return writer_->write(s); });
  drain(queues_->visual, [this](const recorder_queues::FrameQueue::Queued& q) {
    return writer_->write(q.frame, queues_->visual.pixels(q.slot));
  });
  drain(queues_->thermal, [this](const recorder_queues::FrameQueue::Queued& q) {
    return writer_->write(q.frame, queues_->thermal.pixels(q.slot));
  });
  if (n > 0) bytes_.store(writer_->bytesWritten(), std::memory_order_relaxed);
  return n;
}

void Recorder::run(const std::stop_token& stop) noexcept {
  // Not a real-time thread: rosbag allocates and may throw; BagWriter
  // catches what it throws.
  while (!stop.stop_requested()) {
    const std::uint32_t ticket = doorbell_.ticket();
    if (drainOnce(64) == 0) doorbell_.waitFor(ticket, kRecorderIdleWait);
  }
  while (drainOnce(1024) > 0) {
  }
  if (auto closed = writer_->close(); !closed) noteWriteError(closed.error());
  std::error_code ec;
  const auto size = std::filesystem::file_size(options_.path, ec);
  if (!ec) bytes_.store(size, std::memory_order_relaxed);
  closed_.store(true, std::memory_order_release);
}

nlohmann::json Recorder::status() const {
  const std::uint64_t dropped = queues_->laser.dropped() + queues_->imu.dropped() + queues_->wheels.dropped() +
                                queues_->visual.dropped() + queues_->thermal.dropped();
  std::string error;
  {
    std::lock_guard lock(error_mutex_);
    error = error_;
  }
  return {{"path", options_.path},
          {"samples", written_.load(std::memory_order_relaxed)},
          {"bytes", bytes_.load(std::memory_order_relaxed)},
          {"dropped", dropped},
          {"write_failures", write_failures_.load(std::memory_order_relaxed)},
          {"closed", closed_.load(std::memory_order_acquire)},
          {"error", error}};
}

}  // namespace usard::daemon
