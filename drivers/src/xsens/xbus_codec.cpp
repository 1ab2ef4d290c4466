#include "usard/drivers/xsens/xbus_codec.hpp"

#include <bit>
#include <cmath>
#include <cstring>

namespace usard::drivers::xsens {

std::vector<std::uint8_t> encodeMessage(std::uint8_t message_id, std::span<const std::uint8_t> payload) {
  std::vector<std::uint8_t> out{0xFA, 0xFF, message_id};
  if (payload.size() >= 0xFF) {
    out.push_back(0xFF);
    out.push_back(static_cast<std::uint8_t>(payload.size() >> 8U));
    out.push_back(static_cast<std::uint8_t>(payload.size() & 0xFFU));
  } else {
    out.push_back(static_cast<std::uint8_t>(payload.size()));
  }
  out.insert(out.end(), payload.begin(), payload.end());
  std::uint8_t sum = 0;
  for (std::size_t i = 1; i < out.size(); ++i) sum = static_cast<std::uint8_t>(sum + out[i]);
  out.push_back(static_cast<std::uint8_t>(-sum));
  return out;
}

std::string_view describeError(std::uint8_t code) noexcept {
  switch (code) {
    case 0x03: return "invalid period";
    case 0x04: return "message invalid or not implemented on this device";
    case 0x1E: return "timer overflow during measurement";
    case 0x20: return "baud rate out of range";
    case 0x21: return "invalid parameter";
    case 0x28: return "device error (update the firmware)";
    case 0x29: return "more data than the link can carry (raise the baud rate or lower the output rates)";
    case 0x2A: return "sample buffer full during a communication outage";
    case 0x2B: return "external trigger misbehaving";
    case 0x2D: return "power dip";
    case 0x2E: return "current limiter active";
    case 0x2F: return "temperature out of range";
    default: return "unknown error code";
  }
}

long XbusFramer::frontMessage() const noexcept {
  if (size_ == 0) return 0;
  if (buffer_[0] != 0xFA) return -1;
  if (size_ < 2) return 0;
  if (buffer_[1] != 0xFF) return -1;
  if (size_ < 4) return 0;
  std::size_t length = buffer_[3];
  std::size_t header = 4;
  if (length == 0xFF) {
    if (size_ < 6) return 0;
    length = (static_cast<std::size_t>(buffer_[4]) << 8U) | buffer_[5];
    header = 6;
  }
  if (length > kMaxPayload) return -1;
  const std::size_t total = header + length + 1;
  if (size_ < total) return 0;
  return static_cast<long>(total);
}

void XbusFramer::dropFront(std::size_t n) noexcept {
  std::memmove(buffer_.data(), buffer_.data() + n, size_ - n);
  size_ -= n;
}

std::string_view toString(MtData2Error e) noexcept {
  switch (e) {
    case MtData2Error::kTruncatedItem: return "an MTData2 item runs past the packet";
    case MtData2Error::kBadItemSize: return "an MTData2 item's size fits no precision";
  }
  return "unknown MTData2 error";
}

namespace {

std::uint32_t be32(const std::uint8_t* p) {
  return (static_cast<std::uint32_t>(p[0]) << 24U) | (static_cast<std::uint32_t>(p[1]) << 16U) |
         (static_cast<std::uint32_t>(p[2]) << 8U) | p[3];
}

std::uint64_t be64(const std::uint8_t* p) {
  return (static_cast<std::uint64_t>(be32(p)) << 32U) | be32(p + 4);
}

int widthOf(std::uint16_t xdi) {
  switch (xdi & 0x3U) {
    case 0: return 4;   // float32
    case 1: return 4;   // fixed 12.20
    case 2: return 6;   // fixed 16.32
    default: return 8;  // float64
  }
}

double decodeReal(const std::uint8_t* p, std::uint16_t xdi) {
  switch (xdi & 0x3U) {
    case 0: return std::bit_cast<float>(be32(p));
    case 1: return static_cast<double>(static_cast<std::int32_t>(be32(p))) / 1048576.0;
    case 2: {
      // 32-bit fraction, then the 16-bit signed integer part.
      const auto integer = static_cast<std::int16_t>((p[4] << 8U) | p[5]);
      const std::int64_t raw = static_cast<std::int64_t>(integer) * 4294967296LL + static_cast<std::int64_t>(be32(p));
      return static_cast<double>(raw) / 4294967296.0;
    }
    default: return std::bit_cast<double>(be64(p));
  }
}

template <std::size_t N>
bool readReals(const std::uint8_t* p, std::size_t size, std::uint16_t xdi, std::optional<std::array<double, N>>& out) {
  const int width = widthOf(xdi);
  if (size != N * static_cast<std::size_t>(width)) return false;
  std::array<double, N> v{};
  for (std::size_t i = 0; i < N; ++i) v[i] = decodeReal(p + i * static_cast<std::size_t>(width), xdi);
  out = v;
  return true;
}

}  // namespace

std::optional<MtData2Error> parseMtData2(std::span<const std::uint8_t> payload, MtData2& out) noexcept {
  out = MtData2{};
  std::size_t at = 0;
  while (at < payload.size()) {
    if (payload.size() - at < 3) return MtData2Error::kTruncatedItem;
    const auto xdi = static_cast<std::uint16_t>((payload[at] << 8U) | payload[at + 1]);
    const std::size_t size = payload[at + 2];
    at += 3;
    if (payload.size() - at < size) return MtData2Error::kTruncatedItem;
    const std::uint8_t* p = payload.data() + at;
    at += size;
    const std::uint16_t type = xdi & 0xFFF0U;
    const auto frame = static_cast<std::uint8_t>((xdi & 0x000CU) >> 2U);
    bool ok = true;
    switch (type) {
      case xdi::kPacketCounter:
        ok = size == 2;
        if (ok) out.packet_counter = static_cast<std::uint16_t>((p[0] << 8U) | p[1]);
        break;
      case xdi::kSampleTimeFine:
        ok = size == 4;
        if (ok) out.sample_time_fine = be32(p);
        break;
      case xdi::kStatusWord:
        ok = size == 4;
        if (ok) out.status_word = be32(p);
        break;
      case xdi::kTemperature: {
        std::optional<std::array<double, 1>> t;
        ok = readReals(p, size, xdi, t);
        if (ok) out.temperature_c = (*t)[0];
        break;
      }
      case xdi::kQuaternion: ok = readReals(p, size, xdi, out.quaternion_wxyz); break;
      case xdi::kEuler: ok = readReals(p, size, xdi, out.euler_deg); break;
      case xdi::kAcceleration: ok = readReals(p, size, xdi, out.acceleration_m_s2); break;
      case xdi::kRateOfTurn: ok = readReals(p, size, xdi, out.rate_of_turn_rad_s); break;
      case xdi::kMagneticField: ok = readReals(p, size, xdi, out.magnetic_field_au); break;
      default: ++out.unknown_items; continue;
    }
    if (!ok) return MtData2Error::kBadItemSize;
    if (type == xdi::kQuaternion || type == xdi::kEuler || type == xdi::kAcceleration || type == xdi::kRateOfTurn ||
        type == xdi::kMagneticField) {
      out.frame = frame <= 2 ? static_cast<CoordinateFrame>(frame) : CoordinateFrame::kEnu;
    }
  }
  return std::nullopt;
}

namespace {

void appendBe(std::vector<std::uint8_t>& out, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i) out.push_back(static_cast<std::uint8_t>(v >> (8U * static_cast<unsigned>(i))));
}

}  // namespace

