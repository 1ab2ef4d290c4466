#include "usard/drivers/lepton/lepton_codec.hpp"

namespace usard::drivers::lepton {
namespace {

std::uint16_t word(const std::uint8_t* row, int i) noexcept {
  return static_cast<std::uint16_t>(row[2 * i] | (row[2 * i + 1] << 8U));
}

std::uint32_t dword(const std::uint8_t* row, int i) noexcept {
  return static_cast<std::uint32_t>(word(row, i)) | (static_cast<std::uint32_t>(word(row, i + 1)) << 16U);
}

void putWord(std::uint8_t* row, int i, std::uint16_t v) noexcept {
  row[2 * i] = static_cast<std::uint8_t>(v & 0xFFU);
  row[2 * i + 1] = static_cast<std::uint8_t>(v >> 8U);
}

void putDword(std::uint8_t* row, int i, std::uint32_t v) noexcept {
  putWord(row, i, static_cast<std::uint16_t>(v & 0xFFFFU));
  putWord(row, i + 1, static_cast<std::uint16_t>(v >> 16U));
}

}  // namespace

FrameLayout classifyFrame(std::size_t bytes, int width, int height) noexcept {
  if (width != kWidth || bytes != static_cast<std::size_t>(2 * width * height)) return FrameLayout::kInvalid;
  if (height == kImageRows) return FrameLayout::kImage;
  if (height == kImageRows + kTelemetryRows) return FrameLayout::kImageWithTelemetry;
  return FrameLayout::kInvalid;
}

Telemetry decodeTelemetry(const std::uint8_t* row_a) noexcept {
  Telemetry t;
  t.revision = word(row_a, 0);
  t.uptime_ms = dword(row_a, 1);
  t.status = dword(row_a, 3);
  t.ffc = static_cast<FfcState>((t.status >> 4U) & 0x3U);
  t.frame_counter = dword(row_a, 20);
  t.frame_mean = word(row_a, 22);
  t.fpa_temperature_ck = word(row_a, 24);
  t.fpa_temperature_at_ffc_ck = word(row_a, 29);
  t.uptime_at_ffc_ms = dword(row_a, 30);
  return t;
}

void encodeTelemetry(const Telemetry& t, std::uint8_t* row_a) noexcept {
  for (int i = 0; i < 2 * kWidth; ++i) row_a[i] = 0;
  putWord(row_a, 0, t.revision);
  putDword(row_a, 1, t.uptime_ms);
  putDword(row_a, 3, (t.status & ~0x30U) | (static_cast<std::uint32_t>(t.ffc) << 4U));
  putDword(row_a, 20, t.frame_counter);
  putWord(row_a, 22, t.frame_mean);
  putWord(row_a, 24, t.fpa_temperature_ck);
  putWord(row_a, 29, t.fpa_temperature_at_ffc_ck);
  putDword(row_a, 30, t.uptime_at_ffc_ms);
}

bool looksLikeRawCounts(const std::uint8_t* pixels, std::size_t pixel_count) noexcept {
  for (std::size_t i = 0; i < pixel_count; ++i) {
    if ((pixels[2 * i] | (pixels[2 * i + 1] << 8U)) > 16383) return false;
  }
  return true;
}

std::optional<XuControl> xuControlFor(std::uint16_t command_id) noexcept {
  std::uint8_t unit = 0;
  switch (command_id & 0x3F00U) {
    case 0x0100: unit = 3; break;  // AGC
    case 0x0200: unit = 6; break;  // SYS
    case 0x0300: unit = 7; break;  // VID
    case 0x0800: unit = 4; break;  // OEM (with the 0x4000 OEM bit)
    case 0x0E00: unit = 5; break;  // RAD (0x4E00)
    default: return std::nullopt;
  }
  int selector = (command_id & 0xFFU) / 4 + 1;
  if (selector > 31) {
    unit = static_cast<std::uint8_t>(unit + 0x10);
    selector -= 31;
  }
  return XuControl{unit, static_cast<std::uint8_t>(selector)};
}

std::string leptonResultName(int code) {
  switch (code) {
    case 0: return "LEP_OK";
    case -1: return "LEP_ERROR";
    case -2: return "LEP_NOT_READY";
    case -3: return "LEP_RANGE_ERROR";
    case -4: return "LEP_CHECKSUM_ERROR";
    case -5: return "LEP_BAD_ARG_POINTER_ERROR";
    case -6: return "LEP_DATA_SIZE_ERROR";
    case -7: return "LEP_UNDEFINED_FUNCTION_ERROR";
    case -109: return "LEP_TIMEOUT_ERROR";
    case -110: return "LEP_COMM_ERROR_READING_COMM";
    case -111: return "LEP_COMM_ERROR_WRITING_COMM";
    default: return "Lepton result " + std::to_string(code);
  }
}

}  // namespace usard::drivers::lepton
