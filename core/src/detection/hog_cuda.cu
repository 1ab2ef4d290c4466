// The CUDA HOG engine: the CPU engine's kFast pipeline, one kernel per
// stage and level, on one stream. Its numerics follow HogDetector's: the
// pyramid is cv::resize's INTER_LINEAR_EXACT in exact integers (the same
// bytes as the CPU), gradients with OpenCV's channel rule and polynomial
// arctangent, the separable block weights, L2-Hys in OpenCV's order; only
// the order of float sums differs (scores within about 1e-5 of the CPU).
// Built without FMA contraction (-fmad=false) to stay near the CPU's rounding.

#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "hog_cuda.hpp"
#include "usard/core/detection/resize.hpp"

namespace usard::detection::cuda {
namespace {

constexpr int kBins = 9;
constexpr int kBlockValues = 4 * kBins;
constexpr int kMaxHits = 1 << 20;

struct Hit {
  int level, wx, wy;
  float score;
};

__device__ int reflect101(int i, int n) {
  if (n == 1) return 0;
  while (i < 0 || i >= n) i = i < 0 ? -i : 2 * n - 2 - i;
  return i;
}

__global__ void resizeLevel(const std::uint8_t* src, int src_step, int channels, const int* x_first,
                            const int* x_second, const std::uint16_t* x_w0, const std::uint16_t* x_w1,
                            const int* y_first, const int* y_second, const std::uint16_t* y_w0,
                            const std::uint16_t* y_w1, std::uint8_t* dst, int dst_step, int width, int height) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x >= width || y >= height) return;
  const std::uint8_t* r0 = src + static_cast<std::size_t>(y_first[y]) * src_step;
  const std::uint8_t* r1 = src + static_cast<std::size_t>(y_second[y]) * src_step;
  const int a = x_first[x] * channels, b = x_second[x] * channels;
  for (int c = 0; c < channels; ++c) {
    // The exact integer bilinear sum, rounded once: cv::resize's bytes.
    const std::uint32_t left = y_w0[y] * r0[a + c] + y_w1[y] * r1[a + c];
    const std::uint32_t right = y_w0[y] * r0[b + c] + y_w1[y] * r1[b + c];
    const std::uint32_t sum = x_w0[x] * left + x_w1[x] * right;
    dst[static_cast<std::size_t>(y) * dst_step + x * channels + c] = static_cast<std::uint8_t>((sum + 32768U) >> 16);
  }
}

struct GradientParams {
  int width, height;  ///< the level
  int padded_width, padded_height;
  int pad_x, pad_y;
  int channels;
  bool gamma;
  float angle_scale;  ///< bins per radian
};

__device__ float level(const std::uint8_t* image, int step, int channels, int x, int y, int c, bool gamma) {
  const float v = static_cast<float>(image[static_cast<std::size_t>(y) * step + x * channels + c]);
  return gamma ? sqrtf(v) : v;
}