void appendItem(std::vector<std::uint8_t>& payload, std::uint16_t xdi, std::span<const double> values) {
  const int width = widthOf(xdi);
  appendBe(payload, xdi, 2);
  payload.push_back(static_cast<std::uint8_t>(values.size() * static_cast<std::size_t>(width)));
  for (const double v : values) {
    switch (xdi & 0x3U) {
      case 0: appendBe(payload, std::bit_cast<std::uint32_t>(static_cast<float>(v)), 4); break;
      case 1:
        appendBe(payload, static_cast<std::uint32_t>(static_cast<std::int32_t>(std::lround(v * 1048576.0))), 4);
        break;
      case 2: {
        const auto raw = static_cast<std::int64_t>(std::llround(v * 4294967296.0));
        appendBe(payload, static_cast<std::uint32_t>(raw & 0xFFFFFFFF), 4);
        appendBe(payload, static_cast<std::uint16_t>(static_cast<std::uint64_t>(raw) >> 32U), 2);
        break;
      }
      default: appendBe(payload, std::bit_cast<std::uint64_t>(v), 8); break;
    }
  }
}

void appendItemU32(std::vector<std::uint8_t>& payload, std::uint16_t xdi, std::uint32_t value) {
  appendBe(payload, xdi, 2);
  payload.push_back(4);
  appendBe(payload, value, 4);
}

void appendItemU16(std::vector<std::uint8_t>& payload, std::uint16_t xdi, std::uint16_t value) {
  appendBe(payload, xdi, 2);
  payload.push_back(2);
  appendBe(payload, value, 2);
}

std::vector<std::uint8_t> outputConfiguration(std::span<const std::pair<std::uint16_t, std::uint16_t>> outputs) {
  std::vector<std::uint8_t> out;
  for (const auto& [xdi, rate] : outputs) {
    appendBe(out, xdi, 2);
    appendBe(out, rate, 2);
  }
  return out;
}

}  // namespace usard::drivers::xsens
