// Fuzz target: a buffer delivered by the UVC transport as a Lepton frame.
// The first two bytes give the stated height and width offsets.
#include <cstdint>

#include "usard/drivers/lepton/lepton_codec.hpp"

using namespace usard::drivers::lepton;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 2) return 0;
  const int width = kWidth - 2 + data[0] % 4;
  const int height = kImageRows - 1 + data[1] % 4;
  const std::uint8_t* frame = data + 2;
  const std::size_t bytes = size - 2;
  const FrameLayout layout = classifyFrame(bytes, width, height);
  if (layout == FrameLayout::kInvalid) return 0;
  (void)looksLikeRawCounts(frame, static_cast<std::size_t>(kWidth * kImageRows));
  if (layout == FrameLayout::kImageWithTelemetry) {
    const Telemetry t = decodeTelemetry(frame + 2 * kWidth * kImageRows);
    (void)centiKelvinToCelsius(t.fpa_temperature_ck);
  }
  (void)xuControlFor(static_cast<std::uint16_t>(data[0] << 8U | data[1]));
  return 0;
}
