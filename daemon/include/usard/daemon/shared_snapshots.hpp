#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <mutex>
#include <utility>

namespace usard::daemon {

/// Immutable versions of a value, written by one thread and shared by any
/// number of readers without copying it. The writer fills a slot that no
/// reader holds (a draft) and publishes it; a reader leases the latest
/// published slot, reads it in place for as long as it likes, and gives it
/// back when its lease goes. The lock is held only to swap or take the slot
/// index, never to copy the value, and the writer never waits for it.
///
/// Slots are allocated once, at construction: the writer does not allocate
/// unless the value itself grows (a vector past its reserved capacity).
/// With every slot leased or published the writer skips a version (counted)
/// and tries again on its next publication.
template <typename T>
class SharedSnapshots {
  struct Slot;

 public:
  class Lease {
   public:
    Lease() = default;
    Lease(const Lease&) = delete;
    Lease& operator=(const Lease&) = delete;
    Lease(Lease&& other) noexcept : slot_(std::exchange(other.slot_, nullptr)) {}
    Lease& operator=(Lease&& other) noexcept {
      if (this != &other) {
        release();
        slot_ = std::exchange(other.slot_, nullptr);
      }
      return *this;
    }
    ~Lease() { release(); }

    const T& operator*() const noexcept { return slot_->value; }
    const T* operator->() const noexcept { return &slot_->value; }

   private:
    friend class SharedSnapshots;
    explicit Lease(Slot* slot) noexcept : slot_(slot) {}
    void release() noexcept {
      // release: the writer's acquire load of the count then sees every read
      // of this slot as done before it writes the slot again.
      if (slot_ != nullptr) slot_->readers.fetch_sub(1, std::memory_order_release);
      slot_ = nullptr;
    }
    Slot* slot_{nullptr};
  };

  /// `slots` >= 2: one published, the others for the writer's draft and for
  /// readers who hold an older version. `initial` is copied into every slot
  /// (with the capacity its vectors reserve) and is the first version.
  explicit SharedSnapshots(const T& initial = T{}, std::size_t slots = 4)
      : slots_(std::make_unique<Slot[]>(slots < 2 ? 2 : slots)), slot_count_(slots < 2 ? 2 : slots) {
    for (std::size_t i = 0; i < slot_count_; ++i) slots_[i].value = initial;
  }

  /// Writer: a slot to fill, which no reader holds, or nullptr when every
  /// slot is in use (the version is then skipped). The same draft comes back
  /// until it is published.
  T* draft() noexcept {
    if (draft_ < slot_count_) return &slots_[draft_].value;
    for (std::size_t i = 0; i < slot_count_; ++i) {
      if (i == current_) continue;
      // acquire: pairs with Lease::release, so that no reader still reads
      // the slot when the writer starts on it.
      if (slots_[i].readers.load(std::memory_order_acquire) == 0) {
        draft_ = i;
        return &slots_[i].value;
      }
    }
    ++skipped_;
    return nullptr;
  }

  /// Writer: the draft becomes the latest version. False (the draft stays,
  /// to be published next time) when a reader holds the lock this moment.
  bool publish() noexcept {
    if (draft_ >= slot_count_) return false;
    std::unique_lock lock(mutex_, std::try_to_lock);
    if (!lock.owns_lock()) return false;
    current_ = draft_;
    draft_ = slot_count_;
    version_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a counter; the slot is ordered by the mutex
    return true;
  }

  /// Writer: versions skipped because no slot was free.
  [[nodiscard]] std::uint64_t skipped() const noexcept { return skipped_; }

  /// Readers: the latest version, held until the lease goes.
  [[nodiscard]] Lease read() const {
    std::lock_guard lock(mutex_);
    Slot& slot = slots_[current_];
    // relaxed: taken under the mutex, which orders it before the writer's
    // next look at this slot once it is no longer the current one.
    slot.readers.fetch_add(1, std::memory_order_relaxed);
    return Lease(&slot);
  }

  /// Any thread: versions published so far.
  [[nodiscard]] std::uint64_t version() const noexcept { return version_.load(std::memory_order_relaxed); }

 private:
  struct Slot {
    T value{};
    std::atomic<int> readers{0};
  };

  std::unique_ptr<Slot[]> slots_;
  std::size_t slot_count_;
  mutable std::mutex mutex_;
  std::size_t current_{0};  ///< written by the writer under the mutex, read by readers under it
  std::size_t draft_{static_cast<std::size_t>(-1)};  ///< writer only; slot_count_ or more: none
  std::uint64_t skipped_{0};                         ///< writer only
  std::atomic<std::uint64_t> version_{0};
};

}  // namespace usard::daemon
