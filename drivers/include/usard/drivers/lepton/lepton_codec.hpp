#pragma once

// FLIR Lepton 3.5 on a PureThermal board: what its Y16 frames hold. Pure
// functions, no I/O (see ../shared/reference/drivers.md §2).
//
// - Y16 160x120, or 160x122 with the telemetry footer (rows 120-121); 2
//   bytes per pixel, little-endian. With TLinear on, a pixel is kelvin x 100.
// - Telemetry row A: w0 revision, w1-2 uptime [ms], w3-4 status (FFC state
//   in bits 4-5), w20-21 frame counter, w22 frame mean, w24 FPA temperature
//   [cK], w29 FPA temperature at the last FFC [cK], w30-31 uptime at the
//   last FFC [ms]. 32-bit fields: low word first (to confirm on the bench
//   against the Lepton IDD; see the bench checklist).
// - CCI commands through UVC extension units: unit = module (AGC 3, OEM 4,
//   RAD 5, SYS 6, VID 7), selector = offset / 4 + 1, and past 31 selectors
//   the second unit (unit + 0x10).

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>

namespace usard::drivers::lepton {

inline constexpr int kWidth = 160;
inline constexpr int kImageRows = 120;
inline constexpr int kTelemetryRows = 2;
/// One frame as the camera sends it: 16-bit pixels, image and telemetry rows.
inline constexpr std::size_t kMaxFrameBytes = 2 * kWidth * (kImageRows + kTelemetryRows);
inline constexpr std::uint16_t kVendorId = 0x1e4e;  ///< PureThermal
inline constexpr std::uint16_t kProductId = 0x0100;

enum class FfcState : std::uint8_t { kNeverCommanded, kImminent, kInProgress, kComplete };

struct Telemetry {
  std::uint16_t revision{0};
  std::uint32_t uptime_ms{0};
  std::uint32_t status{0};
  FfcState ffc{FfcState::kNeverCommanded};
  std::uint32_t frame_counter{0};
  std::uint16_t frame_mean{0};
  std::uint16_t fpa_temperature_ck{0};
  std::uint16_t fpa_temperature_at_ffc_ck{0};
  std::uint32_t uptime_at_ffc_ms{0};
};

enum class FrameLayout : std::uint8_t {
  kImage,               ///< 160x120
  kImageWithTelemetry,  ///< 160x122
  kInvalid,             ///< any other size: a short or corrupt transfer
};

/// What a delivered buffer is, from its size and stated geometry: the
/// bytes must be exactly 2 x width x height (UVC has no checksum).
FrameLayout classifyFrame(std::size_t bytes, int width, int height) noexcept;

/// Telemetry row A: the 160 little-endian words after the image rows.
Telemetry decodeTelemetry(const std::uint8_t* row_a) noexcept;

/// Writes telemetry row A (for emulators and tests).
void encodeTelemetry(const Telemetry& t, std::uint8_t* row_a) noexcept;

/// A pixel's temperature [°C] with TLinear at 0.01 K.
constexpr double centiKelvinToCelsius(std::uint16_t v) noexcept {
  return static_cast<double>(v) / 100.0 - 273.15;
}

/// TLinear is off when no pixel is above the 14-bit counts' range: every
/// centi-kelvin value above -109 °C exceeds 16383.
bool looksLikeRawCounts(const std::uint8_t* pixels, std::size_t pixel_count) noexcept;

/// A UVC extension-unit address for a CCI command id.
struct XuControl {
  std::uint8_t unit{0};
  std::uint8_t selector{0};
};
std::optional<XuControl> xuControlFor(std::uint16_t command_id) noexcept;

inline constexpr std::uint16_t kRadTLinearEnable = 0x4EC0;
inline constexpr std::uint16_t kSysFlirSerial = 0x0208;
inline constexpr std::uint16_t kOemSoftwareVersion = 0x4820;

/// Lepton SDK result codes by name (LEP_OK 0, LEP_ERROR -1, ...).
std::string leptonResultName(int code);

}  // namespace usard::drivers::lepton
