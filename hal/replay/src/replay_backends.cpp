#include "usard/hal/replay/replay_backends.hpp"

#include <pthread.h>

#include <atomic>
#include <chrono>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "usard/core/spsc_ring.hpp"
#include "usard/hal/replay/bag_file.hpp"

namespace usard::hal::replay {

struct ReplayContext {
  std::once_flag once;
  TimePoint base{};
};

std::shared_ptr<ReplayContext> makeReplayContext() {
  return std::make_shared<ReplayContext>();
}

namespace {

constexpr std::size_t kSampleQueue = 64;
constexpr std::size_t kFrameSlots = 4;
// The loader reads a file: when its queue is full it waits (no overflow is
// possible, the bag keeps); the device thread polls an empty queue for no
// longer than this.
constexpr auto kLoaderPoll = std::chrono::milliseconds(1);
constexpr auto kEmptyWait = std::chrono::milliseconds(2);

/// Reads one device's samples ahead of the device thread, on its own thread,
/// so that the device thread never does file I/O, never allocates and never
/// sees an exception (rosbag throws; BagReader turns that into errors).
template <typename Item>
class Loader {
 public:
  using ItemType = Item;
  explicit Loader(std::size_t capacity) : queue_(capacity) {}
  virtual ~Loader() { stop(); }
  Loader(const Loader&) = delete;
  Loader& operator=(const Loader&) = delete;

  void start() {
    thread_ = std::jthread([this](const std::stop_token& st) {
      (void)pthread_setname_np(pthread_self(), "usard-bagread");
      run(st);
      // release: every push, and error_, happen before a consumer sees done.
      done_.store(true, std::memory_order_release);
    });
  }
  void stop() {
    if (thread_.joinable()) {
      thread_.request_stop();
      thread_.join();
    }
  }

  // --- device thread ---
  Item* front() noexcept { return queue_.front(); }
  void pop() noexcept { queue_.pop(); }
  bool done() const noexcept { return done_.load(std::memory_order_acquire); }
  /// Why loading stopped early; only once done().
  const std::string& error() const noexcept { return error_; }

 protected:
  virtual void run(const std::stop_token& stop) = 0;
  /// Loader thread: waits for room, then pushes; false when stopping.
  bool push(const Item& item, const std::stop_token& stop) {
    while (!queue_.hasRoom()) {
      if (stop.stop_requested()) return false;
      std::this_thread::sleep_for(kLoaderPoll);
    }
    return queue_.tryPush(item);
  }
  std::string error_;

 private:
  SpscFifo<Item> queue_;
  std::atomic<bool> done_{false};
  std::jthread thread_;
};

template <typename Msg>
class SampleLoader final : public Loader<Msg> {
 public:
  explicit SampleLoader(std::unique_ptr<BagReader> reader) : Loader<Msg>(kSampleQueue), reader_(std::move(reader)) {
    this->start();
  }
  ~SampleLoader() override { this->stop(); }
  SampleLoader(const SampleLoader&) = delete;
  SampleLoader& operator=(const SampleLoader&) = delete;

 private:
  void run(const std::stop_token& stop) override {
    auto sample = std::make_unique<Msg>();  // a laser scan is 11 KiB
    while (!stop.stop_requested()) {
      auto got = reader_->next(*sample);
      if (!got) {
        this->error_ = got.error().message;
        return;
      }
      if (!*got || !this->push(*sample, stop)) return;
    }
  }
  std::unique_ptr<BagReader> reader_;
};

/// A frame read ahead: its header and the pool slot holding its pixels.
struct LoadedFrame {
  FrameRef frame{};
  std::uint32_t slot{0};
};

class FrameLoader final : public Loader<LoadedFrame> {
 public:
  FrameLoader(std::unique_ptr<BagReader> reader, int width, int height, PixelFormat format)
      : Loader<LoadedFrame>(kFrameSlots),
        reader_(std::move(reader)),
        width_(width),
        height_(height),
        format_(format),
        slots_(kFrameSlots),
        returned_(kFrameSlots) {
    for (std::uint32_t i = 0; i < kFrameSlots; ++i) {
      slots_[i].reserve(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) *
                        static_cast<std::size_t>(bytesPerPixel(format)));
      free_.push_back(i);
    }
    start();
  }
  ~FrameLoader() override { stop(); }
  FrameLoader(const FrameLoader&) = delete;
  FrameLoader& operator=(const FrameLoader&) = delete;

  // --- device thread ---
  const std::byte* pixels(std::uint32_t slot) const noexcept { return slots_[slot].data(); }
  void release(std::uint32_t slot) noexcept { (void)returned_.tryPush(slot); }  // never full: one per slot