__global__ void gradients(const std::uint8_t* image, int step, GradientParams p, float2* votes, uchar2* bins) {
  const int x = blockIdx.x * blockDim.x + threadIdx.x, y = blockIdx.y * blockDim.y + threadIdx.y;
  if (x >= p.padded_width || y >= p.padded_height) return;
  const int xl = reflect101(x - 1 - p.pad_x, p.width), xr = reflect101(x + 1 - p.pad_x, p.width);
  const int xc = reflect101(x - p.pad_x, p.width);
  const int yu = reflect101(y - 1 - p.pad_y, p.height), yd = reflect101(y + 1 - p.pad_y, p.height);
  const int yc = reflect101(y - p.pad_y, p.height);
  float dx[3], dy[3], m[3];
  for (int c = 0; c < p.channels; ++c) {
    dx[c] = level(image, step, p.channels, xr, yc, c, p.gamma) - level(image, step, p.channels, xl, yc, c, p.gamma);
    dy[c] = level(image, step, p.channels, xc, yd, c, p.gamma) - level(image, step, p.channels, xc, yu, c, p.gamma);
    m[c] = dx[c] * dx[c] + dy[c] * dy[c];
  }
  float gx = dx[0], gy = dy[0];
  if (p.channels == 3) {
    const int vector_end = p.padded_width - p.padded_width % 4;
    if (x < vector_end) {  // OpenCV's vector rule
      const bool two = m[2] > m[1];
      const float bx = two ? dx[2] : dx[1], by = two ? dy[2] : dy[1];
      const bool not_first = fmaxf(m[2], m[1]) > m[0];
      gx = not_first ? bx : dx[0];
      gy = not_first ? by : dy[0];
    } else {  // and its scalar tail's
      float bx = dx[2], by = dy[2], mm = m[2];
      if (mm < m[1]) {
        bx = dx[1];
        by = dy[1];
        mm = m[1];
      }
      if (mm < m[0]) {
        bx = dx[0];
        by = dy[0];
      }
      gx = bx;
      gy = by;
    }
  }
  // cv::cartToPolar: OpenCV's polynomial arctangent in degrees, to radians.
  const float rad_to_deg = 57.29577951308232F;
  const float ax = fabsf(gx), ay = fabsf(gy);
  const float c = fminf(ax, ay) / (fmaxf(ax, ay) + 1.1920928955078125e-7F);
  const float cc = c * c;
  float a = (((-0.04432655554792128F * rad_to_deg * cc + 0.1555786518463281F * rad_to_deg) * cc +
              -0.3258083974640975F * rad_to_deg) *
                 cc +
             0.9997878412794807F * rad_to_deg) *
            c;
  if (!(ax >= ay)) a = 90.F - a;
  if (gx < 0) a = 180.F - a;
  if (gy < 0) a = 360.F - a;
  const float angle = a * 0.017453292519943295F;
  const float magnitude = sqrtf(gx * gx + gy * gy);
  float t = angle * p.angle_scale - 0.5F;
  const int floor_bin = static_cast<int>(floorf(t));
  t -= static_cast<float>(floor_bin);
  int bin = floor_bin < 0 ? floor_bin + kBins : floor_bin;
  bin = bin >= kBins ? bin - kBins : bin;
  const int up = bin + 1 < kBins ? bin + 1 : 0;
  const std::size_t at = static_cast<std::size_t>(y) * p.padded_width + x;
  votes[at] = make_float2(magnitude * (1.F - t), magnitude * t);
  bins[at] = make_uchar2(static_cast<unsigned char>(bin), static_cast<unsigned char>(up));
}

struct BlockParams {
  int padded_width;
  int columns, rows;
  float threshold;  ///< L2-Hys clipping
};

__device__ void normalizeL2Hys(float* hist, float threshold) {
  const auto squares = [&](bool clip, float scale) {
    float lane[4] = {0, 0, 0, 0};
    for (int i = 0; i < kBlockValues; i += 4) {
      for (int l = 0; l < 4; ++l) {
        if (clip) hist[i + l] = fminf(hist[i + l] * scale, threshold);
        lane[l] += hist[i + l] * hist[i + l];
      }
    }
    return (lane[0] + lane[1]) + (lane[2] + lane[3]);
  };
  const float first = 1.F / (sqrtf(squares(false, 0.F)) + kBlockValues * 0.1F);
  const float second = 1.F / (sqrtf(squares(true, first)) + 1e-3F);
  for (int i = 0; i < kBlockValues; ++i) hist[i] *= second;
}

__global__ void blocks(const float2* votes, const uchar2* bins, BlockParams p, const float* column_weights,
                       const float* row_weights, float* out) {
  const int gx = blockIdx.x * blockDim.x + threadIdx.x, gy = blockIdx.y * blockDim.y + threadIdx.y;
  if (gx >= p.columns || gy >= p.rows) return;
  float hist[kBlockValues];
  for (float& h : hist) h = 0.F;
  for (int i = 0; i < 16; ++i) {
    const float v0 = row_weights[2 * i], v1 = row_weights[2 * i + 1];
    // Along the row first, as the CPU's separable pass does.
    float row[2][kBins];
    for (int cx = 0; cx < 2; ++cx) {
      for (int b = 0; b < kBins; ++b) row[cx][b] = 0.F;
    }
    const std::size_t base = static_cast<std::size_t>(gy * 8 + i) * p.padded_width + gx * 8;
    for (int j = 0; j < 16; ++j) {
      const float2 a = votes[base + j];
      const uchar2 h = bins[base + j];
      for (int cx = 0; cx < 2; ++cx) {
        const float u = column_weights[2 * j + cx];
        row[cx][h.x] += a.x * u;
        row[cx][h.y] += a.y * u;
      }
    }
    for (int cx = 0; cx < 2; ++cx) {
      for (int b = 0; b < kBins; ++b) {
        hist[(cx * 2) * kBins + b] += v0 * row[cx][b];
        hist[(cx * 2 + 1) * kBins + b] += v1 * row[cx][b];
      }
    }
  }
  normalizeL2Hys(hist, p.threshold);
  float* dst = out + (static_cast<std::size_t>(gy) * p.columns + gx) * kBlockValues;
  for (int k = 0; k < kBlockValues; ++k) dst[k] = hist[k];
}

