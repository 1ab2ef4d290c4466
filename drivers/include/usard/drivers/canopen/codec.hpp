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

/// NMT commands (COB-ID 0x000, [command, node]; node 0 addresses all).
enum class NmtCommand : std::uint8_t {
  kStart = 0x01,
  kStop = 0x02,
  kEnterPreOperational = 0x80,
  kResetNode = 0x81,
  kResetCommunication = 0x82,
};
hal::CanFrame encodeNmt(NmtCommand command, std::uint8_t node) noexcept;

/// Expedited SDO requests to node `node`: a download of `size` (1, 2 or 4)
/// bytes of `value`, or an upload.
hal::CanFrame encodeSdoDownload(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                int size) noexcept;
hal::CanFrame encodeSdoUpload(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept;

/// A server's answer to an expedited SDO request (COB-ID 0x580 + node).
struct SdoResponse {
  enum class Kind : std::uint8_t { kDownloadDone, kUploadData, kAbort } kind{Kind::kAbort};
  std::uint8_t node{0};
  std::uint16_t index{0};
  std::uint8_t sub{0};
  std::uint32_t value{0};       ///< upload data, little endian
  int size{0};                  ///< upload data bytes (0: not indicated)
  std::uint32_t abort_code{0};  ///< for kAbort
};
/// Empty if the frame is not an SDO response.
std::optional<SdoResponse> decodeSdoResponse(const hal::CanFrame& frame) noexcept;
/// The server side, for emulators: a request as a server sees it.
struct SdoRequest {
  bool download{false};
  std::uint8_t node{0};
  std::uint16_t index{0};
  std::uint8_t sub{0};
  std::uint32_t value{0};
  int size{0};
};
std::optional<SdoRequest> decodeSdoRequest(const hal::CanFrame& frame) noexcept;
hal::CanFrame encodeSdoDownloadDone(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept;
hal::CanFrame encodeSdoUploadData(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                  int size) noexcept;
hal::CanFrame encodeSdoAbort(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                             bool from_server = true) noexcept;

/// An SDO abort code by name (CiA 301).
std::string_view describeSdoAbort(std::uint32_t code) noexcept;
/// An EMCY error code by name (CiA 301 and the common device codes).
std::string_view describeEmergency(std::uint16_t code) noexcept;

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
