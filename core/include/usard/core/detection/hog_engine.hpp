#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "usard/core/detection/hog.hpp"
#include "usard/core/detection/task_runner.hpp"
#include "usard/core/error.hpp"

namespace usard::detection {

/// Where HOG detection runs.
enum class HogBackend : std::uint8_t {
  kCpu,   ///< HogDetector (kFast numerics) on a TaskRunner
  kCuda,  ///< the CUDA engine; the CPU, with the reason, where it cannot run
  kAuto,  ///< CUDA where a device is present, else the CPU
};

[[nodiscard]] std::optional<HogBackend> parseHogBackend(std::string_view name) noexcept;
[[nodiscard]] std::string_view hogBackendName(HogBackend backend) noexcept;

/// One detector behind the backends: raw windows (no grouping), in level,
/// row and column order, as HogDetector::detect gives them.
class HogEngine {
 public:
  virtual ~HogEngine() = default;
  [[nodiscard]] virtual std::string_view name() const noexcept = 0;
  /// An error only where the device fails (the CPU engine never does);
  /// `windows` then holds what was found before it.
  [[nodiscard]] virtual Status detect(const cv::Mat& image, const HogDetectOptions& options,
                                      std::vector<HogWindow>& windows) = 0;
};

struct HogEngineChoice {
  std::unique_ptr<HogEngine> engine;
  /// Why the engine is not the one asked for (empty when it is): for the
  /// log, since a rescue robot must say why it runs slower than planned.
  std::string fallback_reason;
};

/// The engine for `backend`; never null (the CPU is the fallback). `runner`
/// (may be null: one thread) must outlive a CPU engine.
[[nodiscard]] HogEngineChoice makeHogEngine(HogBackend backend, const HogModel& model, TaskRunner* runner);

/// Whether this build has the CUDA engine (nvcc was found at configure time).
[[nodiscard]] bool hogCudaBuilt() noexcept;

}  // namespace usard::detection