struct ScoreParams {
  int level;
  int columns;
  int nx, ny, sx, sy;
  int blocks_x, blocks_y;  ///< per window
  double bias, threshold;
};

__global__ void scores(const float* grid, const float* weights, ScoreParams p, Hit* hits, int* count) {
  const int wx = blockIdx.x * blockDim.x + threadIdx.x, wy = blockIdx.y * blockDim.y + threadIdx.y;
  if (wx >= p.nx || wy >= p.ny) return;
  double total = p.bias;
  const float* w = weights;
  for (int j = 0; j < p.blocks_x; ++j) {
    for (int i = 0; i < p.blocks_y; ++i, w += kBlockValues) {
      const float* b = grid + (static_cast<std::size_t>(wy * p.sy + i) * p.columns + wx * p.sx + j) * kBlockValues;
      float sum = 0.F;
      for (int k = 0; k < kBlockValues; ++k) sum += b[k] * w[k];
      total += sum;
    }
  }
  if (total >= p.threshold) {
    const int slot = atomicAdd(count, 1);
    if (slot < kMaxHits) hits[slot] = {p.level, wx, wy, static_cast<float>(total)};
  }
}

/// A device buffer that only grows.
template <typename T>
class DeviceBuffer {
 public:
  DeviceBuffer() = default;
  DeviceBuffer(const DeviceBuffer&) = delete;
  DeviceBuffer& operator=(const DeviceBuffer&) = delete;
  ~DeviceBuffer() {
    if (data_ != nullptr) cudaFree(data_);
  }
  cudaError_t reserve(std::size_t n) {
    if (n <= size_) return cudaSuccess;
    if (data_ != nullptr) cudaFree(data_);
    data_ = nullptr;
    size_ = 0;
    const cudaError_t e = cudaMalloc(reinterpret_cast<void**>(&data_), n * sizeof(T));
    if (e == cudaSuccess) size_ = n;
    return e;
  }
  T* get() const noexcept { return data_; }

 private:
  T* data_{nullptr};
  std::size_t size_{0};
};

std::string describe(cudaError_t e, const char* what) {
  return std::string(what) + ": " + cudaGetErrorName(e) + " (" + cudaGetErrorString(e) + ")";
}

int roundToInt(double v) {
  return static_cast<int>(std::lrint(v));
}

class CudaHogEngine final : public HogEngine {
 public:
  explicit CudaHogEngine(const HogModel& model) : model_(model) {
    separableHogWeights(model_.parameters, column_weights_, row_weights_);
  }

  Status upload() {
    if (const auto e = weights_.reserve(model_.weights.size()); e != cudaSuccess) return failure(e, "weights");
    if (const auto e = u_.reserve(column_weights_.size()); e != cudaSuccess) return failure(e, "weights");
    if (const auto e = v_.reserve(row_weights_.size()); e != cudaSuccess) return failure(e, "weights");
    if (const auto e = hits_.reserve(kMaxHits); e != cudaSuccess) return failure(e, "hit buffer");
    if (const auto e = count_.reserve(1); e != cudaSuccess) return failure(e, "hit counter");
    cudaMemcpy(weights_.get(), model_.weights.data(), model_.weights.size() * sizeof(float), cudaMemcpyHostToDevice);
    cudaMemcpy(u_.get(), column_weights_.data(), column_weights_.size() * sizeof(float), cudaMemcpyHostToDevice);
    if (const auto e =
            cudaMemcpy(v_.get(), row_weights_.data(), row_weights_.size() * sizeof(float), cudaMemcpyHostToDevice);
        e != cudaSuccess) {
      return failure(e, "weights upload");
    }
    return {};
  }

  [[nodiscard]] std::string_view name() const noexcept override { return "cuda"; }

