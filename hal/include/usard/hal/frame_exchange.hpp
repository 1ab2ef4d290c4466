#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "usard/core/spsc_ring.hpp"
#include "usard/hal/doorbell.hpp"
#include "usard/hal/messages.hpp"
#include "usard/hal/sensor_stream.hpp"

namespace usard::hal {

/// Hands camera frames from a camera thread to the detection thread without
/// copying pixels and without allocating: a fixed pool of pixel buffers, a
/// keep-newest ring of FrameRefs, and a return ring for buffers the consumer
/// is done with.
///
/// Ownership of a buffer moves with the FrameRef: producer (filling) ->
/// ring -> consumer (analysing) -> return ring -> producer. When the ring is
/// full the producer drops the oldest frame and takes its buffer back.
/// The pool holds capacity + 2 buffers: the ring's, one the consumer holds,
/// and one the producer fills, so acquire() always succeeds while the
/// consumer holds at most one frame at a time.
class FrameExchange {
 public:
  FrameExchange(std::size_t ring_capacity, std::size_t buffer_bytes, Doorbell& consumer_doorbell);

  // --- producer thread ---
  /// A free buffer to fill, or nullopt if the consumer holds more than one.
  std::optional<std::uint32_t> acquire() noexcept;
  std::byte* writablePixels(std::uint32_t buffer) noexcept { return pool_.get() + buffer * buffer_bytes_; }
  /// Publishes `frame` (its buffer must come from acquire()). Returns true if
  /// the oldest queued frame was dropped to make room.
  bool publish(const FrameRef& frame) noexcept;
  /// Gives back a buffer from acquire() that will not be published.
  void abandon(std::uint32_t buffer) noexcept { free_.push_back(buffer); }
  /// Whether a publish now would not drop anything.
  bool hasRoom() const noexcept;

  // --- consumer thread ---
  bool tryPop(FrameRef& frame) noexcept { return ring_.tryPop(frame); }
  const std::byte* pixels(std::uint32_t buffer) const noexcept { return pool_.get() + buffer * buffer_bytes_; }
  void release(std::uint32_t buffer) noexcept;

  // --- any thread ---
  RingStats stats() const noexcept { return ring_.stats(); }
  std::size_t bufferBytes() const noexcept { return buffer_bytes_; }
  StreamProgress progress;
  Doorbell& doorbell;

 private:
  std::size_t buffer_bytes_;
  std::size_t buffer_count_;
  std::unique_ptr<std::byte[]> pool_;
  SpscLatestRing<FrameRef> ring_;
  SpscFifo<std::uint32_t> returned_;
  std::vector<std::uint32_t> free_;  ///< producer-owned; capacity fixed at construction
};

}  // namespace usard::hal