 private:
  void run(const std::stop_token& stop) override {
    while (!stop.stop_requested()) {
      std::uint32_t back = 0;
      while (returned_.tryPop(back)) free_.push_back(back);
      if (free_.empty()) {
        std::this_thread::sleep_for(kLoaderPoll);
        continue;
      }
      const std::uint32_t slot = free_.back();
      LoadedFrame loaded;
      loaded.slot = slot;
      auto got = reader_->next(loaded.frame, slots_[slot]);
      if (!got) {
        error_ = got.error().message;
        return;
      }
      if (!*got) return;
      if (loaded.frame.width != width_ || loaded.frame.height != height_ || loaded.frame.format != format_) {
        error_ = reader_->topic() + " has " + std::to_string(loaded.frame.width) + "x" +
                 std::to_string(loaded.frame.height) + " frames; the config says " + std::to_string(width_) + "x" +
                 std::to_string(height_);
        return;
      }
      free_.pop_back();
      if (!push(loaded, stop)) return;
    }
  }

  std::unique_ptr<BagReader> reader_;
  int width_;
  int height_;
  PixelFormat format_;
  std::vector<std::vector<std::byte>> slots_;  ///< a slot is the loader's until pushed, then the device's
  SpscFifo<std::uint32_t> returned_;           ///< device thread -> loader
  std::vector<std::uint32_t> free_;            ///< loader-owned
};

/// Brings the device's error and drop counters to what the recording says
/// the real device had counted, so that the status and the replayed
/// samples' headers match the recorded ones.
class CounterReplay {
 public:
  void apply(const SampleHeader& recorded, PublisherCore& core) noexcept {
    const std::uint64_t errors = core.health().errors.load(std::memory_order_relaxed);
    if (recorded.error_count > errors) {
      core.health().errors.fetch_add(recorded.error_count - errors - 1, std::memory_order_relaxed);
      core.noteError("the recorded device reported an error here");
    }
    if (recorded.drop_count > drops_) {
      core.countDeviceDrops(recorded.drop_count - drops_);
      drops_ = recorded.drop_count;
    }
  }
  void reset() noexcept { drops_ = 0; }

 private:
  std::uint64_t drops_{0};
};

template <typename Iface, typename LoaderT>
class ReplayDeviceBase : public Iface {
 public:
  ReplayDeviceBase(const typename Iface::Options& options, typename Iface::Publisher& publisher,
                   std::shared_ptr<ReplayContext> context, SensorClass sensor)
      : options_(options), publisher_(publisher), context_(std::move(context)), sensor_(sensor) {}

  std::string_view backendName() const noexcept override { return "replay"; }

  Status open() override {
    close();
    publisher_.core().setState(DeviceState::kOpening);
    BagReader::Selection selection;
    selection.sensor = sensor_;
    selection.device_id = options_.id;
    selection.topic = options_.replay.topic;
    selection.ticks_per_revolution = ticksPerRevolution();
    auto reader = BagReader::open(options_.endpoint, selection);
    if (!reader) return fail(reader.error());
    const Clock& clock = publisher_.core().clock();
    std::call_once(context_->once, [&] { context_->base = clock.isSimulated() ? TimePoint{} : clock.now(); });
    publisher_.core().health().setDeviceInfo("replay of " + options_.endpoint + ": " + (*reader)->note() + ", " +
                                             std::to_string((*reader)->messageCount()) + " messages");
    counters_.reset();
    loader_ = makeLoader(std::move(*reader));
    return {};
  }

  StepResult step(const std::stop_token& stop) noexcept override {
    auto* item = loader_->front();
    if (item == nullptr) {
      if (!loader_->done()) {
        std::this_thread::sleep_for(kEmptyWait);
        return StepResult::kOk;
      }
      item = loader_->front();  // pushed just before done
      if (item == nullptr) {
        if (!loader_->error().empty()) publisher_.core().noteError(loader_->error());
        publisher_.finish();
        return StepResult::kFinished;
      }
    }
    const TimePoint t = replayTime(headerOf(*item).sample_time);
    if (!publisher_.core().clock().sleepUntil(t, stop)) return StepResult::kOk;  // stopping
    if (!publishItem(*item, t, stop)) return StepResult::kOk;
    auto* next = loader_->front();
    publisher_.advanceWatermark(next != nullptr ? replayTime(headerOf(*next).sample_time) : t);
    return StepResult::kOk;
  }

  void close() noexcept override { loader_.reset(); }

 protected:
  virtual int ticksPerRevolution() const noexcept { return 4096; }
  virtual std::unique_ptr<LoaderT> makeLoader(std::unique_ptr<BagReader> reader) = 0;
  virtual const SampleHeader& headerOf(const typename LoaderT::ItemType& item) const noexcept = 0;
  /// Publishes the front item and pops it; false if it could not be yet.
  virtual bool publishItem(typename LoaderT::ItemType& item, TimePoint t, const std::stop_token& stop) noexcept = 0;

  TimePoint replayTime(TimePoint recorded) const noexcept { return context_->base + recorded.time_since_epoch(); }

