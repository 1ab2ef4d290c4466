// HOG models: OpenCV's built-in people detectors, and cv::HOGDescriptor's
// file format (parsed from text with cv::FileStorage in memory).

#include <fmt/format.h>

#include <opencv2/core/persistence.hpp>
#include <opencv2/objdetect.hpp>

#include <cmath>

#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/hog_opencv.hpp"

namespace usard::detection {

std::optional<std::string> HogParameters::invalidReason() const {
  const auto positive = [](cv::Size s) { return s.width > 0 && s.height > 0; };
  if (!positive(window) || !positive(block) || !positive(block_stride) || !positive(cell)) {
    return "window, block, block stride and cell sizes must be positive";
  }
  if (window.width > 4096 || window.height > 4096 || block.width > 256 || block.height > 256) {
    return fmt::format("window {}x{} or block {}x{} is implausibly large", window.width, window.height, block.width,
                       block.height);
  }
  if (bins < 2 || bins > 64) return fmt::format("{} orientation bins (2 to 64 supported)", bins);
  if (block.width % cell.width != 0 || block.height % cell.height != 0) {
    return "the block is not a whole number of cells";
  }
  if (block.width > window.width || block.height > window.height ||
      (window.width - block.width) % block_stride.width != 0 ||
      (window.height - block.height) % block_stride.height != 0) {
    return "the blocks do not tile the window at the block stride";
  }
  if (!(l2hys_threshold > 0.0) || !std::isfinite(window_sigma)) return "L2-Hys threshold and sigma must be usable";
  return std::nullopt;
}

double PlattCalibration::probability(double score) const noexcept {
  return 1.0 / (1.0 + std::exp(a * score + b));
}

namespace {

HogModel fromOpenCv(const std::vector<float>& detector, cv::Size window) {
  HogModel m;
  m.parameters.window = window;
  const std::size_t n = m.parameters.descriptorSize();
  m.weights.assign(detector.begin(), detector.begin() + static_cast<std::ptrdiff_t>(std::min(n, detector.size())));
  m.bias = detector.size() > n ? detector[n] : 0.0;
  return m;
}

}  // namespace

HogModel HogModel::openCvDefaultPeople() {
  return fromOpenCv(cv::HOGDescriptor::getDefaultPeopleDetector(), {64, 128});
}

HogModel HogModel::openCvDaimlerPeople() {
  // peopledetect builds it with HOGDescriptor's long constructor, whose
  // gamma correction is off (the default constructor's is on).
  HogModel m = fromOpenCv(cv::HOGDescriptor::getDaimlerPeopleDetector(), {48, 96});
  m.parameters.gamma_correction = false;
  return m;
}

cv::HOGDescriptor toOpenCvDescriptor(const HogModel& model) {
  const HogParameters& p = model.parameters;
  cv::HOGDescriptor hog(p.window, p.block, p.block_stride, p.cell, p.bins, 1, p.window_sigma, cv::HOGDescriptor::L2Hys,
                        p.l2hys_threshold, p.gamma_correction, cv::HOGDescriptor::DEFAULT_NLEVELS, p.signed_gradient);
  std::vector<float> detector = model.weights;
  detector.push_back(static_cast<float>(model.bias));
  hog.setSVMDetector(detector);
  return hog;
}

std::optional<std::string> HogModel::invalidReason() const {
  if (auto why = parameters.invalidReason()) return why;
  if (weights.size() != parameters.descriptorSize()) {
    return fmt::format("{} SVM weights for a descriptor of {}", weights.size(), parameters.descriptorSize());
  }
  for (std::size_t i = 0; i < weights.size(); ++i) {
    if (!std::isfinite(weights[i])) return fmt::format("SVM weight {} is not a finite number", i);
  }
  if (!std::isfinite(bias)) return "the SVM bias is not a finite number";
  if (calibration && (!std::isfinite(calibration->a) || !std::isfinite(calibration->b))) {
    return "the Platt calibration is not finite";
  }
  return std::nullopt;
}

namespace {
constexpr const char* kPlattA = "usardPlattA";
constexpr const char* kPlattB = "usardPlattB";

bool readSize(const cv::FileNode& node, cv::Size& out) {
  if (!node.isSeq() || node.size() != 2) return false;
  out = {static_cast<int>(node[0].real()), static_cast<int>(node[1].real())};
  return true;
}
}  // namespace

Expected<HogModel> parseHogModel(std::string_view text) {
  if (text.empty()) return fail(Error::protocol("the HOG model is empty"));
  HogModel m;
  try {
    cv::FileStorage fs(std::string(text), cv::FileStorage::READ | cv::FileStorage::MEMORY);
    if (!fs.isOpened()) return fail(Error::protocol("the HOG model is neither YAML nor XML that OpenCV reads"));
    const cv::FileNode obj = fs.getFirstTopLevelNode();
    if (!obj.isMap()) return fail(Error::protocol("the HOG model has no top-level map"));
    HogParameters& p = m.parameters;
    const std::pair<const char*, cv::Size*> sizes[] = {
        {"winSize", &p.window}, {"blockSize", &p.block}, {"blockStride", &p.block_stride}, {"cellSize", &p.cell}};
    for (const auto& [key, size] : sizes) {
      if (!readSize(obj[key], *size)) return fail(Error::protocol(fmt::format("the HOG model's {} is missing", key)));
    }
    if (!obj["nbins"].isInt()) return fail(Error::protocol("the HOG model's nbins is missing"));
    p.bins = static_cast<int>(obj["nbins"]);
    if (!obj["winSigma"].empty()) p.window_sigma = static_cast<double>(obj["winSigma"]);
    if (!obj["L2HysThreshold"].empty()) p.l2hys_threshold = static_cast<double>(obj["L2HysThreshold"]);
    if (!obj["gammaCorrection"].empty()) p.gamma_correction = static_cast<int>(obj["gammaCorrection"]) != 0;
    if (!obj["signedGradient"].empty()) p.signed_gradient = static_cast<int>(obj["signedGradient"]) != 0;
    if (auto why = p.invalidReason()) return fail(Error::protocol("HOG model: " + *why));
    const cv::FileNode svm = obj["SVMDetector"];
    if (!svm.isSeq()) return fail(Error::protocol("the HOG model has no SVMDetector"));
    std::vector<float> detector;
    svm >> detector;
    const std::size_t n = p.descriptorSize();
    if (detector.size() != n && detector.size() != n + 1) {
      return fail(Error::protocol(
          fmt::format("the HOG model has {} SVM coefficients; its geometry needs {} (+1 bias)", detector.size(), n)));
    }
    m.weights.assign(detector.begin(), detector.begin() + static_cast<std::ptrdiff_t>(n));
    m.bias = detector.size() > n ? detector[n] : 0.0;
    if (!obj[kPlattA].empty() && !obj[kPlattB].empty()) {
      m.calibration = PlattCalibration{static_cast<double>(obj[kPlattA]), static_cast<double>(obj[kPlattB])};
    }
  } catch (const cv::Exception& e) {
    return fail(Error::protocol(std::string("the HOG model does not parse: ") + e.what()));
  }
  if (auto why = m.invalidReason()) return fail(Error::protocol("HOG model: " + *why));
  return m;
}

std::string serializeHogModel(const HogModel& model) {
  cv::FileStorage fs(".yml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY);
  const HogParameters& p = model.parameters;
  fs << "opencv_ml_hog"
     << "{";
  fs << "winSize" << p.window << "blockSize" << p.block << "blockStride" << p.block_stride << "cellSize" << p.cell;
  fs << "nbins" << p.bins << "derivAperture" << 1 << "winSigma" << p.sigma() << "histogramNormType" << 0;
  fs << "L2HysThreshold" << p.l2hys_threshold << "gammaCorrection" << static_cast<int>(p.gamma_correction);
  fs << "nlevels" << 64 << "signedGradient" << static_cast<int>(p.signed_gradient);
  std::vector<float> detector = model.weights;
  detector.push_back(static_cast<float>(model.bias));
  fs << "SVMDetector" << detector;
  if (model.calibration) fs << kPlattA << model.calibration->a << kPlattB << model.calibration->b;
  fs << "}";
  return fs.releaseAndGetString();
}

}  // namespace usard::detection
