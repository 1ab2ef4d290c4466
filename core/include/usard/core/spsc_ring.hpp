#pragma once

// Bounded, lock-free, single-producer/single-consumer rings.
//
// Every hand-off between two threads in usard goes through one of these. Each
// ring states its overflow policy in its type:
//   - SpscFifo          rejects the newest item when full (the producer sees
//                       `false` and counts the overflow). For IMU, encoders,
//                       laser and detections: nothing is overwritten behind the
//                       consumer's back, and every loss is counted.
//   - SpscLatestRing    drops the oldest item when full, so the consumer always
//                       gets the newest. For camera frames into the detector.
//
// Both allocate their storage once, in the constructor, and never again.
// Indices are 64-bit and only ever grow, so they cannot wrap in practice
// (2^64 items at 1 MHz is half a million years) and no ABA problem exists.

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <type_traits>
#include <utility>

namespace usard {

/// Separates the producer's and the consumer's hot fields. A fixed value: the
/// standard's hardware_destructive_interference_size is not ABI-stable in GCC.
inline constexpr std::size_t kCacheLineBytes = 64;

static_assert(std::atomic<std::uint64_t>::is_always_lock_free, "the rings need lock-free 64-bit atomics");

namespace detail {
inline std::size_t roundUpToPowerOfTwo(std::size_t n) {
  std::size_t p = 1;
  while (p < n) p <<= 1U;
  return p;
}
}  // namespace detail

/// Counters a ring keeps for the status report. Written by the producer,
/// read by anyone (relaxed: they are statistics, not synchronisation).
struct RingStats {
  std::uint64_t pushed{0};
  std::uint64_t overflows{0};
  std::size_t capacity{0};
  std::size_t size{0};
};

namespace detail {
inline RingStats snapshotStats(const std::atomic<std::uint64_t>& write_index,
                               const std::atomic<std::uint64_t>& read_index, const std::atomic<std::uint64_t>& pushed,
                               const std::atomic<std::uint64_t>& overflows, std::size_t capacity) noexcept {
  // relaxed everywhere: the numbers are reported, not acted upon; `size` may
  // be off by the items in flight.
  const std::uint64_t write = write_index.load(std::memory_order_relaxed);
  const std::uint64_t read = read_index.load(std::memory_order_relaxed);
  return RingStats{pushed.load(std::memory_order_relaxed), overflows.load(std::memory_order_relaxed), capacity,
                   static_cast<std::size_t>(write >= read ? write - read : 0)};
}
}  // namespace detail

/// FIFO that rejects the newest item when full.
///
/// Thread contract: tryPush() only from the producer thread; front(), pop()
/// and tryPop() only from the consumer thread; stats() from any thread.
template <typename T>
class SpscFifo {
  static_assert(std::is_default_constructible_v<T>);
  static_assert(std::is_nothrow_move_assignable_v<T> || std::is_nothrow_copy_assignable_v<T>);

 public:
  explicit SpscFifo(std::size_t capacity)
      : capacity_(capacity == 0 ? 1 : capacity),
        mask_(detail::roundUpToPowerOfTwo(capacity_) - 1),
        slots_(std::make_unique<T[]>(mask_ + 1)) {}

  SpscFifo(const SpscFifo&) = delete;
  SpscFifo& operator=(const SpscFifo&) = delete;

  /// Producer: appends `item`, or returns false and counts an overflow when
  /// the ring holds `capacity` items. Never blocks, never allocates.
  template <typename U>
  bool tryPush(U&& item) noexcept {
    // relaxed: only this thread writes write_.
    const std::uint64_t write = write_.load(std::memory_order_relaxed);
    if (write - cached_read_ >= capacity_) {
      // acquire: pairs with the consumer's release in pop(); the consumer's
      // last read of the slot we are about to reuse happens before our write.
      cached_read_ = read_.load(std::memory_order_acquire);
      if (write - cached_read_ >= capacity_) {
        // relaxed: a statistic; nobody synchronises on it.
        overflows_.fetch_add(1, std::memory_order_relaxed);
        return false;
      }
    }
    slots_[write & mask_] = std::forward<U>(item);
    // release: the slot's contents become visible before the new index does;
    // pairs with the acquire in front().
    write_.store(write + 1, std::memory_order_release);
    pushed_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a statistic
    return true;
  }