  typename Iface::Options options_;
  typename Iface::Publisher& publisher_;
  std::shared_ptr<ReplayContext> context_;
  SensorClass sensor_;
  CounterReplay counters_;
  std::unique_ptr<LoaderT> loader_;
};

template <typename Iface, typename Msg>
class ReplaySensor final : public ReplayDeviceBase<Iface, SampleLoader<Msg>> {
  using Base = ReplayDeviceBase<Iface, SampleLoader<Msg>>;

 public:
  using Base::Base;

 protected:
  int ticksPerRevolution() const noexcept override {
    if constexpr (std::is_same_v<Msg, WheelEncoderSample>) return this->options_.ticks_per_revolution;
    return 4096;
  }
  std::unique_ptr<SampleLoader<Msg>> makeLoader(std::unique_ptr<BagReader> reader) override {
    return std::make_unique<SampleLoader<Msg>>(std::move(reader));
  }
  const SampleHeader& headerOf(const Msg& item) const noexcept override { return item.header; }
  bool publishItem(Msg& item, TimePoint t, const std::stop_token& stop) noexcept override {
    auto& publisher = this->publisher_;
    this->counters_.apply(item.header, publisher.core());
    const std::int64_t device_time = item.header.device_time_ns;
    publisher.draft() = item;
    this->loader_->pop();
    (void)publisher.publish(t, device_time, stop);
    return true;
  }
};

template <typename Iface>
class ReplayCamera final : public ReplayDeviceBase<Iface, FrameLoader> {
  using Base = ReplayDeviceBase<Iface, FrameLoader>;

 public:
  ReplayCamera(const typename Iface::Options& options, typename Iface::Publisher& publisher,
               std::shared_ptr<ReplayContext> context, SensorClass sensor, PixelFormat format)
      : Base(options, publisher, std::move(context), sensor), format_(format) {}

 protected:
  std::unique_ptr<FrameLoader> makeLoader(std::unique_ptr<BagReader> reader) override {
    return std::make_unique<FrameLoader>(std::move(reader), this->options_.width, this->options_.height, format_);
  }
  const SampleHeader& headerOf(const LoadedFrame& item) const noexcept override { return item.frame.header; }
  bool publishItem(LoadedFrame& item, TimePoint t, const std::stop_token& stop) noexcept override {
    auto& publisher = this->publisher_;
    std::byte* pixels = publisher.beginFrame();
    if (pixels == nullptr) {  // the detector holds the buffers; try again shortly
      std::this_thread::sleep_for(kEmptyWait);
      return false;
    }
    std::memcpy(pixels, this->loader_->pixels(item.slot), publisher.frameBytes());
    this->counters_.apply(item.frame.header, publisher.core());
    FrameRef& draft = publisher.draft();
    draft.exposure_s = item.frame.exposure_s;
    draft.telemetry_frame_counter = item.frame.telemetry_frame_counter;
    const std::int64_t device_time = item.frame.header.device_time_ns;
    this->loader_->release(item.slot);
    this->loader_->pop();
    (void)publisher.publish(t, device_time, stop);
    return true;
  }

 private:
  PixelFormat format_;
};

}  // namespace

void registerReplayBackends(BackendRegistry& registry, std::shared_ptr<ReplayContext> context) {
  registry.add<LaserScanner>(
      "replay",
      [context](const LaserOptions& o, LaserScanner::Publisher& p) -> Expected<std::unique_ptr<LaserScanner>> {
        return std::make_unique<ReplaySensor<LaserScanner, LaserScan>>(o, p, context, SensorClass::kLaser);
      });
  registry.add<Imu>("replay", [context](const ImuOptions& o, Imu::Publisher& p) -> Expected<std::unique_ptr<Imu>> {
    return std::make_unique<ReplaySensor<Imu, ImuSample>>(o, p, context, SensorClass::kImu);
  });
  registry.add<WheelEncoders>(
      "replay",
      [context](const WheelEncoderOptions& o, WheelEncoders::Publisher& p) -> Expected<std::unique_ptr<WheelEncoders>> {
        return std::make_unique<ReplaySensor<WheelEncoders, WheelEncoderSample>>(o, p, context,
                                                                                 SensorClass::kWheelEncoders);
      });
  registry.add<VisualCamera>(
      "replay",
      [context](const VisualCameraOptions& o, VisualCamera::Publisher& p) -> Expected<std::unique_ptr<VisualCamera>> {
        return std::make_unique<ReplayCamera<VisualCamera>>(o, p, context, SensorClass::kVisualCamera,
                                                            PixelFormat::kRgb8);
      });
  registry.add<ThermalCamera>("replay",
                              [context](const ThermalCameraOptions& o,
                                        ThermalCamera::Publisher& p) -> Expected<std::unique_ptr<ThermalCamera>> {
                                return std::make_unique<ReplayCamera<ThermalCamera>>(
                                    o, p, context, SensorClass::kThermalCamera, PixelFormat::kY16);
                              });
}

}  // namespace usard::hal::replay
