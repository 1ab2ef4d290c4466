#include "hog_cuda.hpp"

namespace usard::detection::cuda {

bool built() noexcept {
  return false;
}

std::unique_ptr<HogEngine> makeEngine(const HogModel&, std::string& why_not) {
  why_not = "this build has no CUDA engine (nvcc was not found when it was configured, or USARD_CUDA is OFF)";
  return nullptr;
}

}  // namespace usard::detection::cuda