  /// Producer: whether tryPush() would succeed now. Lets a free-running
  /// simulation wait for its consumer instead of overflowing.
  bool hasRoom() noexcept {
    const std::uint64_t write = write_.load(std::memory_order_relaxed);  // own index
    if (write - cached_read_ < capacity_) return true;
    cached_read_ = read_.load(std::memory_order_acquire);  // acquire: as in tryPush()
    return write - cached_read_ < capacity_;
  }

  /// Consumer: the oldest item, or nullptr when empty. The pointer stays valid
  /// until pop(); the producer never touches that slot before then.
  T* front() noexcept {
    // relaxed: only this thread writes read_.
    const std::uint64_t read = read_.load(std::memory_order_relaxed);
    if (read == cached_write_) {
      // acquire: pairs with the release in tryPush(); the slot's contents
      // written before that index are visible to us.
      cached_write_ = write_.load(std::memory_order_acquire);
      if (read == cached_write_) return nullptr;
    }
    return &slots_[read & mask_];
  }

  /// Consumer: removes the item front() returned. Precondition: front() was
  /// not nullptr.
  void pop() noexcept {
    const std::uint64_t read = read_.load(std::memory_order_relaxed);  // own index
    // release: our reads of the slot finish before the producer can see the
    // slot as free; pairs with the acquire in tryPush().
    read_.store(read + 1, std::memory_order_release);
  }

  /// Consumer: moves the oldest item into `out`; false when empty.
  bool tryPop(T& out) noexcept {
    T* item = front();
    if (item == nullptr) return false;
    out = std::move(*item);
    pop();
    return true;
  }

  /// Any thread: a consistent-enough view for reporting.
  RingStats stats() const noexcept { return detail::snapshotStats(write_, read_, pushed_, overflows_, capacity_); }

  std::size_t capacity() const noexcept { return capacity_; }

 private:
  const std::size_t capacity_;
  const std::size_t mask_;
  const std::unique_ptr<T[]> slots_;

  // Producer-owned line.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> write_{0};
  std::uint64_t cached_read_{0};  // producer's last view of read_
  std::atomic<std::uint64_t> pushed_{0};
  std::atomic<std::uint64_t> overflows_{0};
  // Consumer-owned line.
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> read_{0};
  std::uint64_t cached_write_{0};  // consumer's last view of write_
};

/// Ring that keeps the newest items: when full, a push drops the oldest.
///
/// The producer may overwrite a slot while a slow consumer is still copying
/// it. To keep that free of data races the slot is an array of atomic words
/// (relaxed loads and stores), and the consumer only keeps a copy if its
/// compare-exchange on the read index proves that nobody dropped the item in
/// the meantime. Hence `T` must be trivially copyable; large payloads (image
/// pixels) travel as handles into a pool, not by value.
///
/// Storage has one slot more than the capacity: the producer writes slot
/// `write`, the consumer may be reading slot `read`, and with
/// `write - read <= capacity` the two differ unless the producer has already
/// advanced `read` past the consumer (then the consumer's exchange fails and
/// it retries with the newer item).
///
/// Thread contract: push() only from the producer thread; tryPop() only from
/// the consumer thread; stats() from any thread.
template <typename T>
class SpscLatestRing {
  static_assert(std::is_trivially_copyable_v<T>, "slots are copied word by word");
  static_assert(std::is_default_constructible_v<T>);
  static constexpr std::size_t kWords = (sizeof(T) + sizeof(std::uint64_t) - 1) / sizeof(std::uint64_t);
  struct Slot {
    std::atomic<std::uint64_t> words[kWords];
  };

