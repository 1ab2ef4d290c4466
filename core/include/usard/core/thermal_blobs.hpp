#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace usard {

/// A read-only view of a 16-bit thermal image in centi-kelvin (radiometric
/// TLinear, as a FLIR Lepton 3.5 delivers it).
struct ThermalImageView {
  const std::uint16_t* pixels{nullptr};
  int width{0};
  int height{0};
  int stride_pixels{0};  ///< pixels from one row to the next
};

/// A connected region of pixels inside the body-temperature band.
struct ThermalBlob {
  double centroid_x{0.0};  ///< [px]
  double centroid_y{0.0};  ///< [px]
  int area_px{0};
  int min_x{0}, min_y{0}, max_x{0}, max_y{0};
  double mean_celsius{0.0};
  double max_celsius{0.0};
  /// Of the pixels bordering the blob, the share hotter than the band: a
  /// person is warmer than what surrounds them, while the band's pixels
  /// around a hotter object (a radiator's rim, a lamp's halo) border it.
  double hotter_border_share{0.0};
};

struct ThermalBlobOptions {
  double min_celsius{28.0};  ///< skin seen through clothing reads cooler than core temperature
  double max_celsius{40.0};
  int min_area_px{4};
};

/// Finds 4-connected blobs of pixels within [min, max] °C. Buffers are sized
/// once for the largest image, so detect() does not allocate.
///
/// Thread-compatible.
class ThermalBlobDetector {
 public:
  ThermalBlobDetector(int max_width, int max_height, ThermalBlobOptions options);

  /// Writes up to out.size() blobs, largest first, and returns how many were
  /// found in total (which may exceed out.size()). Returns 0 for an image
  /// larger than the detector was built for.
  std::size_t detect(const ThermalImageView& image, std::span<ThermalBlob> out) noexcept;

  const ThermalBlobOptions& options() const noexcept { return options_; }

 private:
  int max_width_;
  int max_height_;
  ThermalBlobOptions options_;
  std::vector<std::uint8_t> visited_;
  std::vector<std::int32_t> stack_;
};

}  // namespace usard