  Status detect(const cv::Mat& image, const HogDetectOptions& options, std::vector<HogWindow>& windows) override {
    windows.clear();
    const HogParameters& p = model_.parameters;
    if (image.empty() || image.depth() != CV_8U || (image.channels() != 1 && image.channels() != 3)) return {};
    const cv::Size stride = options.window_stride;
    if (stride.width <= 0 || stride.height <= 0 || stride.width % 8 != 0 || stride.height % 8 != 0) {
      return fail(Error::invalidArgument("the CUDA HOG engine needs window strides in whole cells (8 px)"));
    }
    const cv::Size padding = hogAlignedPadding(stride, p.block_stride, options.padding);
    const int channels = image.channels();
    const std::size_t image_bytes = static_cast<std::size_t>(image.cols) * channels;
    if (const auto e = source_.reserve(image_bytes * image.rows); e != cudaSuccess) return failure(e, "frame buffer");
    if (const auto e = cudaMemcpy2D(source_.get(), image_bytes, image.data, image.step, image_bytes, image.rows,
                                    cudaMemcpyHostToDevice);
        e != cudaSuccess) {
      return failure(e, "frame upload");
    }
    cudaMemset(count_.get(), 0, sizeof(int));
    const std::vector<double> scales = hogPyramidScales(image.size(), p.window, options);
    const float angle_scale = static_cast<float>(p.bins / (p.signed_gradient ? 2.0 * M_PI : M_PI));
    const cv::Size blocks_per_window = p.blocksPerWindow();
    level_info_.assign(scales.size(), {});
    for (std::size_t index = 0; index < scales.size(); ++index) {
      const double s = scales[index];
      if (!hogLevelInObjectRange(s, p.window, options)) continue;
      const cv::Size size{roundToInt(image.cols / s), roundToInt(image.rows / s)};
      const std::uint8_t* level_image = source_.get();
      int level_step = static_cast<int>(image_bytes);
      if (size != image.size()) {
        if (Status st = resize(image.size(), size, channels); !st) return st;
        level_image = resized_.get();
        level_step = size.width * channels;
      }
      GradientParams gp{size.width,
                        size.height,
                        size.width + 2 * padding.width,
                        size.height + 2 * padding.height,
                        padding.width,
                        padding.height,
                        channels,
                        p.gamma_correction,
                        angle_scale};
      const std::size_t pixels = static_cast<std::size_t>(gp.padded_width) * gp.padded_height;
      if (gp.padded_width < p.window.width || gp.padded_height < p.window.height) continue;
      if (const auto e = votes_.reserve(pixels); e != cudaSuccess) return failure(e, "gradient buffer");
      if (const auto e = bins_.reserve(pixels); e != cudaSuccess) return failure(e, "gradient buffer");
      const dim3 threads(32, 8);
      gradients<<<dim3((gp.padded_width + 31) / 32, (gp.padded_height + 7) / 8), threads>>>(level_image, level_step, gp,
                                                                                            votes_.get(), bins_.get());
      BlockParams bp{gp.padded_width, (gp.padded_width - 16) / 8 + 1, (gp.padded_height - 16) / 8 + 1,
                     static_cast<float>(p.l2hys_threshold)};
      if (const auto e = grid_.reserve(static_cast<std::size_t>(bp.columns) * bp.rows * kBlockValues);
          e != cudaSuccess) {
        return failure(e, "block buffer");
      }
      blocks<<<dim3((bp.columns + 31) / 32, (bp.rows + 7) / 8), threads>>>(votes_.get(), bins_.get(), bp, u_.get(),
                                                                           v_.get(), grid_.get());
      ScoreParams sp{static_cast<int>(index),
                     bp.columns,
                     (gp.padded_width - p.window.width) / stride.width + 1,
                     (gp.padded_height - p.window.height) / stride.height + 1,
                     stride.width / 8,
                     stride.height / 8,
                     blocks_per_window.width,
                     blocks_per_window.height,
                     model_.bias,
                     options.hit_threshold};
      scores<<<dim3((sp.nx + 31) / 32, (sp.ny + 7) / 8), threads>>>(grid_.get(), weights_.get(), sp, hits_.get(),
                                                                    count_.get());
      if (const auto e = cudaGetLastError(); e != cudaSuccess) return failure(e, "kernel launch");
      level_info_[index] = {s, padding};
    }
    int count = 0;
    if (const auto e = cudaMemcpy(&count, count_.get(), sizeof(int), cudaMemcpyDeviceToHost); e != cudaSuccess) {
      return failure(e, "detection");
    }
    const int kept = std::min(count, kMaxHits);
    host_hits_.resize(static_cast<std::size_t>(kept));
    if (kept > 0) {
      cudaMemcpy(host_hits_.data(), hits_.get(), static_cast<std::size_t>(kept) * sizeof(Hit), cudaMemcpyDeviceToHost);
    }
    // The CPU's order: level, then row, then column.
    std::sort(host_hits_.begin(), host_hits_.end(), [](const Hit& a, const Hit& b) {
      return a.level != b.level ? a.level < b.level : a.wy != b.wy ? a.wy < b.wy : a.wx < b.wx;
    });
    for (const Hit& h : host_hits_) {
      const double s = level_info_[static_cast<std::size_t>(h.level)].scale;
      const int x = h.wx * stride.width - padding.width, y = h.wy * stride.height - padding.height;
      windows.push_back(
          {{roundToInt(x * s), roundToInt(y * s), roundToInt(p.window.width * s), roundToInt(p.window.height * s)},
           static_cast<double>(h.score),
           s});
    }
    if (count > kMaxHits) {
      return fail(Error::internal("CUDA HOG: more than " + std::to_string(kMaxHits) +
                                  " windows reached the threshold; the rest were dropped"));
    }
    return {};
  }