 public:
  explicit SpscLatestRing(std::size_t capacity)
      : capacity_(capacity == 0 ? 1 : capacity),
        storage_slots_(capacity_ + 1),
        slots_(std::make_unique<Slot[]>(storage_slots_)) {
    for (std::size_t i = 0; i < storage_slots_; ++i) {
      for (auto& word : slots_[i].words) word.store(0, std::memory_order_relaxed);
    }
  }

  SpscLatestRing(const SpscLatestRing&) = delete;
  SpscLatestRing& operator=(const SpscLatestRing&) = delete;

  /// Producer: appends `item`. When full, first drops the oldest item, copies
  /// it to `*dropped` (when not null) and returns true, so the producer can
  /// reclaim what the item referred to. Never blocks, never allocates.
  bool push(const T& item, T* dropped = nullptr) noexcept {
    // relaxed: only this thread writes write_.
    const std::uint64_t write = write_.load(std::memory_order_relaxed);
    // acquire: pairs with the consumer's release exchange; its copy of any
    // slot it took is finished before we reuse that slot.
    std::uint64_t read = read_.load(std::memory_order_acquire);
    bool did_drop = false;
    while (write - read >= capacity_) {
      // acq_rel on success: acquire as above; release so a consumer whose
      // exchange now fails re-reads a consistent index. acquire on failure:
      // the consumer took the item itself, which frees a slot.
      if (read_.compare_exchange_weak(read, read + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
        // Only this thread writes slots, so reading our own words back is
        // exact: this is the item we dropped.
        if (dropped != nullptr) load(read % storage_slots_, *dropped);
        did_drop = true;
        overflows_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a statistic
        ++read;
      }
    }
    store(write % storage_slots_, item);
    // release: the slot's words are visible before the index; pairs with the
    // consumer's acquire load of write_.
    write_.store(write + 1, std::memory_order_release);
    pushed_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a statistic
    return did_drop;
  }

  /// Consumer: takes the oldest item still in the ring; false when empty.
  bool tryPop(T& out) noexcept {
    // acquire: we only ever modify read_ by exchange; any value we start from
    // is re-validated by the exchange below.
    std::uint64_t read = read_.load(std::memory_order_acquire);
    while (true) {
      // acquire: pairs with the producer's release store; the words of every
      // slot below `write` are visible.
      const std::uint64_t write = write_.load(std::memory_order_acquire);
      if (read >= write) return false;
      T copy;
      load(read % storage_slots_, copy);
      // acq_rel on success: release orders our slot loads before the index
      // moves (the producer reuses the slot only after seeing it); the copy is
      // intact because the producer had not dropped this item. acquire on
      // failure: the producer dropped it; `read` now holds the newer index.
      if (read_.compare_exchange_strong(read, read + 1, std::memory_order_acq_rel, std::memory_order_acquire)) {
        out = copy;
        return true;
      }
    }
  }

  RingStats stats() const noexcept { return detail::snapshotStats(write_, read_, pushed_, overflows_, capacity_); }

  std::size_t capacity() const noexcept { return capacity_; }

 private:
  void store(std::size_t slot, const T& item) noexcept {
    std::uint64_t words[kWords] = {};
    std::memcpy(words, &item, sizeof(T));
    // relaxed: publication happens through write_'s release store.
    for (std::size_t i = 0; i < kWords; ++i) slots_[slot].words[i].store(words[i], std::memory_order_relaxed);
  }
  void load(std::size_t slot, T& item) const noexcept {
    std::uint64_t words[kWords];
    // relaxed: visibility comes from the acquire on write_, and validity from
    // the exchange on read_.
    for (std::size_t i = 0; i < kWords; ++i) words[i] = slots_[slot].words[i].load(std::memory_order_relaxed);
    std::memcpy(&item, words, sizeof(T));
  }

  const std::size_t capacity_;
  const std::size_t storage_slots_;
  const std::unique_ptr<Slot[]> slots_;

  alignas(kCacheLineBytes) std::atomic<std::uint64_t> write_{0};
  std::atomic<std::uint64_t> pushed_{0};
  std::atomic<std::uint64_t> overflows_{0};
  alignas(kCacheLineBytes) std::atomic<std::uint64_t> read_{0};
};

}  // namespace usard
