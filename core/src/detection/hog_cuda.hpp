#pragma once
// The CUDA engine's entry points; hog_cuda.cu where nvcc was found,
// hog_cuda_absent.cpp otherwise.

#include <memory>
#include <string>

#include "usard/core/detection/hog_engine.hpp"

namespace usard::detection::cuda {

[[nodiscard]] bool built() noexcept;

/// The engine on the first CUDA device, or null with the reason: not built,
/// no device, or a device or model it cannot use.
[[nodiscard]] std::unique_ptr<HogEngine> makeEngine(const HogModel& model, std::string& why_not);

}  // namespace usard::detection::cuda