 private:
  struct LevelInfo {
    double scale{1};
    cv::Size padding;
  };

  Status failure(cudaError_t e, const char* what) { return fail(Error::unavailable(describe(e, what))); }

  Status resize(cv::Size from, cv::Size to, int channels) {
    const LinearExactAxis x = linearExactAxis(from.width, to.width);
    const LinearExactAxis y = linearExactAxis(from.height, to.height);
    for (auto* b : {&x_first_, &x_second_}) b->reserve(static_cast<std::size_t>(to.width));
    for (auto* b : {&y_first_, &y_second_}) b->reserve(static_cast<std::size_t>(to.height));
    x_w0_.reserve(static_cast<std::size_t>(to.width));
    x_w1_.reserve(static_cast<std::size_t>(to.width));
    y_w0_.reserve(static_cast<std::size_t>(to.height));
    y_w1_.reserve(static_cast<std::size_t>(to.height));
    if (const auto e = resized_.reserve(static_cast<std::size_t>(to.area()) * channels); e != cudaSuccess) {
      return failure(e, "level buffer");
    }
    const auto copy = [](auto& device, const auto& host) {
      return cudaMemcpy(device.get(), host.data(), host.size() * sizeof(host[0]), cudaMemcpyHostToDevice);
    };
    copy(x_first_, x.first);
    copy(x_second_, x.second);
    copy(x_w0_, x.weight_first);
    copy(x_w1_, x.weight_second);
    copy(y_first_, y.first);
    copy(y_second_, y.second);
    copy(y_w0_, y.weight_first);
    if (const auto e = copy(y_w1_, y.weight_second); e != cudaSuccess) return failure(e, "resize tables");
    resizeLevel<<<dim3((to.width + 31) / 32, (to.height + 7) / 8), dim3(32, 8)>>>(
        source_.get(), from.width * channels, channels, x_first_.get(), x_second_.get(), x_w0_.get(), x_w1_.get(),
        y_first_.get(), y_second_.get(), y_w0_.get(), y_w1_.get(), resized_.get(), to.width * channels, to.width,
        to.height);
    return {};
  }

  HogModel model_;
  std::vector<float> column_weights_, row_weights_;
  DeviceBuffer<float> weights_, u_, v_, grid_;
  DeviceBuffer<std::uint8_t> source_, resized_;
  DeviceBuffer<float2> votes_;
  DeviceBuffer<uchar2> bins_;
  DeviceBuffer<Hit> hits_;
  DeviceBuffer<int> count_;
  DeviceBuffer<int> x_first_, x_second_, y_first_, y_second_;
  DeviceBuffer<std::uint16_t> x_w0_, x_w1_, y_w0_, y_w1_;
  std::vector<Hit> host_hits_;
  std::vector<LevelInfo> level_info_;
};

}  // namespace

bool built() noexcept {
  return true;
}

std::unique_ptr<HogEngine> makeEngine(const HogModel& model, std::string& why_not) {
  const HogParameters& p = model.parameters;
  if (p.cellsPerBlock() != cv::Size(2, 2) || p.block_stride != p.cell || p.cell != cv::Size(8, 8) || p.bins != kBins) {
    why_not = "the CUDA engine needs 16x16 blocks of 8x8 cells, a block stride of one cell and 9 bins";
    return nullptr;
  }
  int devices = 0;
  if (const cudaError_t e = cudaGetDeviceCount(&devices); e != cudaSuccess) {
    why_not = describe(e, "no usable CUDA device");
    return nullptr;
  }
  if (devices == 0) {
    why_not = "no CUDA device";
    return nullptr;
  }
  auto engine = std::make_unique<CudaHogEngine>(model);
  if (Status st = engine->upload(); !st) {
    why_not = st.error().message;
    return nullptr;
  }
  return engine;
}

}  // namespace usard::detection::cuda
