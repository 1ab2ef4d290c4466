#include "usard/core/detection/resize.hpp"

#include <cmath>
#include <cstddef>

namespace usard::detection {
namespace {

#if defined(__x86_64__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#define USARD_RESIZE_CLONES __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef USARD_RESIZE_CLONES
#define USARD_RESIZE_CLONES
#endif

/// The two source rows blended with their 8-bit weights: exact in 16 bits,
/// since the weights sum to 256.
USARD_RESIZE_CLONES void blendRows(const std::uint8_t* __restrict first, const std::uint8_t* __restrict second,
                                   std::uint16_t first_weight, std::uint16_t second_weight,
                                   std::uint16_t* __restrict out, int n) noexcept {
  for (int i = 0; i < n; ++i) {
    out[i] = static_cast<std::uint16_t>(first_weight * first[i] + second_weight * second[i]);
  }
}

/// The blended row resampled along x, rounded once to 8 bits.
USARD_RESIZE_CLONES void blendColumns(const std::uint16_t* __restrict blended, const int* __restrict first,
                                      const int* __restrict second, const std::uint16_t* __restrict first_weight,
                                      const std::uint16_t* __restrict second_weight, std::uint8_t* __restrict out,
                                      int n) noexcept {
  for (int i = 0; i < n; ++i) {
    const std::uint32_t sum = static_cast<std::uint32_t>(first_weight[i]) * blended[first[i]] +
                              static_cast<std::uint32_t>(second_weight[i]) * blended[second[i]];
    out[i] = static_cast<std::uint8_t>((sum + (1U << 15)) >> 16);
  }
}

}  // namespace

LinearExactAxis linearExactAxis(int source, int target) {
  LinearExactAxis axis;
  axis.first.resize(static_cast<std::size_t>(target));
  axis.second.resize(static_cast<std::size_t>(target));
  axis.weight_first.resize(static_cast<std::size_t>(target));
  axis.weight_second.resize(static_cast<std::size_t>(target));
  // cv::resize: the inverse scale is target / source in double, and the
  // source step is its reciprocal.
  const double scale = 1.0 / (static_cast<double>(target) / static_cast<double>(source));
  for (int i = 0; i < target; ++i) {
    const double position = scale * (static_cast<double>(i) + 0.5) - 0.5;
    const int index = static_cast<int>(std::floor(position));
    int first = 0, second = 0;
    std::uint16_t weight_second = 0;
    if (index >= 0 && source > 1) {
      if (index < source - 1) {
        first = index;
        second = index + 1;
        weight_second = static_cast<std::uint16_t>(std::llrint((position - index) * 256.0));
      } else {
        first = second = source - 1;
      }
    }
    const auto at = static_cast<std::size_t>(i);
    axis.first[at] = first;
    axis.second[at] = second;
    axis.weight_first[at] = static_cast<std::uint16_t>(256 - weight_second);
    axis.weight_second[at] = weight_second;
  }
  return axis;
}

void LinearExactResizer::prepare(cv::Size source, cv::Size target, int channels) {
  source_ = source;
  target_ = target;
  channels_ = channels;
  const LinearExactAxis columns = linearExactAxis(source.width, target.width);
  y_ = linearExactAxis(source.height, target.height);
  const auto values = static_cast<std::size_t>(target.width) * static_cast<std::size_t>(channels);
  x_offsets_.resize(values);
  x_offsets_second_.resize(values);
  x_weights_first_.resize(values);
  x_weights_second_.resize(values);
  for (int x = 0; x < target.width; ++x) {
    const auto at = static_cast<std::size_t>(x);
    for (int c = 0; c < channels; ++c) {
      const std::size_t v = at * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c);
      x_offsets_[v] = columns.first[at] * channels + c;
      x_offsets_second_[v] = columns.second[at] * channels + c;
      x_weights_first_[v] = columns.weight_first[at];
      x_weights_second_[v] = columns.weight_second[at];
    }
  }
  blended_.resize(static_cast<std::size_t>(source.width) * static_cast<std::size_t>(channels));
}

void LinearExactResizer::row(const cv::Mat& source, int y, std::uint8_t* out) {
  const auto at = static_cast<std::size_t>(y);
  blendRows(source.ptr<std::uint8_t>(y_.first[at]), source.ptr<std::uint8_t>(y_.second[at]), y_.weight_first[at],
            y_.weight_second[at], blended_.data(), source_.width * channels_);
  blendColumns(blended_.data(), x_offsets_.data(), x_offsets_second_.data(), x_weights_first_.data(),
               x_weights_second_.data(), out, target_.width * channels_);
}

void resizeLinearExact(const cv::Mat& source, cv::Mat& target, cv::Size size) {
  CV_Assert(source.depth() == CV_8U);
  target.create(size, source.type());
  if (size.area() == 0 || source.empty()) return;
  LinearExactResizer resizer;
  resizer.prepare(source.size(), size, source.channels());
  for (int y = 0; y < size.height; ++y) resizer.row(source, y, target.ptr<std::uint8_t>(y));
}

}  // namespace usard::detection
