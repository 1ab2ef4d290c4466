#pragma once

#include <opencv2/core.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "usard/core/detection/task_runner.hpp"
#include "usard/core/error.hpp"

namespace usard::detection {

/// Dalal-Triggs HOG geometry and normalisation, as cv::HOGDescriptor has
/// them (same names, same defaults as its default constructor).
struct HogParameters {
  cv::Size window{64, 128};
  cv::Size block{16, 16};
  cv::Size block_stride{8, 8};
  cv::Size cell{8, 8};
  int bins{9};
  /// Gaussian weight over each block; <= 0: (block width + height) / 8.
  double window_sigma{-1.0};
  double l2hys_threshold{0.2};
  /// Square root of the intensities before the gradient.
  bool gamma_correction{true};
  /// Orientations over 360 degrees instead of 180.
  bool signed_gradient{false};

  [[nodiscard]] double sigma() const noexcept {
    return window_sigma > 0.0 ? window_sigma : (block.width + block.height) / 8.0;
  }
  [[nodiscard]] cv::Size blocksPerWindow() const noexcept {
    return {(window.width - block.width) / block_stride.width + 1,
            (window.height - block.height) / block_stride.height + 1};
  }
  [[nodiscard]] cv::Size cellsPerBlock() const noexcept {
    return {block.width / cell.width, block.height / cell.height};
  }
  [[nodiscard]] int blockHistogramSize() const noexcept { return cellsPerBlock().area() * bins; }
  /// Floats per window: cv::HOGDescriptor::getDescriptorSize().
  [[nodiscard]] std::size_t descriptorSize() const noexcept {
    return static_cast<std::size_t>(blocksPerWindow().area()) * static_cast<std::size_t>(blockHistogramSize());
  }
  /// Why the geometry is unusable, or nothing.
  [[nodiscard]] std::optional<std::string> invalidReason() const;
};

/// Platt's sigmoid on the SVM score f: s = 1 / (1 + exp(a f + b)).
struct PlattCalibration {
  double a{-1.0};
  double b{0.0};
  [[nodiscard]] double probability(double score) const noexcept;
};

/// A linear SVM over HOG descriptors: score = bias + weights . descriptor,
/// with the weights in cv::HOGDescriptor's descriptor layout (blocks and the
/// cells in a block column by column, 9 bins each).
struct HogModel {
  HogParameters parameters;
  std::vector<float> weights;
  double bias{0.0};
  std::optional<PlattCalibration> calibration;

  /// OpenCV's built-in detectors (getDefaultPeopleDetector, 64x128, and
  /// getDaimlerPeopleDetector, 48x96), with the parameters OpenCV's
  /// peopledetect sample uses them with.
  [[nodiscard]] static HogModel openCvDefaultPeople();
  [[nodiscard]] static HogModel openCvDaimlerPeople();

