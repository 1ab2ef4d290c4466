#include "usard/core/detection/hog_engine.hpp"

#include "hog_cuda.hpp"

namespace usard::detection {
namespace {

class CpuHogEngine final : public HogEngine {
 public:
  CpuHogEngine(const HogModel& model, TaskRunner* runner) : detector_(model, HogNumerics::kFast), runner_(runner) {}
  [[nodiscard]] std::string_view name() const noexcept override { return "cpu"; }
  Status detect(const cv::Mat& image, const HogDetectOptions& options, std::vector<HogWindow>& windows) override {
    detector_.detect(image, options, windows, runner_);
    return {};
  }

 private:
  HogDetector detector_;
  TaskRunner* runner_;
};

}  // namespace

std::optional<HogBackend> parseHogBackend(std::string_view name) noexcept {
  if (name == "cpu") return HogBackend::kCpu;
  if (name == "cuda") return HogBackend::kCuda;
  if (name == "auto") return HogBackend::kAuto;
  return std::nullopt;
}

std::string_view hogBackendName(HogBackend backend) noexcept {
  switch (backend) {
    case HogBackend::kCpu: return "cpu";
    case HogBackend::kCuda: return "cuda";
    case HogBackend::kAuto: return "auto";
  }
  return "?";
}

bool hogCudaBuilt() noexcept {
  return cuda::built();
}

HogEngineChoice makeHogEngine(HogBackend backend, const HogModel& model, TaskRunner* runner) {
  HogEngineChoice choice;
  if (backend != HogBackend::kCpu) {
    std::string why_not;
    choice.engine = cuda::makeEngine(model, why_not);
    if (choice.engine) return choice;
    choice.fallback_reason = "HOG on the CPU: " + why_not;
  }
  choice.engine = std::make_unique<CpuHogEngine>(model, runner);
  return choice;
}

}  // namespace usard::detection
