#pragma once

#include <atomic>
#include <cstdint>
#include <limits>
#include <optional>

#include "usard/core/spsc_ring.hpp"
#include "usard/core/time_ordered_merge.hpp"
#include "usard/hal/doorbell.hpp"

namespace usard::hal {

/// Time-ordering information a stream gives its consumer next to the data:
/// how far it has got, and whether it has ended.
class StreamProgress {
 public:
  /// Producer: no sample older than `t` will follow.
  void advanceWatermark(TimePoint t) noexcept {
    // release: samples pushed before this promise are visible to a consumer
    // that acquires the new watermark.
    watermark_ns_.store(toNanos(t), std::memory_order_release);
  }
  void finish() noexcept { finished_.store(true, std::memory_order_release); }  // release: as above

  TimePoint watermark() const noexcept { return timeFromNanos(watermark_ns_.load(std::memory_order_acquire)); }
  bool finished() const noexcept { return finished_.load(std::memory_order_acquire); }

 private:
  std::atomic<std::int64_t> watermark_ns_{std::numeric_limits<std::int64_t>::min()};
  std::atomic<bool> finished_{false};
};

/// A FIFO of samples from one producer thread to one consumer, with the
/// time-ordering information the consumer merges on.
template <typename Msg>
struct SensorStream {
  SensorStream(std::size_t capacity, Doorbell& consumer_doorbell) : ring(capacity), doorbell(consumer_doorbell) {}

  SpscFifo<Msg> ring;
  StreamProgress progress;
  Doorbell& doorbell;

  /// Consumer: the merge view of this stream. The order of the loads matters:
  /// progress first, then the ring, so a sample pushed before a watermark or
  /// the end is never missed.
  MergeSource mergeView() noexcept {
    MergeSource view;
    view.finished = progress.finished();
    view.watermark = progress.watermark();
    if (Msg* head = ring.front()) view.head = head->header.sample_time;
    return view;
  }
};

}  // namespace usard::hal
