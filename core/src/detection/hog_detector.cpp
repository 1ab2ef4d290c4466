// HOG+SVM sliding windows with cv::HOGDescriptor's numerics. Each step names
// the detail of OpenCV's implementation it follows, since bit-level agreement
// depends on the order of float operations as much as on the formulas.

#include <opencv2/core.hpp>
#include <opencv2/core/hal/hal.hpp>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <array>
#include <atomic>
#include <cfloat>
#include <chrono>
#include <cmath>
#include <numbers>
#include <numeric>

#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/resize.hpp"
#include "usard/core/sanitizers.hpp"

namespace usard::detection {

struct HogDetector::Level {
  cv::Mat resized;
  cv::Size padding;
  cv::Size padded;  ///< the image plus the padding on every side
  /// Per padded pixel: the magnitude split between its two nearest
  /// orientation bins, and those bins (OpenCV's grad and qangle).
  std::vector<float> grad;
  std::vector<std::uint8_t> bins;
  std::vector<float> dx, dy, magnitude, angle;  ///< one row
  std::vector<int> xmap, ymap;
  int direct_begin{0}, direct_end{0};  ///< the padded columns that read the source unreflected
  std::array<float, 256> lut{};        ///< 8-bit value to float, with the gamma
  std::vector<float> rows;             ///< three source rows as float planes
  std::array<int, 3> row_of_slot{};    ///< which source row each of them holds
  std::array<int, 3> current_rows{};   ///< the source rows the current output row reads
  std::vector<float> row_sums;
  std::vector<std::size_t> block_offsets;  ///< of a window's blocks from its first
  /// Normalised block histograms at every grid position (a step of `step`
  /// pixels in the padded image), row by row.
  int step{8};
  cv::Size grid;
  std::vector<float> blocks;
  // The streaming kFast pass (scanLevelFast).
  std::vector<float> row_grad;         ///< one padded row of votes
  std::vector<std::uint8_t> row_bins;  ///< and their bins
  std::vector<float> column_sums;      ///< one row's votes summed per block column
  std::vector<float> block_rows;       ///< two open block rows: top and bottom cells
  std::vector<float> transposed;       ///< blocks as [grid row][histogram value][grid column]
  std::size_t transposed_pitch{0};     ///< floats from one value's grid row to the next
  std::vector<double> window_scores;   ///< one row of windows
  HogStageTimes times;
  double resize_in_gradients_s{0};
  bool resizing{false};  ///< the level is resampled from the input as rows are read
  LinearExactResizer resizer;
  std::vector<std::uint8_t> resized_row;
};

namespace {

using StageClock = std::chrono::steady_clock;

/// Adds the time since `since` to `total` and restarts it; nothing unless on.
void lap(bool on, StageClock::time_point& since, double& total) noexcept {
  if (!on) return;
  const auto now = StageClock::now();
  total += std::chrono::duration<double>(now - since).count();
  since = now;
}

// Kernels written as plain loops for the compiler to vectorise: SSE2 or
// NEON by default, and on x86-64 an AVX2 clone chosen at load time where
// the CPU has it (not in sanitizer builds).
#if defined(__x86_64__) && defined(__has_attribute)
#if __has_attribute(target_clones) && !defined(USARD_SANITIZED)
#define USARD_HOG_CLONES __attribute__((target_clones("avx2", "default")))
#endif
#endif
#ifndef USARD_HOG_CLONES
#define USARD_HOG_CLONES
#endif

/// Per pixel, the central differences of the colour channel with the
/// largest squared gradient, by the rule of OpenCV's vector loop (ties go to
/// the later channel unless the first is at least as strong).
USARD_HOG_CLONES void strongestChannel(const float* r0, const float* r1, const float* r2, const float* p0,
                                       const float* p1, const float* p2, const float* n0, const float* n1,
                                       const float* n2, float* __restrict gx, float* __restrict gy,
                                       int count) noexcept {
  for (int x = 0; x < count; ++x) {
    const float dx0 = r0[x + 2] - r0[x], dy0 = n0[x + 1] - p0[x + 1];
    const float dx1 = r1[x + 2] - r1[x], dy1 = n1[x + 1] - p1[x + 1];
    const float dx2 = r2[x + 2] - r2[x], dy2 = n2[x + 1] - p2[x + 1];
    const float m0 = dx0 * dx0 + dy0 * dy0, m1 = dx1 * dx1 + dy1 * dy1, m2 = dx2 * dx2 + dy2 * dy2;
    const bool two = m2 > m1;
    float bx = two ? dx2 : dx1, by = two ? dy2 : dy1;
    const bool not_first = (m1 < m2 ? m2 : m1) > m0;
    gx[x] = not_first ? bx : dx0;
    gy[x] = not_first ? by : dy0;
  }
}

/// Gamma correction of interleaved RGB into three planes: the square root
/// of each value, correctly rounded as std::sqrt and the table are.
USARD_HOG_CLONES void squareRootPlanes(const std::uint8_t* __restrict rgb, float* __restrict p0, float* __restrict p1,
                                       float* __restrict p2, int count) noexcept {
  for (int x = 0; x < count; ++x) {
    p0[x] = std::sqrt(static_cast<float>(rgb[3 * x]));
    p1[x] = std::sqrt(static_cast<float>(rgb[3 * x + 1]));
    p2[x] = std::sqrt(static_cast<float>(rgb[3 * x + 2]));
  }
}

/// The same for one channel.
USARD_HOG_CLONES void squareRootPlane(const std::uint8_t* __restrict grey, float* __restrict plane,
                                      int count) noexcept {
  for (int x = 0; x < count; ++x) plane[x] = std::sqrt(static_cast<float>(grey[x]));
}

/// The fast numerics' gradient votes in one pass over a row's differences:
/// the magnitude as cv::magnitude computes it, the angle by the polynomial
/// cv::fastAtan32f evaluates (within 0.01 degrees of atan2; only the
/// rounding of its multiply-adds may differ), and storeVotes' split. One
/// loop instead of OpenCV's three calls and the store between each.
USARD_HOG_CLONES void votesFromDifferences(const float* __restrict gx, const float* __restrict gy, int count,
                                           float bins_per_radian, int nbins, float* __restrict grad,
                                           std::uint8_t* __restrict bins) noexcept {
  constexpr auto kDegrees = static_cast<float>(180.0 / std::numbers::pi);
  constexpr float p1 = 0.9997878412794807F * kDegrees, p3 = -0.3258083974640975F * kDegrees;
  constexpr float p5 = 0.1555786518463281F * kDegrees, p7 = -0.04432655554792128F * kDegrees;
  constexpr auto kEpsilon = static_cast<float>(DBL_EPSILON);
  constexpr auto kRadians = static_cast<float>(std::numbers::pi / 180.0);
  for (int x = 0; x < count; ++x) {
    const float dx = gx[x], dy = gy[x];
    const float magnitude = std::sqrt(dx * dx + dy * dy);
    const float ax = std::fabs(dx), ay = std::fabs(dy);
    const float smaller = ax < ay ? ax : ay, larger = ax < ay ? ay : ax;
    const float c = smaller / (larger + kEpsilon);
    const float cc = c * c;
    // Every arm computed, then chosen: selects the compiler may vectorise.
    const float octant = (((p7 * cc + p5) * cc + p3) * cc + p1) * c;
    const float quadrant = ax >= ay ? octant : 90.F - octant;
    const float half = dx < 0 ? 180.F - quadrant : quadrant;
    const float degrees = dy < 0 ? 360.F - half : half;
    const float position = degrees * kRadians * bins_per_radian - 0.5F;
    const int toward_zero = static_cast<int>(position);
    const int bin0 = toward_zero - (position < static_cast<float>(toward_zero) ? 1 : 0);  // floor
    const float share = position - static_cast<float>(bin0);
    int bin = bin0;
    grad[2 * x] = magnitude * (1.F - share);
    grad[2 * x + 1] = magnitude * share;
    bin += bin < 0 ? nbins : 0;
    bin -= bin >= nbins ? nbins : 0;
    const int up = bin + 1 < nbins ? bin + 1 : 0;
    bins[2 * x] = static_cast<std::uint8_t>(bin);
    bins[2 * x + 1] = static_cast<std::uint8_t>(up);
  }
}

/// OpenCV's vote split for four pixels, from their angles in bins less a
/// half: the magnitude shared between the two nearest bins, and the bins.
inline void storeVotes(cv::v_float32x4 angle, cv::v_float32x4 magnitude, int nbins, float* grad,
                       std::uint8_t* bins) noexcept {
  const cv::v_int32x4 floor = cv::v_floor(angle);
  angle = angle - cv::v_cvt_f32(floor);
  cv::v_float32x4 lo, hi;
  cv::v_zip(magnitude * (cv::v_setall_f32(1.F) - angle), magnitude * angle, lo, hi);
  cv::v_store(grad, lo);
  cv::v_store(grad + 4, hi);
  const cv::v_int32x4 n = cv::v_setall_s32(nbins);
  cv::v_int32x4 bin = floor + (n & (floor < cv::v_setzero_s32()));
  bin = bin - (n & (bin >= n));
  cv::v_int32x4 up = bin + cv::v_setall_s32(1);
  up = up & (up < n);
  // (bin, up) per pixel as bytes: interleave, narrow twice, store eight.
  cv::v_int32x4 first, second;
  cv::v_zip(bin, up, first, second);
  const cv::v_int16x8 words = cv::v_pack(first, second);
  cv::v_store_low(bins, cv::v_pack_u(words, words));
}

struct BlockGrid {
  int step;
  cv::Size padding;
};

/// Blocks on a grid of the step both strides share (OpenCV's cacheStride),
/// and the padding rounded up to it per axis, as cv::HOGDescriptor does.
BlockGrid blockGrid(cv::Size window_stride, cv::Size block_stride, cv::Size padding) noexcept {
  const int step_x = std::gcd(window_stride.width, block_stride.width);
  const int step_y = std::gcd(window_stride.height, block_stride.height);
  const auto align = [](int v, int to) { return (std::max(v, 0) + to - 1) / to * to; };
  return {std::gcd(step_x, step_y), {align(padding.width, step_x), align(padding.height, step_y)}};
}

/// cvRound: to nearest, ties to even (the FPU's default mode).
int roundToInt(double v) noexcept {
  return static_cast<int>(std::lrint(v));
}

}  // namespace

void separableHogWeights(const HogParameters& p, std::vector<float>& columns, std::vector<float>& rows) {
  // Along x, block column j adds to cell column cx with exp(-dj * scale)
  // times its bilinear weight (cv::HOGCache's Gaussian and cell weights
  // factored); the same along y.
  const auto sigma = static_cast<float>(p.sigma());
  const float scale = 1.F / (sigma * sigma * 2);
  const auto profile = [&](int n, int cell, float half_size, std::vector<float>& out) {
    out.assign(static_cast<std::size_t>(n) * 2, 0.0F);
    for (int j = 0; j < n; ++j) {
      float d = static_cast<float>(j) - half_size;
      d *= d;
      const float g = std::exp(-d * scale);
      float c = (static_cast<float>(j) + 0.5F) / static_cast<float>(cell) - 0.5F;
      const int c0 = static_cast<int>(std::floor(c));
      c -= static_cast<float>(c0);
      float w0 = 0, w1 = 0;
      if (c0 < 0) {
        w0 = c;  // only the first cell, from its outer half
      } else if (c0 >= 1) {
        w1 = 1.F - c;  // only the second cell
      } else {
        w0 = 1.F - c;
        w1 = c;
      }
      out[2 * static_cast<std::size_t>(j)] = g * w0;
      out[2 * static_cast<std::size_t>(j) + 1] = g * w1;
    }
  };
  profile(p.block.width, p.cell.width, static_cast<float>(p.block.width) * 0.5F, columns);
  profile(p.block.height, p.cell.height, static_cast<float>(p.block.height) * 0.5F, rows);
}

std::vector<double> hogPyramidScales(cv::Size image, cv::Size window, const HogDetectOptions& options) {
  // cv::HOGDescriptor::detectMultiScale's levels.
  std::vector<double> scales;
  double scale = 1.0;
  for (int level = 0; level < std::max(1, options.max_levels); ++level) {
    scales.push_back(scale);
    if (roundToInt(image.width / scale) < window.width || roundToInt(image.height / scale) < window.height ||
        options.scale_step <= 1.0) {
      if (level > 0) scales.pop_back();
      break;
    }
    scale *= options.scale_step;
  }
  return scales;
}

bool hogLevelInObjectRange(double scale, cv::Size window, const HogDetectOptions& options) noexcept {
  const int height = roundToInt(window.height * scale);
  return (options.min_object_height <= 0 || height >= options.min_object_height) &&
         (options.max_object_height <= 0 || height <= options.max_object_height);
}

cv::Size hogAlignedPadding(cv::Size window_stride, cv::Size block_stride, cv::Size padding) noexcept {
  return blockGrid(window_stride, block_stride, padding).padding;
}

HogDetector::HogDetector(HogModel model, HogNumerics numerics) : model_(std::move(model)) {
  // cv::HOGCache::init: per pixel of a block, its Gaussian weight and the
  // cells it adds to with their bilinear weights, enumerated column by
  // column and grouped by how many cells the pixel reaches.
  const HogParameters& p = model_.parameters;
  const cv::Size cells = p.cellsPerBlock();
  const auto sigma = static_cast<float>(p.sigma());
  const float scale = 1.F / (sigma * sigma * 2);
  const float bh = static_cast<float>(p.block.height) * 0.5F, bw = static_cast<float>(p.block.width) * 0.5F;
  std::vector<PixelWeight> one, two, four;
  for (int j = 0; j < p.block.width; ++j) {
    for (int i = 0; i < p.block.height; ++i) {
      PixelWeight w{j, i, {0, 0, 0, 0}, {0, 0, 0, 0}, 0.0F};
      float di = static_cast<float>(i) - bh;
      di *= di;
      float dj = static_cast<float>(j) - bw;
      dj *= dj;
      w.gauss = std::exp(-(di + dj) * scale);
      float cell_x = (static_cast<float>(j) + 0.5F) / static_cast<float>(p.cell.width) - 0.5F;
      float cell_y = (static_cast<float>(i) + 0.5F) / static_cast<float>(p.cell.height) - 0.5F;
      const int x0 = static_cast<int>(std::floor(cell_x)), y0 = static_cast<int>(std::floor(cell_y));
      int x1 = x0 + 1, y1 = y0 + 1;
      cell_x -= static_cast<float>(x0);
      cell_y -= static_cast<float>(y0);
      const auto inside = [](int v, int n) { return static_cast<unsigned>(v) < static_cast<unsigned>(n); };
      const auto hist = [&](int cx, int cy) { return (cx * cells.height + cy) * p.bins; };
      const bool both_x = inside(x0, cells.width) && inside(x1, cells.width);
      const bool both_y = inside(y0, cells.height) && inside(y1, cells.height);
      if (both_x && both_y) {
        w.hist_offset[0] = hist(x0, y0);
        w.hist_weight[0] = (1.F - cell_x) * (1.F - cell_y);
        w.hist_offset[1] = hist(x1, y0);
        w.hist_weight[1] = cell_x * (1.F - cell_y);
        w.hist_offset[2] = hist(x0, y1);
        w.hist_weight[2] = (1.F - cell_x) * cell_y;
        w.hist_offset[3] = hist(x1, y1);
        w.hist_weight[3] = cell_x * cell_y;
        four.push_back(w);
      } else if (both_x) {
        if (inside(y0, cells.height)) {
          y1 = y0;
          cell_y = 1.F - cell_y;
        }
        w.hist_offset[0] = hist(x0, y1);
        w.hist_weight[0] = (1.F - cell_x) * cell_y;
        w.hist_offset[1] = hist(x1, y1);
        w.hist_weight[1] = cell_x * cell_y;
        two.push_back(w);
      } else {
        if (inside(x0, cells.width)) {
          x1 = x0;
          cell_x = 1.F - cell_x;
        }
        if (both_y) {
          w.hist_offset[0] = hist(x1, y0);
          w.hist_weight[0] = cell_x * (1.F - cell_y);
          w.hist_offset[1] = hist(x1, y1);
          w.hist_weight[1] = cell_x * cell_y;
          two.push_back(w);
        } else {
          if (inside(y0, cells.height)) {
            y1 = y0;
            cell_y = 1.F - cell_y;
          }
          w.hist_offset[0] = hist(x1, y1);
          w.hist_weight[0] = cell_x * cell_y;
          one.push_back(w);
        }
      }
    }
  }
  // The separable form: along x, block column j adds to cell column cx with
  // exp(-dj * scale) times its bilinear weight; the same along y.
  const cv::Size cpb = p.cellsPerBlock();
  separable_ = numerics == HogNumerics::kFast && cpb == cv::Size(2, 2) && p.block_stride == p.cell;
  if (separable_) {
    separableHogWeights(p, column_weights_, row_weights_);
  }
  one_cell_ = static_cast<int>(one.size());
  two_cell_ = static_cast<int>(two.size());
  pixels_ = std::move(one);
  pixels_.insert(pixels_.end(), two.begin(), two.end());
  pixels_.insert(pixels_.end(), four.begin(), four.end());
}

HogDetector::~HogDetector() = default;
HogDetector::HogDetector(HogDetector&&) noexcept = default;
HogDetector& HogDetector::operator=(HogDetector&&) noexcept = default;

void HogDetector::beginGradients(Level& level, const cv::Mat& image, cv::Size padding, cv::Size size) const {
  // cv::HOGDescriptor::computeGradient over the padded image, row by row on
  // float planes (each source row converted once, for the three output rows
  // that read it), so that the loops vectorise; every pixel's arithmetic is
  // OpenCV's.
  const HogParameters& p = model_.parameters;
  // A level of another size is resampled row by row as it is read.
  if (size.width <= 0 || size.height <= 0) size = image.size();
  level.resizing = size != image.size();
  if (level.resizing) {
    level.resizer.prepare(image.size(), size, image.channels());
    level.resized_row.resize(static_cast<std::size_t>(size.width) * static_cast<std::size_t>(image.channels()));
  }
  level.padding = padding;
  level.padded = {size.width + 2 * padding.width, size.height + 2 * padding.height};
  const int width = level.padded.width, height = level.padded.height;
  const auto w = static_cast<std::size_t>(width);
  level.dx.resize(w);
  level.dy.resize(w);
  level.magnitude.resize(w);
  level.angle.resize(w);
  for (int i = 0; i < 256; ++i) {
    level.lut[static_cast<std::size_t>(i)] =
        p.gamma_correction ? std::sqrt(static_cast<float>(i)) : static_cast<float>(i);
  }
  // Reflected borders (BORDER_REFLECT_101), relative to the parent image
  // when `image` is a region of one, as OpenCV reads it.
  cv::Size whole = size;
  cv::Point offset;
  if (!level.resizing) image.locateROI(whole, offset);
  level.xmap.resize(w + 2);
  level.ymap.resize(static_cast<std::size_t>(height) + 2);
  int* xmap = level.xmap.data() + 1;
  int* ymap = level.ymap.data() + 1;
  for (int x = -1; x < width + 1; ++x) {
    xmap[x] = cv::borderInterpolate(x - padding.width + offset.x, whole.width, cv::BORDER_REFLECT_101) - offset.x;
  }
  for (int y = -1; y < height + 1; ++y) {
    ymap[y] = cv::borderInterpolate(y - padding.height + offset.y, whole.height, cv::BORDER_REFLECT_101) - offset.y;
  }
  // The columns that read the source pixel straight across (no reflection):
  // converted many at a time.
  level.direct_begin = -1;
  while (level.direct_begin < width + 1 && xmap[level.direct_begin] != level.direct_begin - padding.width) {
    ++level.direct_begin;
  }
  level.direct_end = level.direct_begin;
  while (level.direct_end < width + 1 && xmap[level.direct_end] == level.direct_end - padding.width) ++level.direct_end;
  const int channels = image.channels();
  // Three converted source rows (previous, this, next), each `channels`
  // planes of width + 2 values (x from -1 to width).
  level.rows.resize(3 * static_cast<std::size_t>(channels) * (w + 2));
  level.row_of_slot = {-1, -1, -1};
}

const float* HogDetector::convertedRow(Level& level, const cv::Mat& image, int source_row) const {
  const int channels = image.channels();
  const int width = level.padded.width;
  const std::size_t plane = static_cast<std::size_t>(width) + 2;
  for (int k = 0; k < 3; ++k) {
    if (level.row_of_slot[static_cast<std::size_t>(k)] == source_row) {
      return level.rows.data() + static_cast<std::size_t>(k * channels) * plane;
    }
  }
  // Evict a slot no longer needed (not one of the three rows in use).
  int slot = 0;
  for (int k = 0; k < 3; ++k) {
    const int r = level.row_of_slot[static_cast<std::size_t>(k)];
    if (r < 0 || (r != level.current_rows[0] && r != level.current_rows[1] && r != level.current_rows[2])) {
      slot = k;
      break;
    }
  }
  level.row_of_slot[static_cast<std::size_t>(slot)] = source_row;
  float* out = level.rows.data() + static_cast<std::size_t>(slot * channels) * plane;
  const std::uint8_t* src = image.data + image.step * static_cast<std::size_t>(source_row);
  if (level.resizing) {
    const auto since = stage_timing_ ? StageClock::now() : StageClock::time_point{};
    level.resizer.row(image, source_row, level.resized_row.data());
    if (stage_timing_) level.resize_in_gradients_s += std::chrono::duration<double>(StageClock::now() - since).count();
    src = level.resized_row.data();
  }
  const int* xmap = level.xmap.data() + 1;
  const float* lut = level.lut.data();
  const auto scalar = [&](int from, int to) {
    for (int c = 0; c < channels; ++c) {
      float* dst = out + static_cast<std::size_t>(c) * plane;
      for (int x = from; x < to; ++x) dst[x + 1] = lut[src[xmap[x] * channels + c]];
    }
  };
  scalar(-1, level.direct_begin);
  int x = level.direct_begin;
  if (channels == 3) {
    // Without gamma, 16 pixels at a time: de-interleave, widen to 32 bits,
    // convert.
    const bool gamma = model_.parameters.gamma_correction;
    const std::uint8_t* base = src - static_cast<std::ptrdiff_t>(level.padding.width) * 3;
    float* planes[3] = {out, out + plane, out + 2 * plane};
    if (gamma) {
      // Vector square roots (8 at a time with AVX2) cost less than three
      // table loads a pixel: 15% of the frame here (PETS, Daimler, 1 thread).
      squareRootPlanes(base + static_cast<std::ptrdiff_t>(x) * 3, planes[0] + 1 + x, planes[1] + 1 + x,
                       planes[2] + 1 + x, level.direct_end - x);
      x = level.direct_end;
    }
    for (; x + 16 <= level.direct_end; x += 16) {
      cv::v_uint8x16 c8[3];
      cv::v_load_deinterleave(base + static_cast<std::ptrdiff_t>(x) * 3, c8[0], c8[1], c8[2]);
      for (int c = 0; c < 3; ++c) {
        cv::v_uint16x8 lo16, hi16;
        cv::v_expand(c8[c], lo16, hi16);
        cv::v_uint32x4 q[4];
        cv::v_expand(lo16, q[0], q[1]);
        cv::v_expand(hi16, q[2], q[3]);
        for (int k = 0; k < 4; ++k) {
          cv::v_store(planes[c] + x + 1 + 4 * k, cv::v_cvt_f32(cv::v_reinterpret_as_s32(q[k])));
        }
      }
    }
  } else if (model_.parameters.gamma_correction && x < level.direct_end) {
    squareRootPlane(src + (x - level.padding.width), out + 1 + x, level.direct_end - x);
    x = level.direct_end;
  } else {
    for (; x < level.direct_end; ++x) out[x + 1] = lut[src[x - level.padding.width]];
  }
  scalar(x, width + 1);
  return out;
}

void HogDetector::differenceRow(Level& level, const cv::Mat& image, int y) const {
  const int width = level.padded.width;
  const int* ymap = level.ymap.data() + 1;
  const int channels = image.channels();
  const std::size_t plane = static_cast<std::size_t>(width) + 2;
  // OpenCV's colour path picks, per pixel, the channel with the largest
  // squared gradient; its 4-wide vector loop and its scalar tail break ties
  // differently, and so do we.
  const int vector_end = width - width % 4;
  float* gx = level.dx.data();
  float* gy = level.dy.data();
  level.current_rows = {ymap[y - 1], ymap[y], ymap[y + 1]};
  const float* prev = convertedRow(level, image, ymap[y - 1]);
  const float* row = convertedRow(level, image, ymap[y]);
  const float* next = convertedRow(level, image, ymap[y + 1]);
  if (channels == 1) {
    for (int x = 0; x < width; ++x) {
      gx[x] = row[x + 2] - row[x];
      gy[x] = next[x + 1] - prev[x + 1];
    }
  } else {
    const float* r0 = row;
    const float* r1 = row + plane;
    const float* r2 = row + 2 * plane;
    const float* p0 = prev;
    const float* p1 = prev + plane;
    const float* p2 = prev + 2 * plane;
    const float* n0 = next;
    const float* n1 = next + plane;
    const float* n2 = next + 2 * plane;
    // OpenCV's vector rule on the pixels its 4-wide loop covers (the rule
    // is per lane, so any vector width gives the same values).
    strongestChannel(r0, r1, r2, p0, p1, p2, n0, n1, n2, gx, gy, vector_end);
    int x = vector_end;
    // The scalar tail: OpenCV's other tie rule.
    for (; x < width; ++x) {
      const float dx0 = r0[x + 2] - r0[x], dy0 = n0[x + 1] - p0[x + 1];
      const float dx1 = r1[x + 2] - r1[x], dy1 = n1[x + 1] - p1[x + 1];
      const float dx2 = r2[x + 2] - r2[x], dy2 = n2[x + 1] - p2[x + 1];
      const float m0 = dx0 * dx0 + dy0 * dy0, m1 = dx1 * dx1 + dy1 * dy1, m2 = dx2 * dx2 + dy2 * dy2;
      float bx = dx2, by = dy2, m = m2;
      if (m < m1) {
        bx = dx1;
        by = dy1;
        m = m1;
      }
      if (m < m0) {
        bx = dx0;
        by = dy0;
      }
      gx[x] = bx;
      gy[x] = by;
    }
  }
}

void HogDetector::gradientRow(Level& level, const cv::Mat& image, int y, float* grad, std::uint8_t* bins) const {
  const HogParameters& p = model_.parameters;
  const int width = level.padded.width;
  const float angle_scale = p.signed_gradient ? static_cast<float>(p.bins / (2.0 * std::numbers::pi))
                                              : static_cast<float>(p.bins / std::numbers::pi);
  differenceRow(level, image, y);
  // What cv::cartToPolar runs on a row (in its blocks of 1024 values),
  // without its per-call set-up.
  constexpr int kCartToPolarBlock = 1024;
  for (int from = 0; from < width; from += kCartToPolarBlock) {
    const int n = std::min(kCartToPolarBlock, width - from);
    const float* gx = level.dx.data() + from;
    const float* gy = level.dy.data() + from;
    cv::hal::magnitude32f(gx, gy, level.magnitude.data() + from, n);
    cv::hal::fastAtan32f(gy, gx, level.angle.data() + from, n, false);
  }
  const float* m = level.magnitude.data();
  const float* an = level.angle.data();
  const int nbins = p.bins;
  int x = 0;
  const cv::v_float32x4 scale4 = cv::v_setall_f32(angle_scale), half = cv::v_setall_f32(0.5F);
  for (; x + 4 <= width; x += 4) {
    storeVotes(cv::v_load(an + x) * scale4 - half, cv::v_load(m + x), nbins, grad + 2 * x, bins + 2 * x);
  }
  for (; x < width; ++x) {
    float a = an[x] * angle_scale - 0.5F;
    const int bin0 = static_cast<int>(std::floor(a));
    a -= static_cast<float>(bin0);
    grad[2 * x] = m[x] * (1.F - a);
    grad[2 * x + 1] = m[x] * a;
    int bin = bin0;
    bin += bin < 0 ? nbins : 0;
    bin -= bin >= nbins ? nbins : 0;
    const int up = bin + 1 < nbins ? bin + 1 : 0;
    bins[2 * x] = static_cast<std::uint8_t>(bin);
    bins[2 * x + 1] = static_cast<std::uint8_t>(up);
  }
}

void HogDetector::gradientRowFast(Level& level, const cv::Mat& image, int y, float* grad, std::uint8_t* bins) const {
  const HogParameters& p = model_.parameters;
  const float bins_per_radian = p.signed_gradient ? static_cast<float>(p.bins / (2.0 * std::numbers::pi))
                                                  : static_cast<float>(p.bins / std::numbers::pi);
  differenceRow(level, image, y);
  votesFromDifferences(level.dx.data(), level.dy.data(), level.padded.width, bins_per_radian, p.bins, grad, bins);
}

void HogDetector::prepareLevel(Level& level, const cv::Mat& image, cv::Size padding, int grid_step) const {
  const HogParameters& p = model_.parameters;
  beginGradients(level, image, padding, image.size());
  const int width = level.padded.width, height = level.padded.height;
  const auto w = static_cast<std::size_t>(width);
  const auto pixels = w * static_cast<std::size_t>(height);
  level.grad.resize(2 * pixels);
  level.bins.resize(2 * pixels);
  for (int y = 0; y < height; ++y) {
    gradientRow(level, image, y, level.grad.data() + static_cast<std::size_t>(y) * w * 2,
                level.bins.data() + static_cast<std::size_t>(y) * w * 2);
  }
  level.step = grid_step;
  level.grid = {width >= p.block.width ? (width - p.block.width) / grid_step + 1 : 0,
                height >= p.block.height ? (height - p.block.height) / grid_step + 1 : 0};
  level.blocks.resize(static_cast<std::size_t>(level.grid.area()) * static_cast<std::size_t>(p.blockHistogramSize()));
}

void HogDetector::computeBlocks(Level& level) const {
  // cv::HOGCache::getBlock and normalizeBlockHistogram, for every block of
  // the grid once.
  const HogParameters& p = model_.parameters;
  if (separable_ && level.step == p.cell.width && level.step == p.cell.height) {
    computeBlocksSeparable(level);
    normalizeBlocks(level);
    return;
  }
  const int size = p.blockHistogramSize();
  const auto width = static_cast<std::size_t>(level.padded.width);
  for (int gy = 0; gy < level.grid.height; ++gy) {
    for (int gx = 0; gx < level.grid.width; ++gx) {
      float* hist = level.blocks.data() + (static_cast<std::size_t>(gy) * static_cast<std::size_t>(level.grid.width) +
                                           static_cast<std::size_t>(gx)) *
                                              static_cast<std::size_t>(size);
      std::fill(hist, hist + size, 0.0F);
      const std::size_t origin =
          static_cast<std::size_t>(gy * level.step) * width + static_cast<std::size_t>(gx * level.step);
      const int groups[3] = {one_cell_, two_cell_, static_cast<int>(pixels_.size()) - one_cell_ - two_cell_};
      std::size_t k = 0;
      for (int g = 0; g < 3; ++g) {
        const int reach = g == 0 ? 1 : g == 1 ? 2 : 4;
        for (int n = 0; n < groups[g]; ++n, ++k) {
          const PixelWeight& w = pixels_[k];
          const std::size_t at = origin + static_cast<std::size_t>(w.y) * width + static_cast<std::size_t>(w.x);
          const float a0 = level.grad[2 * at], a1 = level.grad[2 * at + 1];
          const int h0 = level.bins[2 * at], h1 = level.bins[2 * at + 1];
          for (int c = 0; c < reach; ++c) {
            float* cell = hist + w.hist_offset[c];
            const float weight = w.gauss * w.hist_weight[c];
            const float t0 = cell[h0] + a0 * weight;
            const float t1 = cell[h1] + a1 * weight;
            cell[h0] = t0;
            cell[h1] = t1;
          }
        }
      }
    }
  }
  normalizeBlocks(level);
}

void HogDetector::computeBlocksSeparable(Level& level) const {
  // hist[cx][cy][bin] = sum over the block's rows i of V_cy(i) times the
  // row's sum over columns j of U_cx(j) times the pixel's vote. The row
  // sums (one per row and block column) are shared by the blocks above and
  // below; each pixel is in two block columns, as the left or the right
  // half.
  const HogParameters& p = model_.parameters;
  const int nb = p.bins;
  const int cell_w = p.cell.width, cell_h = p.cell.height;
  const int columns = level.grid.width, rows = level.grid.height;
  const int width = level.padded.width, height = level.padded.height;
  // Per block column, two cell columns of nb + 1 bins: a pixel's two votes
  // go to bins h0 and h0 + 1 as one pair (bin nb is bin 0, folded in after).
  const int padded_bins = nb + 1;
  const auto column_size = static_cast<std::size_t>(2 * padded_bins);
  const auto row_size = static_cast<std::size_t>(columns) * column_size;
  level.row_sums.assign(static_cast<std::size_t>(height) * row_size, 0.0F);
  const float* u = column_weights_.data();
  const int x_end = std::min(width, (columns - 1) * cell_w + p.block.width);
  for (int y = 0; y < height && columns > 0; ++y) {
    float* sums = level.row_sums.data() + static_cast<std::size_t>(y) * row_size;
    const float* grad = level.grad.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(width) * 2;
    const std::uint8_t* bins = level.bins.data() + static_cast<std::size_t>(y) * static_cast<std::size_t>(width) * 2;
    for (int x = 0; x < x_end; ++x) {
      const cv::v_float32x4 a = cv::v_load_low(grad + 2 * x);  // a0, a1, 0, 0
      const int h0 = bins[2 * x];
      const int segment = x / cell_w, offset = x - segment * cell_w;
      const auto vote = [&](int column, int j) {
        float* r = sums + static_cast<std::size_t>(column) * column_size + h0;
        const float w0 = u[2 * j], w1 = u[2 * j + 1];
        if (w0 != 0.0F) cv::v_store_low(r, cv::v_load_low(r) + a * cv::v_setall_f32(w0));
        if (w1 != 0.0F) {
          float* r1 = r + padded_bins;
          cv::v_store_low(r1, cv::v_load_low(r1) + a * cv::v_setall_f32(w1));
        }
      };
      if (segment < columns) vote(segment, offset);                                   // left half
      if (segment >= 1 && segment - 1 < columns) vote(segment - 1, offset + cell_w);  // right half
    }
    for (int c = 0; c < 2 * columns; ++c) {
      float* r = sums + static_cast<std::size_t>(c) * static_cast<std::size_t>(padded_bins);
      r[0] += r[nb];
    }
  }
  const int size = p.blockHistogramSize();
  const float* v = row_weights_.data();
  for (int gy = 0; gy < rows; ++gy) {
    for (int gx = 0; gx < columns; ++gx) {
      float* hist = level.blocks.data() +
                    (static_cast<std::size_t>(gy) * static_cast<std::size_t>(columns) + static_cast<std::size_t>(gx)) *
                        static_cast<std::size_t>(size);
      std::fill(hist, hist + size, 0.0F);
      for (int i = 0; i < p.block.height; ++i) {
        const float v0 = v[2 * i], v1 = v[2 * i + 1];
        const float* r = level.row_sums.data() + static_cast<std::size_t>(gy * cell_h + i) * row_size +
                         static_cast<std::size_t>(gx) * column_size;
        for (int cx = 0; cx < 2; ++cx) {
          float* top = hist + (cx * 2) * nb;
          float* bottom = hist + (cx * 2 + 1) * nb;
          const float* src = r + cx * padded_bins;
          for (int b = 0; b < nb; ++b) {
            top[b] += v0 * src[b];
            bottom[b] += v1 * src[b];
          }
        }
      }
    }
  }
}

namespace {

// The window scores are a correlation of the block grid with the model:
// laid out as [grid row][histogram value][grid column], kWindowChunk
// neighbouring windows take one multiply-add per value from contiguous
// memory.
constexpr int kWindowChunk = 32;

/// Adds to the scores of kWindowChunk windows, `stride` grid columns apart,
/// the dot products of their blocks (`columns` x `rows` blocks of `size`
/// values, from `grid` on) with the model's weights (a column of blocks
/// after another, `column_weights` values each). For each value of one
/// block row the window columns read overlapping stretches of one grid row,
/// from L1; each block row's sums go to double, which keeps the rounding of
/// a 3780-term sum near OpenCV's.
/// L2-Hys of every block of a transposed block row, many blocks at once
/// (one per vector lane), each with OpenCV's summation order: four partial
/// sums over the values k = m mod 4, paired. `size` is a multiple of 4.
USARD_HOG_CLONES void normalizeTransposed(float* grid, std::size_t pitch, int columns, int size,
                                          float threshold) noexcept {
  constexpr int kBlocks = 64;
  for (int first_block = 0; first_block < columns; first_block += kBlocks) {
    const int n = std::min(kBlocks, columns - first_block);
    float sums[4][kBlocks];
    float scale[kBlocks];
    const auto value = [&](int k) { return grid + static_cast<std::size_t>(k) * pitch + first_block; };
    const auto sumSquares = [&](bool clip) {
      for (auto& lane : sums) std::fill(lane, lane + n, 0.0F);
      for (int k = 0; k < size; ++k) {
        float* v = value(k);
        float* lane = sums[k & 3];
        for (int l = 0; l < n; ++l) {
          if (clip) v[l] = std::min(v[l] * scale[l], threshold);
          lane[l] += v[l] * v[l];
        }
      }
    };
    sumSquares(false);
    for (int l = 0; l < n; ++l) {
      scale[l] =
          1.F / (std::sqrt((sums[0][l] + sums[1][l]) + (sums[2][l] + sums[3][l])) + static_cast<float>(size) * 0.1F);
    }
    sumSquares(true);
    for (int l = 0; l < n; ++l) {
      scale[l] = 1.F / (std::sqrt((sums[0][l] + sums[1][l]) + (sums[2][l] + sums[3][l])) + 1e-3F);
    }
    for (int k = 0; k < size; ++k) {
      float* v = value(k);
      for (int l = 0; l < n; ++l) v[l] *= scale[l];
    }
  }
}

/// A row's votes (from its pixels left and right of each block column's
/// middle) into a block row's top and bottom cells, with the row's weight
/// in each.
USARD_HOG_CLONES void addWeightedRow(float* top, float* bottom, const float* left, const float* right, float top_weight,
                                     float bottom_weight, std::size_t n) noexcept {
  for (std::size_t i = 0; i < n; ++i) {
    const float votes = left[i] + right[i];
    top[i] += top_weight * votes;
    bottom[i] += bottom_weight * votes;
  }
}

/// One row's votes into the cell sums of its block columns: pixel x adds its
/// two bin votes, each for both cells, to its block column as a left-half
/// pixel (into `left`) and to the previous block column as a right-half
/// pixel (into `right`). The pixels go by their offset in the cell, then
/// across the row: consecutive votes then land in different columns, so
/// that no add waits for the store before it, and each column still sums
/// its pixels left to right.
USARD_HOG_CLONES void voteRow(const float* grad, const std::uint8_t* bins, int x_end, int cell_w, float* left_sums,
                              float* right_sums, std::size_t column_size, const cv::v_float32x4* left_weights,
                              const cv::v_float32x4* right_weights) noexcept {
  const int whole = x_end / cell_w, rest = x_end - whole * cell_w;
  for (int offset = 0; offset < cell_w; ++offset) {
    const cv::v_float32x4 lw = left_weights[offset], rw = right_weights[offset];
    const int segments = whole + (offset < rest ? 1 : 0);
    std::size_t column = 0;
    for (int segment = 0, x = offset; segment < segments; ++segment, x += cell_w, column += column_size) {
      // (a0, a0, a1, a1): the two votes, each for both cells.
      cv::v_float32x4 a = cv::v_load_low(grad + 2 * x), a_hi;
      cv::v_zip(a, a, a, a_hi);
      const std::size_t bin = 2 * static_cast<std::size_t>(bins[2 * x]);
      float* left = left_sums + column + bin;  // this column's left half
      // The previous column's right half; in column 0 that is the spare column
      // in front (right_sums - column_size is in the buffer, column - column_size
      // would wrap).
      float* right = right_sums - column_size + column + bin;
      cv::v_store(left, cv::v_load(left) + a * lw);
      cv::v_store(right, cv::v_load(right) + a * rw);
    }
  }
}

template <int kStride, int kColumns>
[[gnu::always_inline]] inline void correlateWindows(const float* grid, std::size_t pitch, int runtime_columns, int rows,
                                                    int size, const float* weights, std::size_t column_weights,
                                                    int stride, double* scores) noexcept {
  const int step = kStride > 0 ? kStride : stride;
  // A known width unrolls the block columns: no loop overhead for 5 or 7.
  const int columns = kColumns > 0 ? kColumns : runtime_columns;
  for (int i = 0; i < rows; ++i) {
    // Even and odd block columns add into separate sums: two chains of adds.
    float even[kWindowChunk] = {}, odd[kWindowChunk] = {};
    for (int k = 0; k < size; ++k) {
      const float* b =
          grid + (static_cast<std::size_t>(i) * static_cast<std::size_t>(size) + static_cast<std::size_t>(k)) * pitch;
      const float* w =
          weights + static_cast<std::size_t>(i) * static_cast<std::size_t>(size) + static_cast<std::size_t>(k);
      int j = 0;
#pragma GCC unroll 4
      for (; j + 2 <= columns; j += 2) {
        const float w0 = w[static_cast<std::size_t>(j) * column_weights];
        const float w1 = w[static_cast<std::size_t>(j + 1) * column_weights];
        for (int l = 0; l < kWindowChunk; ++l) {
          even[l] += b[j + l * step] * w0;
          odd[l] += b[j + 1 + l * step] * w1;
        }
      }
      if (j < columns) {
        const float w0 = w[static_cast<std::size_t>(j) * column_weights];
        for (int l = 0; l < kWindowChunk; ++l) even[l] += b[j + l * step] * w0;
      }
    }
    for (int l = 0; l < kWindowChunk; ++l) scores[l] += static_cast<double>(even[l] + odd[l]);
  }
}

USARD_HOG_CLONES void correlateAdjacentWindows(const float* grid, std::size_t pitch, int columns, int rows, int size,
                                               const float* weights, std::size_t column_weights,
                                               double* scores) noexcept {
  // The built-in detectors' windows are 7 (64x128) and 5 (48x96) blocks wide.
  if (columns == 7) {
    correlateWindows<1, 7>(grid, pitch, columns, rows, size, weights, column_weights, 1, scores);
  } else if (columns == 5) {
    correlateWindows<1, 5>(grid, pitch, columns, rows, size, weights, column_weights, 1, scores);
  } else {
    correlateWindows<1, 0>(grid, pitch, columns, rows, size, weights, column_weights, 1, scores);
  }
}

void correlateStridedWindows(const float* grid, std::size_t pitch, int columns, int rows, int size,
                             const float* weights, std::size_t column_weights, int stride, double* scores) noexcept {
  correlateWindows<0, 0>(grid, pitch, columns, rows, size, weights, column_weights, stride, scores);
}

}  // namespace

void HogDetector::scanLevelFast(Level& level, const cv::Mat& image, cv::Size level_size, cv::Size padding, double scale,
                                const HogDetectOptions& options, cv::Size stride, std::vector<HogWindow>& out) const {
  const HogParameters& p = model_.parameters;
  level.resize_in_gradients_s = 0;
  beginGradients(level, image, padding, level_size);
  const int width = level.padded.width, height = level.padded.height;
  if (width < p.window.width || height < p.window.height) return;
  const int nb = p.bins, cell_w = p.cell.width, cell_h = p.cell.height;
  const int size = p.blockHistogramSize();
  const int columns = (width - p.block.width) / cell_w + 1;
  const int grid_rows = (height - p.block.height) / cell_h + 1;
  level.step = cell_w;
  level.grid = {columns, grid_rows};
  const cv::Size blocks = p.blocksPerWindow();
  const int sx = stride.width / cell_w, sy = stride.height / cell_h;
  const int nx = (width - p.window.width) / stride.width + 1;
  const int ny = (height - p.window.height) / stride.height + 1;
  const int chunks = (nx + kWindowChunk - 1) / kWindowChunk;
  // Room for the last chunk's spare windows to read zeros.
  const auto pitch =
      static_cast<std::size_t>((std::max(columns, (chunks * kWindowChunk - 1) * sx + blocks.width) + 15) / 16 * 16);
  level.transposed_pitch = pitch;
  level.transposed.resize(static_cast<std::size_t>(grid_rows) * static_cast<std::size_t>(size) * pitch);

  // Per block column, nb + 1 bins of its two cell columns side by side
  // ([bin][cell]): a pixel's votes for bins h0 and h0 + 1 in both cells are
  // four neighbouring values, one vector (bin nb is bin 0, folded in after).
  // One spare block column on either side takes the votes of the image's
  // outer half-blocks, so every pixel votes twice without a test.
  const int padded_bins = nb + 1;
  const auto column_size = static_cast<std::size_t>(2 * padded_bins);
  const std::size_t open_size = static_cast<std::size_t>(columns) * column_size;
  const std::size_t sums_size = open_size + 2 * column_size + 4;
  level.column_sums.resize(2 * sums_size);
  level.row_grad.resize(2 * static_cast<std::size_t>(width));
  level.row_bins.resize(2 * static_cast<std::size_t>(width));
  // Two block rows are open at a time (a row of pixels is the lower half of
  // one and the upper half of the next), each with its top and bottom cells.
  level.block_rows.assign(4 * open_size, 0.0F);
  const float* u = column_weights_.data();
  const float* v = row_weights_.data();
  // Per offset in a cell, the weights of a left-half and a right-half pixel
  // for the two cells, as (cell 0, cell 1, cell 0, cell 1).
  std::array<cv::v_float32x4, 16> left_weights, right_weights;
  for (int o = 0; o < cell_w && o < 16; ++o) {
    const float* l = u + 2 * o;
    const float* r = u + 2 * (o + cell_w);
    left_weights[static_cast<std::size_t>(o)] = cv::v_float32x4(l[0], l[1], l[0], l[1]);
    right_weights[static_cast<std::size_t>(o)] = cv::v_float32x4(r[0], r[1], r[0], r[1]);
  }
  const auto threshold = static_cast<float>(p.l2hys_threshold);
  const int x_end = std::min(width, (columns - 1) * cell_w + p.block.width);
  const int y_end = std::min(height, (grid_rows - 1) * cell_h + p.block.height);
  const bool timing = stage_timing_;
  HogStageTimes& times = level.times;
  auto since = timing ? StageClock::now() : StageClock::time_point{};
  times.pixels += static_cast<std::uint64_t>(width) * static_cast<std::uint64_t>(height);
  times.blocks += static_cast<std::uint64_t>(columns) * static_cast<std::uint64_t>(grid_rows);
  times.windows += static_cast<std::uint64_t>(nx) * static_cast<std::uint64_t>(ny);
  for (int y = 0; y < y_end; ++y) {
    gradientRowFast(level, image, y, level.row_grad.data(), level.row_bins.data());
    lap(timing, since, times.gradients_s);
    std::fill(level.column_sums.begin(), level.column_sums.end(), 0.0F);
    float* sums = level.column_sums.data() + column_size;
    float* right_sums = sums + sums_size;
    voteRow(level.row_grad.data(), level.row_bins.data(), x_end, cell_w, sums, right_sums, column_size,
            left_weights.data(), right_weights.data());
    for (float* copy : {sums, right_sums}) {
      for (int c = 0; c < columns; ++c) {
        float* r = copy + static_cast<std::size_t>(c) * column_size;
        r[0] += r[2 * nb];
        r[1] += r[2 * nb + 1];
      }
    }
    // This row is row i of block row y / cell_h and row i + cell_h of the
    // one above; each adds it to its top and bottom cells, in row order.
    const int below = y / cell_h, i = y - below * cell_h;
    for (const int gy : {below, below - 1}) {
      if (gy < 0 || gy >= grid_rows) continue;
      const int row_in_block = gy == below ? i : i + cell_h;
      float* top = level.block_rows.data() + static_cast<std::size_t>(gy % 2) * 2 * open_size;
      float* bottom = top + open_size;
      const float v0 = v[2 * row_in_block], v1 = v[2 * row_in_block + 1];
      addWeightedRow(top, bottom, sums, right_sums, v0, v1, open_size);
      if (row_in_block != p.block.height - 1) continue;
      lap(timing, since, times.histograms_s);
      // Block row gy is complete: normalise each block, store it transposed.
      float* grid = level.transposed.data() + static_cast<std::size_t>(gy) * static_cast<std::size_t>(size) * pitch;
      for (int cx = 0; cx < 2; ++cx) {
        for (int cy = 0; cy < 2; ++cy) {
          const float* cells = (cy == 0 ? top : bottom) + cx;
          for (int b = 0; b < nb; ++b) {
            float* value = grid + static_cast<std::size_t>((cx * 2 + cy) * nb + b) * pitch;
            const float* from = cells + 2 * b;
            for (int gx = 0; gx < columns; ++gx) value[gx] = from[static_cast<std::size_t>(gx) * column_size];
          }
        }
      }
      normalizeTransposed(grid, pitch, columns, size, threshold);
      for (int k = 0; k < size; ++k) {
        std::fill(grid + static_cast<std::size_t>(k) * pitch + static_cast<std::size_t>(columns),
                  grid + static_cast<std::size_t>(k + 1) * pitch, 0.0F);
      }
      std::fill(top, top + 2 * open_size, 0.0F);  // reused for block row gy + 2
      lap(timing, since, times.normalization_s);
    }
    lap(timing, since, times.histograms_s);
  }

  // Scores, one row of windows at a time, kWindowChunk windows at once.
  const cv::Size box{roundToInt(p.window.width * scale), roundToInt(p.window.height * scale)};
  level.window_scores.resize(static_cast<std::size_t>(chunks) * kWindowChunk);
  const std::size_t column_weights = static_cast<std::size_t>(blocks.height) * static_cast<std::size_t>(size);
  for (int wy = 0; wy < ny; ++wy) {
    double* scores = level.window_scores.data();
    std::fill(level.window_scores.begin(), level.window_scores.end(), model_.bias);
    const float* first_row =
        level.transposed.data() + static_cast<std::size_t>(wy * sy) * static_cast<std::size_t>(size) * pitch;
    for (int chunk = 0; chunk < chunks; ++chunk) {
      const float* grid = first_row + static_cast<std::size_t>(chunk * kWindowChunk * sx);
      double* s = scores + static_cast<std::size_t>(chunk) * kWindowChunk;
      if (sx == 1) {
        correlateAdjacentWindows(grid, pitch, blocks.width, blocks.height, size, model_.weights.data(), column_weights,
                                 s);
      } else {
        correlateStridedWindows(grid, pitch, blocks.width, blocks.height, size, model_.weights.data(), column_weights,
                                sx, s);
      }
    }
    for (int wx = 0; wx < nx; ++wx) {
      const double score = scores[wx];
      if (score >= options.hit_threshold) {
        const int x = wx * stride.width - level.padding.width, yy = wy * stride.height - level.padding.height;
        out.push_back({{roundToInt(x * scale), roundToInt(yy * scale), box.width, box.height}, score, scale});
      }
    }
  }
  lap(timing, since, times.scoring_s);
  times.gradients_s -= level.resize_in_gradients_s;  // the rows resampled as they were read
  times.resize_s += level.resize_in_gradients_s;
}

HogStageTimes& HogStageTimes::operator+=(const HogStageTimes& o) noexcept {
  resize_s += o.resize_s;
  gradients_s += o.gradients_s;
  histograms_s += o.histograms_s;
  normalization_s += o.normalization_s;
  scoring_s += o.scoring_s;
  pixels += o.pixels;
  windows += o.windows;
  blocks += o.blocks;
  return *this;
}

HogStageTimes HogDetector::stageTimes() const noexcept {
  HogStageTimes sum;
  for (const Level& level : levels_) sum += level.times;
  return sum;
}

void HogDetector::resetStageTimes() noexcept {
  for (Level& level : levels_) level.times = {};
}

void HogDetector::normalizeBlocks(Level& level) const {
  const int size = model_.parameters.blockHistogramSize();
  const auto threshold = static_cast<float>(model_.parameters.l2hys_threshold);
  const std::size_t count = static_cast<std::size_t>(level.grid.area());
  for (std::size_t n = 0; n < count; ++n) {
    float* hist = level.blocks.data() + n * static_cast<std::size_t>(size);
    // L2-Hys with OpenCV's summation order: four partial sums, paired.
    const auto squares = [&](bool clip, float scale) {
      float lane[4] = {0, 0, 0, 0};
      int i = 0;
      for (; i + 4 <= size; i += 4) {
        for (int l = 0; l < 4; ++l) {
          if (clip) hist[i + l] = std::min(hist[i + l] * scale, threshold);
          lane[l] += hist[i + l] * hist[i + l];
        }
      }
      float sum = (lane[0] + lane[1]) + (lane[2] + lane[3]);
      for (; i < size; ++i) {
        if (clip) hist[i] = std::min(hist[i] * scale, threshold);
        sum += hist[i] * hist[i];
      }
      return sum;
    };
    const float first = 1.F / (std::sqrt(squares(false, 0.0F)) + static_cast<float>(size) * 0.1F);
    const float second = 1.F / (std::sqrt(squares(true, first)) + 1e-3F);
    for (int i = 0; i < size; ++i) hist[i] *= second;
  }
}

const float* HogDetector::blockAt(const Level& level, int grid_x, int grid_y) const noexcept {
  return level.blocks.data() + (static_cast<std::size_t>(grid_y) * static_cast<std::size_t>(level.grid.width) +
                                static_cast<std::size_t>(grid_x)) *
                                   static_cast<std::size_t>(model_.parameters.blockHistogramSize());
}

void HogDetector::scoreWindows(Level& level, double scale, const HogDetectOptions& options, cv::Size stride,
                               std::vector<HogWindow>& out) const {
  // cv::HOGDescriptor::detect: the bias plus one dot product per block, in
  // four float lanes, paired and added in double.
  const HogParameters& p = model_.parameters;
  const cv::Size blocks = p.blocksPerWindow();
  const int size = p.blockHistogramSize();
  if (level.padded.width < p.window.width || level.padded.height < p.window.height) return;
  const int nx = (level.padded.width - p.window.width) / stride.width + 1;
  const int ny = (level.padded.height - p.window.height) / stride.height + 1;
  const cv::Size box{roundToInt(p.window.width * scale), roundToInt(p.window.height * scale)};
  // Where each of the window's blocks (OpenCV's order: columns of blocks)
  // lies from its first one, in the block grid.
  const bool fast = separable_ && size % 4 == 0 && stride.width % level.step == 0 && stride.height % level.step == 0;
  level.block_offsets.clear();
  for (int j = 0; j < blocks.width; ++j) {
    for (int i = 0; i < blocks.height; ++i) {
      level.block_offsets.push_back((static_cast<std::size_t>(i * p.block_stride.height / level.step) *
                                         static_cast<std::size_t>(level.grid.width) +
                                     static_cast<std::size_t>(j * p.block_stride.width / level.step)) *
                                    static_cast<std::size_t>(size));
    }
  }
  for (int wy = 0; wy < ny; ++wy) {
    for (int wx = 0; wx < nx; ++wx) {
      const float* svm = model_.weights.data();
      if (fast) {
        // Fast numerics: the window's blocks by precomputed offsets, two
        // sets of lanes (independent chains), one reduction per window.
        const float* base = level.blocks.data() + (static_cast<std::size_t>(wy * stride.height / level.step) *
                                                       static_cast<std::size_t>(level.grid.width) +
                                                   static_cast<std::size_t>(wx * stride.width / level.step)) *
                                                      static_cast<std::size_t>(size);
        cv::v_float32x4 sum0 = cv::v_setzero_f32(), sum1 = cv::v_setzero_f32();
        for (const std::size_t offset : level.block_offsets) {
          const float* vec = base + offset;
          int k = 0;
          for (; k + 8 <= size; k += 8) {
            sum0 = sum0 + cv::v_load(vec + k) * cv::v_load(svm + k);
            sum1 = sum1 + cv::v_load(vec + k + 4) * cv::v_load(svm + k + 4);
          }
          for (; k < size; k += 4) sum0 = sum0 + cv::v_load(vec + k) * cv::v_load(svm + k);
          svm += size;
        }
        const double score = model_.bias + static_cast<double>(cv::v_reduce_sum(sum0 + sum1));
        if (score >= options.hit_threshold) {
          const int x = wx * stride.width - level.padding.width, y = wy * stride.height - level.padding.height;
          out.push_back({{roundToInt(x * scale), roundToInt(y * scale), box.width, box.height}, score, scale});
        }
        continue;
      }
      double s = model_.bias;
      for (int j = 0; j < blocks.width; ++j) {
        for (int i = 0; i < blocks.height; ++i, svm += size) {
          const float* vec = blockAt(level, (wx * stride.width + j * p.block_stride.width) / level.step,
                                     (wy * stride.height + i * p.block_stride.height) / level.step);
          cv::v_float32x4 sum = cv::v_setzero_f32();
          int k = 0;
          for (; k + 4 <= size; k += 4) sum = sum + cv::v_load(vec + k) * cv::v_load(svm + k);
          alignas(16) float lane[4];
          cv::v_store_aligned(lane, sum);
          const double t0 = lane[0] + lane[1];
          const double t1 = lane[2] + lane[3];
          s += t0 + t1;
          for (; k < size; ++k) s += vec[k] * svm[k];
        }
      }
      if (s >= options.hit_threshold) {
        const int x = wx * stride.width - level.padding.width, y = wy * stride.height - level.padding.height;
        out.push_back({{roundToInt(x * scale), roundToInt(y * scale), box.width, box.height}, s, scale});
      }
    }
  }
}

void HogDetector::detect(const cv::Mat& image, const HogDetectOptions& options, std::vector<HogWindow>& windows,
                         TaskRunner* runner) {
  windows.clear();
  const HogParameters& p = model_.parameters;
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return;
  const cv::Size stride{std::max(1, options.window_stride.width), std::max(1, options.window_stride.height)};
  // The pyramid of cv::HOGDescriptor::detectMultiScale.
  scales_ = hogPyramidScales(image.size(), p.window, options);
  // Plain variables, not a structured binding: the lambda below captures
  // them, which clang 14 does not allow for bindings.
  const BlockGrid grid = blockGrid(stride, p.block_stride, options.padding);
  const int step = grid.step;
  const cv::Size padding = grid.padding;

  SerialTaskRunner serial;
  TaskRunner& pool = runner != nullptr ? *runner : serial;
  const int workers = std::max(1, std::min(pool.concurrency(), static_cast<int>(scales_.size())));
  if (static_cast<int>(levels_.size()) < workers) levels_.resize(static_cast<std::size_t>(workers));
  level_windows_.resize(scales_.size());
  const bool streaming = separable_ && step == p.cell.width && step == p.cell.height && stride.width % step == 0 &&
                         stride.height % step == 0 && p.blockHistogramSize() <= 64;
  std::atomic<std::size_t> next_level{0};
  pool.run(workers, [&](int worker) {
    // Each worker takes the largest level left: sizes fall geometrically, so
    // the last ones even out the load. Results stay in level order.
    Level& level = levels_[static_cast<std::size_t>(worker)];
    for (std::size_t i = next_level.fetch_add(1, std::memory_order_relaxed); i < scales_.size();
         i = next_level.fetch_add(1, std::memory_order_relaxed)) {
      std::vector<HogWindow>& found = level_windows_[i];
      found.clear();
      const double s = scales_[i];
      if (!hogLevelInObjectRange(s, p.window, options)) continue;
      const cv::Size size{roundToInt(image.cols / s), roundToInt(image.rows / s)};
      // The first level is a plain header on the input: like OpenCV's, its
      // borders reflect inside the image even when it is a region of one.
      cv::Mat source(image.size(), image.type(), image.data, image.step);
      if (streaming) {
        // Resampled (cv::resize's linear exact) row by row as it is read.
        scanLevelFast(level, source, size, padding, s, options, stride, found);
        continue;
      }
      if (size != image.size()) {
        auto since = stage_timing_ ? StageClock::now() : StageClock::time_point{};
        cv::resize(image, level.resized, size, 0, 0, cv::INTER_LINEAR_EXACT);
        lap(stage_timing_, since, level.times.resize_s);
        source = level.resized;
      }
      prepareLevel(level, source, padding, step);
      computeBlocks(level);
      scoreWindows(level, s, options, stride, found);
    }
  });
  for (const auto& found : level_windows_) windows.insert(windows.end(), found.begin(), found.end());
}

void HogDetector::compute(const cv::Mat& image, cv::Size window_stride, cv::Size padding,
                          std::vector<float>& descriptors) {
  descriptors.clear();
  const HogParameters& p = model_.parameters;
  if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return;
  const cv::Size stride{std::max(1, window_stride.width), std::max(1, window_stride.height)};
  const BlockGrid grid = blockGrid(stride, p.block_stride, padding);
  const int step = grid.step;
  const cv::Size pad = grid.padding;
  if (levels_.empty()) levels_.resize(1);
  Level& level = levels_.front();
  prepareLevel(level, image, pad, step);
  computeBlocks(level);
  if (level.padded.width < p.window.width || level.padded.height < p.window.height) return;
  const int nx = (level.padded.width - p.window.width) / stride.width + 1;
  const int ny = (level.padded.height - p.window.height) / stride.height + 1;
  const cv::Size blocks = p.blocksPerWindow();
  const int size = p.blockHistogramSize();
  descriptors.reserve(static_cast<std::size_t>(nx) * static_cast<std::size_t>(ny) * p.descriptorSize());
  for (int wy = 0; wy < ny; ++wy) {
    for (int wx = 0; wx < nx; ++wx) {
      for (int j = 0; j < blocks.width; ++j) {
        for (int i = 0; i < blocks.height; ++i) {
          const float* vec = blockAt(level, (wx * stride.width + j * p.block_stride.width) / level.step,
                                     (wy * stride.height + i * p.block_stride.height) / level.step);
          descriptors.insert(descriptors.end(), vec, vec + size);
        }
      }
    }
  }
}

}  // namespace usard::detection
