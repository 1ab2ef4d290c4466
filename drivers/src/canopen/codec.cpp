#include "usard/drivers/canopen/codec.hpp"

namespace usard::drivers::canopen {
namespace {

std::int32_t readI32(const std::array<std::uint8_t, 8>& d, std::size_t at) {
  const std::uint32_t u = static_cast<std::uint32_t>(d[at]) | (static_cast<std::uint32_t>(d[at + 1]) << 8U) |
                          (static_cast<std::uint32_t>(d[at + 2]) << 16U) |
                          (static_cast<std::uint32_t>(d[at + 3]) << 24U);
  return static_cast<std::int32_t>(u);
}

void writeI32(std::array<std::uint8_t, 8>& d, std::size_t at, std::int32_t v) {
  const auto u = static_cast<std::uint32_t>(v);
  for (std::size_t i = 0; i < 4; ++i) d[at + i] = static_cast<std::uint8_t>(u >> (8U * i));
}

bool validNode(std::uint32_t node) {
  return node >= 1 && node <= 127;
}

}  // namespace

std::string_view toString(DecodeError e) noexcept {
  switch (e) {
    case DecodeError::kBadLength: return "bad data length for the frame type";
    case DecodeError::kBadNode: return "node id outside 1..127";
    case DecodeError::kBadState: return "unknown NMT state in heartbeat";
    case DecodeError::kUnsupported: return "frame type not handled";
  }
  return "unknown";
}

std::variant<Message, DecodeError> decode(const hal::CanFrame& frame) noexcept {
  if (frame.dlc > 8) return DecodeError::kBadLength;
  const std::uint32_t id = frame.id & 0x7FFU;
  const std::uint32_t function = id & 0x780U;
  const std::uint32_t node = id & 0x07FU;
  if (id == kSync) {
    if (frame.dlc != 0) return DecodeError::kBadLength;
    return Message{Sync{}};
  }
  if (function == kSync) {  // EMCY: 0x081..0x0FF
    if (!validNode(node)) return DecodeError::kBadNode;
    if (frame.dlc != 8) return DecodeError::kBadLength;
    Emergency e;
    e.node = static_cast<std::uint8_t>(node);
    e.error_code = static_cast<std::uint16_t>(frame.data[0] | (frame.data[1] << 8U));
    e.error_register = frame.data[2];
    for (std::size_t i = 0; i < 5; ++i) e.vendor[i] = frame.data[3 + i];
    return Message{e};
  }
  if (function == kTpdo1) {
    if (!validNode(node)) return DecodeError::kBadNode;
    if (frame.dlc != 8) return DecodeError::kBadLength;
    return Message{PositionVelocity{static_cast<std::uint8_t>(node), readI32(frame.data, 0), readI32(frame.data, 4)}};
  }
  if (function == kHeartbeat) {
    if (!validNode(node)) return DecodeError::kBadNode;
    if (frame.dlc != 1) return DecodeError::kBadLength;
    const std::uint8_t s = frame.data[0] & 0x7FU;  // bit 7 is the toggle bit of node guarding
    if (s != 0x00 && s != 0x04 && s != 0x05 && s != 0x7F) return DecodeError::kBadState;
    return Message{Heartbeat{static_cast<std::uint8_t>(node), static_cast<NmtState>(s)}};
  }
  return DecodeError::kUnsupported;
}

hal::CanFrame encode(const PositionVelocity& m) noexcept {
  hal::CanFrame f;
  f.id = kTpdo1 + m.node;
  f.dlc = 8;
  writeI32(f.data, 0, m.position);
  writeI32(f.data, 4, m.velocity);
  return f;
}

hal::CanFrame encode(const Heartbeat& m) noexcept {
  hal::CanFrame f;
  f.id = kHeartbeat + m.node;
  f.dlc = 1;
  f.data[0] = static_cast<std::uint8_t>(m.state);
  return f;
}

hal::CanFrame encode(const Emergency& m) noexcept {
  hal::CanFrame f;
  f.id = kSync + m.node;
  f.dlc = 8;
  f.data[0] = static_cast<std::uint8_t>(m.error_code & 0xFFU);
  f.data[1] = static_cast<std::uint8_t>(m.error_code >> 8U);
  f.data[2] = m.error_register;
  for (std::size_t i = 0; i < 5; ++i) f.data[3 + i] = m.vendor[i];
  return f;
}

hal::CanFrame encodeSync() noexcept {
  hal::CanFrame f;
  f.id = kSync;
  return f;
}

std::int64_t PositionUnwrapper::update(std::int32_t raw) noexcept {
  if (!started_) {
    started_ = true;
    last_raw_ = raw;
    total_ = raw;
    return total_;
  }
  // Modular difference: the register wraps at 2^32.
  const auto delta = static_cast<std::int32_t>(static_cast<std::uint32_t>(raw) - static_cast<std::uint32_t>(last_raw_));
  last_raw_ = raw;
  total_ += delta;
  return total_;
}

}  // namespace usard::drivers::canopen
