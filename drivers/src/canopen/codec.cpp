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

hal::CanFrame encodeNmt(NmtCommand command, std::uint8_t node) noexcept {
  hal::CanFrame f;
  f.id = kNmt;
  f.dlc = 2;
  f.data[0] = static_cast<std::uint8_t>(command);
  f.data[1] = node;
  return f;
}

namespace {

void writeIndex(hal::CanFrame& f, std::uint16_t index, std::uint8_t sub) {
  f.data[1] = static_cast<std::uint8_t>(index & 0xFFU);
  f.data[2] = static_cast<std::uint8_t>(index >> 8U);
  f.data[3] = sub;
}

void writeU32(hal::CanFrame& f, std::uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i) f.data[4 + i] = static_cast<std::uint8_t>(v >> (8U * i));
}

std::uint32_t readU32(const hal::CanFrame& f) {
  return static_cast<std::uint32_t>(readI32(f.data, 4));
}

// Command specifier of an expedited transfer with the size indicated.
std::uint8_t expeditedCs(std::uint8_t base, int size) {
  return static_cast<std::uint8_t>(base | 0x03U | (static_cast<unsigned>(4 - size) << 2U));
}

}  // namespace

hal::CanFrame encodeSdoDownload(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                int size) noexcept {
  hal::CanFrame f;
  f.id = kSdoRequest + node;
  f.dlc = 8;
  f.data[0] = expeditedCs(0x20, size < 1 || size > 4 ? 4 : size);
  writeIndex(f, index, sub);
  writeU32(f, value);
  return f;
}

