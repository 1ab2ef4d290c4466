#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <utility>

namespace usard::daemon {

/// Immutable versions of a value, written by one thread and shared by any
/// number of readers without copying it. The writer fills a slot that no
/// reader holds (a draft) and publishes it; a reader leases the latest
/// published slot, reads it in place for as long as it likes, and gives it
/// back when its lease goes. No lock: the writer never waits, and readers
/// never hold it up (a mutex here let three busy readers starve the writer).
///
/// Slots are allocated once, at construction: the writer does not allocate
/// unless the value itself grows (a vector past its reserved capacity).
/// With every slot leased or published the writer skips a version (counted)
/// and tries again on its next publication.
///
/// The protocol (a hazard-pointer scheme with one pointer per reader): a
/// reader announces itself on the current slot, then checks that the slot is
/// still the current one, and otherwise withdraws and tries again; the
/// writer reuses only a slot that is not current and has no reader. Both
/// sides store, then load the other's variable, so these four operations are
/// sequentially consistent: with acquire/release alone the reader's check
/// could read an old index while the writer reads an old count.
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
    const std::size_t current = current_.load(std::memory_order_relaxed);  // relaxed: only this thread stores it
    for (std::size_t i = 0; i < slot_count_; ++i) {
      if (i == current) continue;
      // seq_cst: see the class comment. It also acquires every finished
      // reader's Lease::release, so none still reads the slot.
      if (slots_[i].readers.load(std::memory_order_seq_cst) == 0) {
        draft_ = i;
        return &slots_[i].value;
      }
    }
    ++skipped_;
    return nullptr;
  }

  /// Writer: the draft becomes the latest version. False when nothing was drafted.
  bool publish() noexcept {
    if (draft_ >= slot_count_) return false;
    // seq_cst: see the class comment; it also releases the draft's contents
    // to the reader that loads this index.
    current_.store(draft_, std::memory_order_seq_cst);
    draft_ = slot_count_;
    version_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a counter
    return true;
  }

  /// Writer: versions skipped because no slot was free.
  [[nodiscard]] std::uint64_t skipped() const noexcept { return skipped_; }

  /// Readers: the latest version, held until the lease goes. Retries only
  /// while the writer publishes in between.
  [[nodiscard]] Lease read() const {
    for (;;) {
      const std::size_t i = current_.load(std::memory_order_seq_cst);
      Slot& slot = slots_[i];
      slot.readers.fetch_add(1, std::memory_order_seq_cst);
      if (current_.load(std::memory_order_seq_cst) == i) return Lease(&slot);
      slot.readers.fetch_sub(1, std::memory_order_release);
    }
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
  std::atomic<std::size_t> current_{0};              ///< the published slot; stored by the writer only
  std::size_t draft_{static_cast<std::size_t>(-1)};  ///< writer only; slot_count_ or more: none
  std::uint64_t skipped_{0};                         ///< writer only
  std::atomic<std::uint64_t> version_{0};
};

}  // namespace usard::daemon