  /// Why the model is unusable (sizes, non-finite weights), or nothing.
  [[nodiscard]] std::optional<std::string> invalidReason() const;
};

/// Reads a model in cv::HOGDescriptor::save's format (YAML or XML, the
/// text itself), with our calibration keys if present. Errors name what is
/// wrong; nothing throws.
[[nodiscard]] Expected<HogModel> parseHogModel(std::string_view text);
/// The model in cv::HOGDescriptor::save's format (YAML), readable by
/// cv::HOGDescriptor::load; the calibration rides along in extra keys that
/// OpenCV ignores.
[[nodiscard]] std::string serializeHogModel(const HogModel& model);

struct HogDetectOptions {
  /// Window step in pixels at every level (the paper's 8).
  cv::Size window_stride{8, 8};
  /// Each level is padded by this much on every side (reflected), so that
  /// windows may overhang the image (cv::HOGDescriptor's padding).
  cv::Size padding{0, 0};
  /// Scale between pyramid levels; 1 or less: the first level only.
  double scale_step{1.05};
  int max_levels{64};
  /// Windows scoring below this are not reported (OpenCV's hitThreshold).
  double hit_threshold{0.0};
  /// Object height range in input pixels; 0: no limit.
  int min_object_height{0};
  int max_object_height{0};
};

/// The scales of cv::HOGDescriptor::detectMultiScale's pyramid for an image.
[[nodiscard]] std::vector<double> hogPyramidScales(cv::Size image, cv::Size window, const HogDetectOptions& options);
/// Whether the level at `scale` finds objects inside the options' min and
/// max object height (its windows are `window.height * scale` tall).
[[nodiscard]] bool hogLevelInObjectRange(double scale, cv::Size window, const HogDetectOptions& options) noexcept;
/// The padding as cv::HOGDescriptor uses it: rounded up per axis to the
/// step that the window and block strides share.
[[nodiscard]] cv::Size hogAlignedPadding(cv::Size window_stride, cv::Size block_stride, cv::Size padding) noexcept;
/// The Gaussian-times-bilinear weights of 2x2-cell blocks, factored: per
/// block column offset j, the weights of its two cell columns ([2j], [2j+1]);
/// the same per row.
void separableHogWeights(const HogParameters& p, std::vector<float>& columns, std::vector<float>& rows);

/// Thread time spent per stage, summed over levels and workers (the
/// streaming kFast pass only; collected when enabled, a few clock reads per
/// row). Gradients include the 8-bit conversion and cv::cartToPolar.
struct HogStageTimes {
  double resize_s{0};
  double gradients_s{0};
  double histograms_s{0};     ///< the row and column passes of the votes
  double normalization_s{0};  ///< L2-Hys and the transposed store
  double scoring_s{0};        ///< the SVM as a correlation
  std::uint64_t pixels{0};    ///< padded pixels of every level
  std::uint64_t windows{0};   ///< windows scored
  std::uint64_t blocks{0};    ///< blocks normalised
  HogStageTimes& operator+=(const HogStageTimes& o) noexcept;
};

/// One window that scored at least the hit threshold, in input pixels.
struct HogWindow {
  cv::Rect box;
  double score{0.0};
  double scale{1.0};
};

/// How overlapping windows become detections.
enum class HogGrouping : std::uint8_t {
  kNone,    ///< every raw window
  kNms,     ///< greedy non-maximum suppression by score
  kOpenCv,  ///< cv::HOGDescriptor::groupRectangles, as detectMultiScale's finalThreshold
};

struct HogGroupingOptions {
  HogGrouping mode{HogGrouping::kOpenCv};
  double nms_iou{0.5};    ///< kNms: a window overlapping a kept one by more is dropped
  int min_neighbours{2};  ///< kOpenCv: clusters of this many windows or fewer are dropped
  double eps{0.2};        ///< kOpenCv: how far apart windows of one cluster may be
};

/// Groups raw windows into detections and clips them to the image, as
/// cv::HOGDescriptor::detectMultiScale does after its search.
void groupWindows(std::vector<HogWindow>& windows, cv::Size image, const HogGroupingOptions& options);

/// How block histograms are summed.
enum class HogNumerics : std::uint8_t {
  /// Each pixel's votes in OpenCV's order: bit-identical descriptors and
  /// scores.
  kExact,
  /// The Gaussian and bilinear weights factored into a pass along rows and
  /// one along columns, shared by neighbouring blocks: about 3 times less
  /// work, the same values to float rounding (scores within about 1e-5).
  /// Needs 2x2-cell blocks with the block stride one cell; other geometries
  /// are summed exactly.
  kFast,
};

/// A HOG+SVM sliding-window detector whose descriptors and scores follow
/// cv::HOGDescriptor's numerics: the same gradients (central differences,
/// reflected borders, the strongest colour channel, cv::cartToPolar), the
/// same trilinear and Gaussian weighting in the same summation order, the
/// same L2-Hys normalisation, the same pyramid (cv::resize, linear exact).
/// Blocks are computed once per level and shared by every window; buffers
/// are kept between frames, so a detector allocates only while it sees a
/// larger frame than before. Not thread-safe: one detector per thread, the
/// levels of one frame may run on a TaskRunner.
class HogDetector {
 public:
  explicit HogDetector(HogModel model, HogNumerics numerics = HogNumerics::kFast);
  ~HogDetector();
  HogDetector(HogDetector&&) noexcept;
  HogDetector& operator=(HogDetector&&) noexcept;
  HogDetector(const HogDetector&) = delete;
  HogDetector& operator=(const HogDetector&) = delete;