hal::CanFrame encodeSdoUpload(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept {
  hal::CanFrame f;
  f.id = kSdoRequest + node;
  f.dlc = 8;
  f.data[0] = 0x40;
  writeIndex(f, index, sub);
  return f;
}

std::optional<SdoResponse> decodeSdoResponse(const hal::CanFrame& frame) noexcept {
  const std::uint32_t id = frame.id & 0x7FFU;
  if ((id & 0x780U) != kSdoResponse || frame.dlc != 8 || !validNode(id & 0x7FU)) return std::nullopt;
  SdoResponse r;
  r.node = static_cast<std::uint8_t>(id & 0x7FU);
  r.index = static_cast<std::uint16_t>(frame.data[1] | (frame.data[2] << 8U));
  r.sub = frame.data[3];
  const std::uint8_t cs = frame.data[0];
  if (cs == 0x80) {
    r.kind = SdoResponse::Kind::kAbort;
    r.abort_code = readU32(frame);
    return r;
  }
  if (cs == 0x60) {
    r.kind = SdoResponse::Kind::kDownloadDone;
    return r;
  }
  if ((cs & 0xE0U) == 0x40) {
    r.kind = SdoResponse::Kind::kUploadData;
    r.value = readU32(frame);
    r.size = (cs & 0x01U) != 0 ? 4 - static_cast<int>((cs >> 2U) & 0x03U) : 0;
    if (r.size > 0 && r.size < 4) r.value &= (1U << (8U * static_cast<unsigned>(r.size))) - 1U;
    return r;
  }
  return std::nullopt;
}

std::optional<SdoRequest> decodeSdoRequest(const hal::CanFrame& frame) noexcept {
  const std::uint32_t id = frame.id & 0x7FFU;
  if ((id & 0x780U) != kSdoRequest || frame.dlc != 8 || !validNode(id & 0x7FU)) return std::nullopt;
  SdoRequest r;
  r.node = static_cast<std::uint8_t>(id & 0x7FU);
  r.index = static_cast<std::uint16_t>(frame.data[1] | (frame.data[2] << 8U));
  r.sub = frame.data[3];
  const std::uint8_t cs = frame.data[0];
  if ((cs & 0xE0U) == 0x20 && (cs & 0x02U) != 0) {
    r.download = true;
    r.size = (cs & 0x01U) != 0 ? 4 - static_cast<int>((cs >> 2U) & 0x03U) : 4;
    r.value = readU32(frame);
    if (r.size < 4) r.value &= (1U << (8U * static_cast<unsigned>(r.size))) - 1U;
    return r;
  }
  if (cs == 0x40) return r;
  return std::nullopt;
}

hal::CanFrame encodeSdoDownloadDone(std::uint8_t node, std::uint16_t index, std::uint8_t sub) noexcept {
  hal::CanFrame f;
  f.id = kSdoResponse + node;
  f.dlc = 8;
  f.data[0] = 0x60;
  writeIndex(f, index, sub);
  return f;
}

hal::CanFrame encodeSdoUploadData(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t value,
                                  int size) noexcept {
  hal::CanFrame f;
  f.id = kSdoResponse + node;
  f.dlc = 8;
  f.data[0] = expeditedCs(0x40, size < 1 || size > 4 ? 4 : size);
  writeIndex(f, index, sub);
  writeU32(f, value);
  return f;
}

hal::CanFrame encodeSdoAbort(std::uint8_t node, std::uint16_t index, std::uint8_t sub, std::uint32_t code,
                             bool from_server) noexcept {
  hal::CanFrame f;
  f.id = (from_server ? kSdoResponse : kSdoRequest) + node;
  f.dlc = 8;
  f.data[0] = 0x80;
  writeIndex(f, index, sub);
  writeU32(f, code);
  return f;
}

std::string_view describeSdoAbort(std::uint32_t code) noexcept {
  switch (code) {
    case 0x05030000: return "toggle bit not alternated";
    case 0x05040000: return "SDO protocol timed out";
    case 0x05040001: return "command specifier not valid or unknown";
    case 0x06010000: return "unsupported access to an object";
    case 0x06010001: return "attempt to read a write-only object";
    case 0x06010002: return "attempt to write a read-only object";
    case 0x06020000: return "object does not exist in the object dictionary";
    case 0x06040041: return "object cannot be mapped to the PDO";
    case 0x06040042: return "the number and length of the objects to be mapped would exceed the PDO length";
    case 0x06040043: return "general parameter incompatibility";
    case 0x06060000: return "access failed due to a hardware error";
    case 0x06070010: return "data type does not match, length of service parameter does not match";
    case 0x06090011: return "sub-index does not exist";
    case 0x06090030: return "invalid value for parameter";
    case 0x06090031: return "value of parameter written too high";
    case 0x06090032: return "value of parameter written too low";
    case 0x08000000: return "general error";
    case 0x08000020: return "data cannot be transferred or stored to the application";
    case 0x08000021: return "data cannot be transferred because of local control";
    case 0x08000022: return "data cannot be transferred in the present device state";
    default: return "unknown abort code";
  }
}

std::string_view describeEmergency(std::uint16_t code) noexcept {
  switch (code) {
    case 0x0000: return "error reset or no error";
    case 0x8110: return "CAN overrun (objects lost)";
    case 0x8120: return "CAN in error passive mode";
    case 0x8130: return "life guard or heartbeat error";
    case 0x8140: return "recovered from bus off";
    case 0x8210: return "PDO not processed due to length error";
    case 0x8220: return "PDO length exceeded";
    case 0x2310: return "continuous over-current";
    case 0x3210: return "over-voltage";
    case 0x3220: return "under-voltage";
    case 0x4210: return "over-temperature";
    case 0x7305: return "incremental sensor 1 fault";
    default: break;
  }
  if ((code & 0xFF00U) == 0xFF00U) return "device specific";
  switch (code & 0xF000U) {
    case 0x1000: return "generic error";
    case 0x2000: return "current";
    case 0x3000: return "voltage";
    case 0x4000: return "temperature";
    case 0x5000: return "device hardware";
    case 0x6000: return "device software";
    case 0x7000: return "additional modules";
    case 0x8000: return "monitoring";
    case 0x9000: return "external error";
    case 0xF000: return "additional functions";
    default: return "unknown emergency code";
  }
}

}  // namespace usard::drivers::canopen
