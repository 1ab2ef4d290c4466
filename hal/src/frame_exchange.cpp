#include "usard/hal/frame_exchange.hpp"

namespace usard::hal {

FrameExchange::FrameExchange(std::size_t ring_capacity, std::size_t buffer_bytes, Doorbell& consumer_doorbell)
    : doorbell(consumer_doorbell),
      buffer_bytes_(buffer_bytes),
      buffer_count_(ring_capacity + 2),
      pool_(std::make_unique<std::byte[]>(buffer_bytes * buffer_count_)),
      ring_(ring_capacity),
      returned_(buffer_count_) {
  free_.reserve(buffer_count_);
  for (std::size_t i = buffer_count_; i > 0; --i) free_.push_back(static_cast<std::uint32_t>(i - 1));
}

std::optional<std::uint32_t> FrameExchange::acquire() noexcept {
  std::uint32_t buffer = 0;
  while (returned_.tryPop(buffer)) free_.push_back(buffer);  // never reallocates: capacity is the pool size
  if (free_.empty()) return std::nullopt;
  buffer = free_.back();
  free_.pop_back();
  return buffer;
}

bool FrameExchange::publish(const FrameRef& frame) noexcept {
  FrameRef dropped;
  const bool did_drop = ring_.push(frame, &dropped);
  if (did_drop) free_.push_back(dropped.buffer);
  doorbell.ring();
  return did_drop;
}

bool FrameExchange::hasRoom() const noexcept {
  const RingStats s = ring_.stats();
  return s.size < s.capacity;  // only the consumer shrinks it, so this stays true until we push
}

void FrameExchange::release(std::uint32_t buffer) noexcept {
  // Cannot fail: the return ring holds as many entries as there are buffers.
  (void)returned_.tryPush(buffer);
}

}  // namespace usard::hal
