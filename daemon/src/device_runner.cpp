#include "usard/daemon/device_runner.hpp"

#include <algorithm>
#include <thread>

#include <spdlog/spdlog.h>

namespace usard::daemon {
namespace {
constexpr auto kBackoffResetAfter = std::chrono::seconds(10);
// Backoff sleeps are on the steady clock: a retry is about real hardware,
// whatever the simulated time does.
bool sleepFor(std::chrono::milliseconds d, const std::stop_token& stop) {
  const auto end = std::chrono::steady_clock::now() + d;
  while (!stop.stop_requested()) {
    const auto now = std::chrono::steady_clock::now();
    if (now >= end) return true;
    std::this_thread::sleep_for(
        std::min<std::chrono::steady_clock::duration>(end - now, std::chrono::milliseconds(20)));
  }
  return false;
}
}  // namespace

DeviceRunner::DeviceRunner(std::string name, std::unique_ptr<hal::Device> device, hal::DeviceHealth& health,
                           Backoff backoff)
    : name_(std::move(name)), device_(std::move(device)), health_(health), backoff_(backoff) {}

void DeviceRunner::run(const std::stop_token& stop) noexcept {
  std::chrono::milliseconds delay = backoff_.initial;
  bool opened_before = false;
  while (!stop.stop_requested()) {
    health_.state.store(hal::DeviceState::kOpening, std::memory_order_relaxed);
    Status opened = [&]() -> Status {
      try {
        return device_->open();
      } catch (const std::exception& e) {  // a backend's library may throw; contain it here
        return fail(Error::internal(std::string("open threw: ") + e.what()));
      }
    }();
    if (!opened) health_.noteError(opened.error().message);
    if (!first_open_done_.load(std::memory_order_relaxed)) {
      // release: the error note and the failed flag are visible before the
      // done flag.
      first_open_failed_.store(!opened, std::memory_order_release);
      first_open_done_.store(true, std::memory_order_release);
    }
    if (!opened) {
      health_.state.store(hal::DeviceState::kError, std::memory_order_relaxed);
      spdlog::warn("{}: cannot open {} backend: {}; retrying in {} ms", name_, device_->backendName(),
                   opened.error().message, delay.count());
      if (!sleepFor(delay, stop)) break;
      delay = std::min(delay * 2, backoff_.max);
      continue;
    }
    if (opened_before) health_.reconnects.fetch_add(1, std::memory_order_relaxed);
    opened_before = true;
    spdlog::info("{}: {} backend open", name_, device_->backendName());
    hal::StepResult result = hal::StepResult::kOk;
    const auto streaming_since = std::chrono::steady_clock::now();
    while (!stop.stop_requested() && result == hal::StepResult::kOk) result = device_->step(stop);
    // A device that ran a good while before failing starts its backoff
    // afresh (rare errors must not add up to the longest delay).
    if (std::chrono::steady_clock::now() - streaming_since > kBackoffResetAfter) delay = backoff_.initial;
    device_->close();
    if (result == hal::StepResult::kFinished) {
      health_.state.store(hal::DeviceState::kFinished, std::memory_order_relaxed);
      spdlog::info("{}: stream finished", name_);
      return;
    }
    if (result == hal::StepResult::kFailed) {
      health_.state.store(hal::DeviceState::kError, std::memory_order_relaxed);
      spdlog::warn("{}: device failed ({}); re-opening in {} ms", name_, health_.lastError(), delay.count());
      if (!sleepFor(delay, stop)) break;
      delay = std::min(delay * 2, backoff_.max);
      continue;
    }
    delay = backoff_.initial;
  }
  health_.state.store(hal::DeviceState::kStopped, std::memory_order_relaxed);
}

}  // namespace usard::daemon
