#include "usard/core/detection/resize.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "usard/core/sanitizers.hpp"

#if defined(__x86_64__)
#include <immintrin.h>
#endif

namespace usard::detection {
namespace {

#if defined(__x86_64__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(USARD_SANITIZED)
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

/// The blended row as pairs: value j in the low half, value j + stride (the
/// next pixel's, or 0 past the end) in the high half, so that one load
/// fetches both taps of an output value.
USARD_RESIZE_CLONES void pairUp(const std::uint16_t* __restrict blended, int n, int stride,
                                std::uint32_t* __restrict pairs) noexcept {
  const int paired = n - stride;
  for (int j = 0; j < paired; ++j) {
    pairs[j] = static_cast<std::uint32_t>(blended[j]) | (static_cast<std::uint32_t>(blended[j + stride]) << 16);
  }
  for (int j = std::max(paired, 0); j < n; ++j) pairs[j] = blended[j];
}

/// The paired row resampled along x (a tap's second weight is 0 where its
/// pixel has no right neighbour), rounded once to 8 bits.
void blendPairs(const std::uint32_t* __restrict pairs, const int* __restrict first,
                const std::uint16_t* __restrict first_weight, const std::uint16_t* __restrict second_weight,
                std::uint8_t* __restrict out, int n) noexcept {
  for (int i = 0; i < n; ++i) {
    const std::uint32_t pair = pairs[first[i]];
    const std::uint32_t sum = first_weight[i] * (pair & 0xFFFFU) + second_weight[i] * (pair >> 16);
    out[i] = static_cast<std::uint8_t>((sum + (1U << 15)) >> 16);
  }
}

#if defined(__x86_64__) && !defined(USARD_SANITIZED)
/// blendPairs eight values at a time with AVX2; the portable loop above is
/// the path everywhere else (ARM, old x86). Where a group's eight taps lie
/// within 16 pairs of its first (`span[g]`, the usual case for pyramid
/// scales), two loads and two permutes fetch them; gathers, slow on CPUs
/// with the Downfall mitigation, only otherwise.
__attribute__((target("avx2"))) void blendPairsAvx2(const std::uint32_t* pairs, const int* first,
                                                    const std::uint16_t* first_weight,
                                                    const std::uint16_t* second_weight, const std::uint8_t* near,
                                                    const int* group_base, std::uint8_t* out, int n) noexcept {
  const __m256i low = _mm256_set1_epi32(0xFFFF), half = _mm256_set1_epi32(1 << 15);
  const __m256i seven = _mm256_set1_epi32(7);
  int i = 0;
  for (; i + 8 <= n; i += 8) {
    const __m256i index = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(first + i));
    __m256i pair;
    if (near[i / 8] != 0) {
      const std::uint32_t* base = pairs + group_base[i / 8];
      const __m256i local = _mm256_sub_epi32(index, _mm256_set1_epi32(group_base[i / 8]));
      const __m256i lo = _mm256_permutevar8x32_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(base)), local);
      const __m256i hi =
          _mm256_permutevar8x32_epi32(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(base + 8)), local);
      pair = _mm256_blendv_epi8(lo, hi, _mm256_cmpgt_epi32(local, seven));
    } else {
      pair = _mm256_i32gather_epi32(reinterpret_cast<const int*>(pairs), index, 4);
    }
    const __m256i w0 = _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(first_weight + i)));
    const __m256i w1 = _mm256_cvtepu16_epi32(_mm_loadu_si128(reinterpret_cast<const __m128i*>(second_weight + i)));
    __m256i sum = _mm256_add_epi32(_mm256_mullo_epi32(w0, _mm256_and_si256(pair, low)),
                                   _mm256_mullo_epi32(w1, _mm256_srli_epi32(pair, 16)));
    sum = _mm256_srli_epi32(_mm256_add_epi32(sum, half), 16);  // 0..255 per lane
    const __m128i words = _mm_packus_epi32(_mm256_castsi256_si128(sum), _mm256_extracti128_si256(sum, 1));
    _mm_storel_epi64(reinterpret_cast<__m128i*>(out + i), _mm_packus_epi16(words, words));
  }
  blendPairs(pairs, first + i, first_weight + i, second_weight + i, out + i, n - i);
}
const bool kHasAvx2 = __builtin_cpu_supports("avx2");
#endif

void blendColumnsFast(const std::uint32_t* pairs, const int* first, const std::uint16_t* first_weight,
                      const std::uint16_t* second_weight, [[maybe_unused]] const std::uint8_t* near,
                      [[maybe_unused]] const int* group_base, std::uint8_t* out, int n) noexcept {
#if defined(__x86_64__) && !defined(USARD_SANITIZED)
  if (kHasAvx2) {
    blendPairsAvx2(pairs, first, first_weight, second_weight, near, group_base, out, n);
    return;
  }
#endif
  blendPairs(pairs, first, first_weight, second_weight, out, n);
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
  x_weights_first_.resize(values);
  x_weights_second_.resize(values);
  for (int x = 0; x < target.width; ++x) {
    const auto at = static_cast<std::size_t>(x);
    for (int c = 0; c < channels; ++c) {
      const std::size_t v = at * static_cast<std::size_t>(channels) + static_cast<std::size_t>(c);
      x_offsets_[v] = columns.first[at] * channels + c;
      x_weights_first_[v] = columns.weight_first[at];
      x_weights_second_[v] = columns.weight_second[at];
    }
  }
  blended_.resize(static_cast<std::size_t>(source.width) * static_cast<std::size_t>(channels));
  pairs_.assign(blended_.size() + 16, 0);  // room for a group's 16-pair load at the end
  // Per group of eight output values: the lowest tap, and whether all its
  // taps lie within 16 pairs of it (when enlarging, a group's channels may
  // step back to the same pixel, so the first value's tap is not the lowest).
  near_.assign(values / 8 + 1, 0);
  group_base_.assign(values / 8 + 1, 0);
  for (std::size_t g = 0; g + 8 <= values; g += 8) {
    const auto [low, high] = std::minmax_element(x_offsets_.begin() + static_cast<std::ptrdiff_t>(g),
                                                 x_offsets_.begin() + static_cast<std::ptrdiff_t>(g + 8));
    group_base_[g / 8] = *low;
    near_[g / 8] = *high - *low < 16 ? 1 : 0;
  }
}

void LinearExactResizer::row(const cv::Mat& source, int y, std::uint8_t* out) {
  const auto at = static_cast<std::size_t>(y);
  blendRows(source.ptr<std::uint8_t>(y_.first[at]), source.ptr<std::uint8_t>(y_.second[at]), y_.weight_first[at],
            y_.weight_second[at], blended_.data(), source_.width * channels_);
  pairUp(blended_.data(), source_.width * channels_, channels_, pairs_.data());
  blendColumnsFast(pairs_.data(), x_offsets_.data(), x_weights_first_.data(), x_weights_second_.data(), near_.data(),
                   group_base_.data(), out, target_.width * channels_);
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