  [[nodiscard]] const HogModel& model() const noexcept { return model_; }

  /// Per-stage times of the detect() calls since the last reset.
  void enableStageTiming(bool on) noexcept { stage_timing_ = on; }
  [[nodiscard]] HogStageTimes stageTimes() const noexcept;
  void resetStageTimes() noexcept;

  /// Every window at every level whose score reaches the hit threshold
  /// (raw windows: no grouping, no clipping). 8-bit grey or BGR images of any
  /// size; one smaller than the window gives none.
  void detect(const cv::Mat& image, const HogDetectOptions& options, std::vector<HogWindow>& windows,
              TaskRunner* runner = nullptr);

  /// The descriptors of the windows of one level (no resizing), in
  /// cv::HOGDescriptor::compute's order and layout (with its default
  /// locations: every window of the padded image, row by row).
  void compute(const cv::Mat& image, cv::Size window_stride, cv::Size padding, std::vector<float>& descriptors);

 private:
  struct Level;
  struct PixelWeight {
    int x, y;              ///< the pixel in the block
    int hist_offset[4];    ///< cell histograms it adds to, in the block's
    float hist_weight[4];  ///< spatial (bilinear) weight of each cell
    float gauss;           ///< Gaussian window weight
  };
  /// Sets up a level of `size` (the image's own, or resampled from it).
  void beginGradients(Level& level, const cv::Mat& image, cv::Size padding, cv::Size size) const;
  const float* convertedRow(Level& level, const cv::Mat& image, int source_row) const;
  void differenceRow(Level& level, const cv::Mat& image, int y) const;
  void gradientRow(Level& level, const cv::Mat& image, int y, float* grad, std::uint8_t* bins) const;
  /// The same in the fast numerics, with our own angle loop.
  void gradientRowFast(Level& level, const cv::Mat& image, int y, float* grad, std::uint8_t* bins) const;
  void prepareLevel(Level& level, const cv::Mat& image, cv::Size padding, int grid_step) const;
  /// kFast with cell-sized steps: gradients, blocks and scores of one level
  /// in one pass down its rows, without the whole-level gradient images.
  void scanLevelFast(Level& level, const cv::Mat& image, cv::Size size, cv::Size padding, double scale,
                     const HogDetectOptions& options, cv::Size stride, std::vector<HogWindow>& out) const;
  void computeBlocks(Level& level) const;
  void computeBlocksSeparable(Level& level) const;
  void normalizeBlocks(Level& level) const;
  void scoreWindows(Level& level, double scale, const HogDetectOptions& options, cv::Size stride,
                    std::vector<HogWindow>& out) const;
  [[nodiscard]] const float* blockAt(const Level& level, int grid_x, int grid_y) const noexcept;

  HogModel model_;
  bool separable_{false};
  /// kFast: per block column offset j (and row offset i), the weight of
  /// each of the block's two cell columns (rows): Gaussian times bilinear.
  std::vector<float> column_weights_, row_weights_;
  std::vector<PixelWeight> pixels_;  ///< OpenCV's order: 1-cell, 2-cell, then 4-cell pixels
  int one_cell_{0}, two_cell_{0};
  bool stage_timing_{false};
  std::vector<Level> levels_;
  std::vector<std::vector<HogWindow>> level_windows_;
  std::vector<double> scales_;
};

}  // namespace usard::detection
