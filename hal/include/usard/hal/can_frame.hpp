#pragma once

#include <array>
#include <cstdint>

namespace usard::hal {

/// A classic CAN 2.0A frame, laid out like Linux's struct can_frame payload:
/// 11-bit identifier, up to 8 data bytes. The transport (SocketCAN, or the
/// simulator) moves these; codecs turn them into messages.
struct CanFrame {
  std::uint32_t id{0};  ///< 11-bit standard identifier
  std::uint8_t dlc{0};  ///< data length, 0..8
  std::array<std::uint8_t, 8> data{};
};

}  // namespace usard::hal
