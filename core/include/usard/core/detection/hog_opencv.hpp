#pragma once

#include <opencv2/objdetect.hpp>

#include "usard/core/detection/hog.hpp"

namespace usard::detection {

/// cv::HOGDescriptor with the model's geometry, normalisation, gamma and SVM:
/// the reference our engine is compared with, and the same as the model
/// file OpenCV would load.
[[nodiscard]] cv::HOGDescriptor toOpenCvDescriptor(const HogModel& model);

}  // namespace usard::detection
