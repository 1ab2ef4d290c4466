#include "usard/core/thermal_blobs.hpp"

#include <algorithm>
#include <cmath>

namespace usard {
namespace {
constexpr double kKelvinAtZeroCelsius = 273.15;

std::uint16_t celsiusToCentiKelvin(double celsius) {
  const double ck = std::round((celsius + kKelvinAtZeroCelsius) * 100.0);
  return static_cast<std::uint16_t>(std::clamp(ck, 0.0, 65535.0));
}
}  // namespace

ThermalBlobDetector::ThermalBlobDetector(int max_width, int max_height, ThermalBlobOptions options)
    : max_width_(max_width),
      max_height_(max_height),
      options_(options),
      visited_(static_cast<std::size_t>(max_width) * static_cast<std::size_t>(max_height)),
      stack_(static_cast<std::size_t>(max_width) * static_cast<std::size_t>(max_height)) {}

std::size_t ThermalBlobDetector::detect(const ThermalImageView& image, std::span<ThermalBlob> out) noexcept {
  if (image.pixels == nullptr || image.width <= 0 || image.height <= 0 || image.width > max_width_ ||
      image.height > max_height_ || image.stride_pixels < image.width) {
    return 0;
  }
  const std::uint16_t lo = celsiusToCentiKelvin(options_.min_celsius);
  const std::uint16_t hi = celsiusToCentiKelvin(options_.max_celsius);
  const int w = image.width;
  const int h = image.height;
  std::fill_n(visited_.begin(), static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0);
  auto in_band = [&](int x, int y) {
    const std::uint16_t v = image.pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(image.stride_pixels) +
                                         static_cast<std::size_t>(x)];
    return v >= lo && v <= hi;
  };

  std::size_t found = 0;
  std::size_t kept = 0;
  for (int y0 = 0; y0 < h; ++y0) {
    for (int x0 = 0; x0 < w; ++x0) {
      const int start = y0 * w + x0;
      if (visited_[static_cast<std::size_t>(start)] != 0 || !in_band(x0, y0)) continue;
      // Flood fill with an explicit stack: each pixel is pushed at most once.
      ThermalBlob blob{0, 0, 0, x0, y0, x0, y0, 0, 0};
      double sum_x = 0, sum_y = 0, sum_ck = 0, max_ck = 0;
      int border = 0, hotter_border = 0;
      std::size_t top = 0;
      stack_[top++] = start;
      visited_[static_cast<std::size_t>(start)] = 1;
      while (top > 0) {
        const int p = stack_[--top];
        const int x = p % w;
        const int y = p / w;
        const double ck = image.pixels[static_cast<std::size_t>(y) * static_cast<std::size_t>(image.stride_pixels) +
                                       static_cast<std::size_t>(x)];
        ++blob.area_px;
        sum_x += x;
        sum_y += y;
        sum_ck += ck;
        max_ck = std::max(max_ck, ck);
        blob.min_x = std::min(blob.min_x, x);
        blob.max_x = std::max(blob.max_x, x);
        blob.min_y = std::min(blob.min_y, y);
        blob.max_y = std::max(blob.max_y, y);
        const int nx[4] = {x - 1, x + 1, x, x};
        const int ny[4] = {y, y, y - 1, y + 1};
        for (int k = 0; k < 4; ++k) {
          if (nx[k] < 0 || ny[k] < 0 || nx[k] >= w || ny[k] >= h) continue;
          const int q = ny[k] * w + nx[k];
          if (!in_band(nx[k], ny[k])) {
            // A border pixel (counted once per blob pixel it touches).
            ++border;
            if (image.pixels[static_cast<std::size_t>(ny[k]) * static_cast<std::size_t>(image.stride_pixels) +
                             static_cast<std::size_t>(nx[k])] > hi) {
              ++hotter_border;
            }
            continue;
          }
          if (visited_[static_cast<std::size_t>(q)] != 0) continue;
          visited_[static_cast<std::size_t>(q)] = 1;
          stack_[top++] = q;
        }
      }
      if (blob.area_px < options_.min_area_px) continue;
      const double n = blob.area_px;
      blob.centroid_x = sum_x / n;
      blob.centroid_y = sum_y / n;
      blob.mean_celsius = sum_ck / n / 100.0 - kKelvinAtZeroCelsius;
      blob.max_celsius = max_ck / 100.0 - kKelvinAtZeroCelsius;
      blob.hotter_border_share = border > 0 ? static_cast<double>(hotter_border) / border : 0.0;
      ++found;
      // Keep the largest blobs: insert into the sorted prefix of `out`.
      std::size_t pos = kept;
      while (pos > 0 && out[pos - 1].area_px < blob.area_px) --pos;
      if (pos < out.size()) {
        const std::size_t last = std::min(kept, out.size() - 1);
        for (std::size_t i = last; i > pos; --i) out[i] = out[i - 1];
        out[pos] = blob;
        kept = std::min(kept + 1, out.size());
      }
    }
  }
  return found;
}

}  // namespace usard
