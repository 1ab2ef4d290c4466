#pragma once

// Xsens Xbus messages and MTData2 packets, as pure functions. No I/O.
//
// A message is FA FF MID LEN [LENH LENL when LEN is FF] DATA CS, where the
// 8-bit sum of everything from FF to CS is 0; multi-byte fields are
// big-endian. XbusFramer cuts a byte stream fed in any chunks into checked
// messages, and after a bad checksum or a false preamble (an FA inside a
// payload) it searches on from the next byte, so garbage costs only itself.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace usard::drivers::xsens {

namespace mid {
inline constexpr std::uint8_t kReqDid = 0x00;
inline constexpr std::uint8_t kDeviceId = 0x01;
inline constexpr std::uint8_t kGoToMeasurement = 0x10;
inline constexpr std::uint8_t kGoToMeasurementAck = 0x11;
inline constexpr std::uint8_t kReqFwRev = 0x12;
inline constexpr std::uint8_t kFirmwareRev = 0x13;
inline constexpr std::uint8_t kReqProductCode = 0x1C;
inline constexpr std::uint8_t kProductCode = 0x1D;
inline constexpr std::uint8_t kGoToConfig = 0x30;
inline constexpr std::uint8_t kGoToConfigAck = 0x31;
inline constexpr std::uint8_t kMtData2 = 0x36;
inline constexpr std::uint8_t kWakeUp = 0x3E;
inline constexpr std::uint8_t kWakeUpAck = 0x3F;
inline constexpr std::uint8_t kError = 0x42;
inline constexpr std::uint8_t kSetOutputConfiguration = 0xC0;
inline constexpr std::uint8_t kOutputConfiguration = 0xC1;
}  // namespace mid

inline constexpr std::size_t kMaxPayload = 2048;

/// A whole message, preamble to checksum.
std::vector<std::uint8_t> encodeMessage(std::uint8_t message_id, std::span<const std::uint8_t> payload = {});

/// What an Error (0x42) code means.
std::string_view describeError(std::uint8_t code) noexcept;

/// Cuts a byte stream into checked messages. Fixed buffer, no allocation.
class XbusFramer {
 public:
  struct Message {
    std::uint8_t mid;
    std::span<const std::uint8_t> payload;  ///< valid during the callback only
  };

  template <typename OnMessage>
  void feed(std::span<const std::uint8_t> bytes, OnMessage&& on_message);
  void clear() noexcept { size_ = 0; }

  std::uint64_t garbageBytes() const noexcept { return garbage_; }
  std::uint64_t badChecksums() const noexcept { return bad_checksums_; }

 private:
  /// Tries to take one message from the front of the buffer: the length of
  /// the message (>0), 0 if more bytes are needed, or -1 if the front byte
  /// cannot start a message.
  long frontMessage() const noexcept;
  void dropFront(std::size_t n) noexcept;

  std::array<std::uint8_t, kMaxPayload + 8> buffer_{};
  std::size_t size_{0};
  std::uint64_t garbage_{0};
  std::uint64_t bad_checksums_{0};
};

/// The data types an MTData2 packet can carry that the driver uses.
namespace xdi {
inline constexpr std::uint16_t kPacketCounter = 0x1020;
inline constexpr std::uint16_t kSampleTimeFine = 0x1060;
inline constexpr std::uint16_t kQuaternion = 0x2010;
inline constexpr std::uint16_t kEuler = 0x2030;
inline constexpr std::uint16_t kAcceleration = 0x4020;
inline constexpr std::uint16_t kRateOfTurn = 0x8020;
inline constexpr std::uint16_t kMagneticField = 0xC020;
inline constexpr std::uint16_t kStatusWord = 0xE020;
inline constexpr std::uint16_t kTemperature = 0x0810;
}  // namespace xdi

/// The frame bits of an XDI.
enum class CoordinateFrame : std::uint8_t { kEnu = 0, kNed = 1, kNwu = 2 };

/// One MTData2 packet, in the device's own frame and units. A field not in
/// the packet stays empty.
struct MtData2 {
  std::optional<std::uint16_t> packet_counter;
  std::optional<std::uint32_t> sample_time_fine;  ///< 10 kHz ticks
  std::optional<std::array<double, 4>> quaternion_wxyz;
  std::optional<std::array<double, 3>> euler_deg;  ///< roll, pitch, yaw
  std::optional<std::array<double, 3>> acceleration_m_s2;
  std::optional<std::array<double, 3>> rate_of_turn_rad_s;
  std::optional<std::array<double, 3>> magnetic_field_au;  ///< normalised to the field at calibration
  std::optional<std::uint32_t> status_word;
  std::optional<double> temperature_c;
  CoordinateFrame frame{CoordinateFrame::kEnu};  ///< of the orientation and vectors above
  std::size_t unknown_items{0};                  ///< skipped by their size
};

enum class MtData2Error : std::uint8_t {
  kTruncatedItem,  ///< an item's size runs past the packet
  kBadItemSize,    ///< a known item whose size fits no precision
};
std::string_view toString(MtData2Error e) noexcept;

/// Parses an MTData2 payload; unknown items are skipped by their size.
std::optional<MtData2Error> parseMtData2(std::span<const std::uint8_t> payload, MtData2& out) noexcept;

/// Encoder side, for emulators and tests: one item with the given XDI
/// (precision bits select float32, fixed 12.20, fixed 16.32 or float64).
void appendItem(std::vector<std::uint8_t>& payload, std::uint16_t xdi, std::span<const double> values);
void appendItemU32(std::vector<std::uint8_t>& payload, std::uint16_t xdi, std::uint32_t value);
void appendItemU16(std::vector<std::uint8_t>& payload, std::uint16_t xdi, std::uint16_t value);

/// SetOutputConfiguration's payload: (XDI, rate Hz) pairs; 0xFFFF for
/// "with every packet".
std::vector<std::uint8_t> outputConfiguration(std::span<const std::pair<std::uint16_t, std::uint16_t>> outputs);

// ---- template implementation ------------------------------------------------

template <typename OnMessage>
void XbusFramer::feed(std::span<const std::uint8_t> bytes, OnMessage&& on_message) {
  std::size_t at = 0;
  for (;;) {
    const std::size_t n = std::min(buffer_.size() - size_, bytes.size() - at);
    for (std::size_t i = 0; i < n; ++i) buffer_[size_ + i] = bytes[at + i];
    size_ += n;
    at += n;
    // The buffer holds the longest message, so "need more" means it is not full.
    for (long length = frontMessage(); length != 0; length = frontMessage()) {
      if (length < 0) {
        ++garbage_;
        dropFront(1);
        continue;
      }
      const auto len = static_cast<std::size_t>(length);
      std::uint8_t sum = 0;
      for (std::size_t i = 1; i < len; ++i) sum = static_cast<std::uint8_t>(sum + buffer_[i]);
      if (sum != 0) {
        // A false preamble or a damaged message: search on from the next byte.
        ++bad_checksums_;
        dropFront(1);
        continue;
      }
      const std::size_t header = buffer_[3] == 0xFF ? 6 : 4;
      on_message(Message{buffer_[2], std::span<const std::uint8_t>(buffer_.data() + header, len - header - 1)});
      dropFront(len);
    }
    if (at == bytes.size()) return;
  }
}

}  // namespace usard::drivers::xsens
