#pragma once

#include <opencv2/core/mat.hpp>

#include <cstdint>
#include <vector>

namespace usard::detection {

/// One axis of cv::resize's INTER_LINEAR_EXACT: per target index, the two
/// source indices (equal at an edge) and their weights out of 256.
struct LinearExactAxis {
  std::vector<int> first, second;
  std::vector<std::uint16_t> weight_first, weight_second;
};
[[nodiscard]] LinearExactAxis linearExactAxis(int source, int target);

/// cv::resize with INTER_LINEAR_EXACT for 8-bit images, row by row, with
/// the same results bit for bit: per axis, source position (i + 0.5) / scale
/// - 0.5 in double, its fraction rounded to 8 bits (ties to even), edges
/// replicated; each output value is the exact integer bilinear sum of the
/// four 8-bit weights times the pixels, rounded once (+2^15, >> 16). As the
/// sum is exact, the columns may be blended before the rows: a row costs one
/// vectorised pass over the source width and one over the target's.
class LinearExactResizer {
 public:
  /// Sets up the weights; buffers are kept for the next call.
  void prepare(cv::Size source, cv::Size target, int channels);
  /// Row `y` of the resized image: target.width * channels bytes to `out`.
  void row(const cv::Mat& source, int y, std::uint8_t* out);
  [[nodiscard]] cv::Size target() const noexcept { return target_; }

 private:
  struct Axis {
    std::vector<int> first, second;                          ///< the two source indices (equal at an edge)
    std::vector<std::uint16_t> weight_first, weight_second;  ///< out of 256
  };
  static void weights(int source, int target, Axis& axis);
  cv::Size source_, target_;
  int channels_{1};
  LinearExactAxis y_;
  std::vector<int> x_offsets_;  ///< per output value: its source value index (first pixel)
  std::vector<std::uint16_t> x_weights_first_, x_weights_second_;  ///< per output value
  std::vector<std::uint16_t> blended_;                             ///< the source row blend
  std::vector<std::uint32_t> pairs_;                               ///< the blend as (value, next pixel's value)
  std::vector<std::uint8_t> near_;  ///< per 8 output values: taps within 16 pairs of the first
  std::vector<int> group_base_;     ///< per 8 output values: their lowest tap
};

/// The whole image through LinearExactResizer (what cv::resize gives).
void resizeLinearExact(const cv::Mat& source, cv::Mat& target, cv::Size size);

}  // namespace usard::detection
