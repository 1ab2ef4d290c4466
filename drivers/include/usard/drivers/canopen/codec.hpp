#pragma once

// CANopen (CiA 301/402) frames the wheel motor controllers exchange, as pure
// functions between hal::CanFrame and typed messages. No I/O. Used by the
// SocketCAN driver and, in every simulated mission, by the simulated wheel
// encoders, which speak CAN to the same decoder.

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>
#include <variant>

#include "usard/hal/can_frame.hpp"

namespace usard::drivers::canopen {

/// Function codes: the upper 4 bits of the 11-bit COB-ID.
inline constexpr std::uint32_t kNmt = 0x000;
inline constexpr std::uint32_t kSync = 0x080;  ///< node 0; EMCY is 0x080 + node
inline constexpr std::uint32_t kTpdo1 = 0x180;
inline constexpr std::uint32_t kSdoResponse = 0x580;
inline constexpr std::uint32_t kSdoRequest = 0x600;
inline constexpr std::uint32_t kHeartbeat = 0x700;

enum class NmtState : std::uint8_t {
  kBootUp = 0x00,
  kStopped = 0x04,
  kOperational = 0x05,
  kPreOperational = 0x7F,
};

/// TPDO1 as the wheel controllers are configured: position actual value
/// (0x6064, INT32) then velocity actual value (0x606C, INT32), little endian.
struct PositionVelocity {
  std::uint8_t node{0};
  std::int32_t position{0};
  std::int32_t velocity{0};
};

struct Heartbeat {
  std::uint8_t node{0};
  NmtState state{NmtState::kBootUp};
};

struct Emergency {
  std::uint8_t node{0};
  std::uint16_t error_code{0};     ///< 0x0000 means "error reset"
  std::uint8_t error_register{0};  ///< object 0x1001
  std::array<std::uint8_t, 5> vendor{};
};

struct Sync {};

enum class DecodeError {
  kBadLength,    ///< the DLC does not fit the frame type
  kBadNode,      ///< node id 0 or above 127 where a node is required
  kBadState,     ///< a heartbeat with an unknown NMT state
  kUnsupported,  ///< a valid frame of a type this decoder does not handle
};
std::string_view toString(DecodeError e) noexcept;

using Message = std::variant<PositionVelocity, Heartbeat, Emergency, Sync>;

/// Decodes one frame; never throws, never reads past dlc.
std::variant<Message, DecodeError> decode(const hal::CanFrame& frame) noexcept;

hal::CanFrame encode(const PositionVelocity& m) noexcept;
hal::CanFrame encode(const Heartbeat& m) noexcept;
hal::CanFrame encode(const Emergency& m) noexcept;
hal::CanFrame encodeSync() noexcept;

/// Turns a wrapping 32-bit position register into a continuous 64-bit count.
class PositionUnwrapper {
 public:
  std::int64_t update(std::int32_t raw) noexcept;

 private:
  bool started_{false};
  std::int32_t last_raw_{0};
  std::int64_t total_{0};
};

}  // namespace usard::drivers::canopen
