// Scripted camera transports: each next() plays the next event, on a
// ManualClock, so camera sessions are tested in virtual time.
#pragma once

#include <cstring>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "manual_clock.hpp"
#include "usard/drivers/frame_source.hpp"
#include "usard/drivers/lepton/lepton_camera.hpp"

namespace usard::testing {

struct FrameEvent {
  enum class Kind { kFrame, kNothing, kDeviceLost } kind{Kind::kFrame};
  std::vector<std::uint8_t> bytes;
  int width{0};
  int height{0};
  int bytes_per_pixel{2};
  TimePoint arrival{};
  std::int64_t device_time_ns{-1};
};

/// What the test scripts and later inspects; shared with the source the
/// camera owns.
struct FrameScript {
  std::deque<FrameEvent> events;
  std::optional<bool> tlinear{true};
  bool fail_start{false};
  int starts{0};
  int stops{0};
  int usb_resets{0};
  std::uint64_t lost{0};
};

template <typename Base>
class ScriptedSource final : public Base {
 public:
  ScriptedSource(std::shared_ptr<FrameScript> script, ManualClock& clock) : script_(std::move(script)), clock_(clock) {}

  Status start() override {
    ++script_->starts;
    if (script_->fail_start) return fail(Error::unavailable("scripted: no device"));
    return {};
  }
  void stop() noexcept override { ++script_->stops; }
  Expected<bool> next(drivers::CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept override {
    if (script_->events.empty()) {
      clock_.set(clock_.now() + timeout);
      return false;
    }
    FrameEvent e = std::move(script_->events.front());
    script_->events.pop_front();
    switch (e.kind) {
      case FrameEvent::Kind::kNothing: clock_.set(clock_.now() + timeout); return false;
      case FrameEvent::Kind::kDeviceLost: return tl::unexpected(Error::unavailable("LIBUSB_ERROR_NO_DEVICE"));
      case FrameEvent::Kind::kFrame: break;
    }
    clock_.set(e.arrival);
    out.bytes.assign(e.bytes.begin(), e.bytes.end());
    out.width = e.width;
    out.height = e.height;
    out.bytes_per_pixel = e.bytes_per_pixel;
    out.arrival = e.arrival;
    out.device_time_ns = e.device_time_ns;
    return true;
  }
  std::string describe() const override { return "scripted camera"; }
  std::uint64_t framesLost() const noexcept override { return script_->lost; }

 protected:
  std::shared_ptr<FrameScript> script_;
  ManualClock& clock_;
};

class ScriptedLeptonSource final : public drivers::lepton::LeptonSource {
 public:
  ScriptedLeptonSource(std::shared_ptr<FrameScript> script, ManualClock& clock)
      : frames_(script, clock), script_(std::move(script)) {}
  Status start() override { return frames_.start(); }
  void stop() noexcept override { frames_.stop(); }
  Expected<bool> next(drivers::CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept override {
    return frames_.next(out, timeout);
  }
  std::string describe() const override { return "scripted Lepton"; }
  std::uint64_t framesLost() const noexcept override { return 0; }
  Expected<std::optional<bool>> tlinearEnabled() override { return script_->tlinear; }
  Status resetUsb() override {
    ++script_->usb_resets;
    return {};
  }

 private:
  ScriptedSource<drivers::FrameSource> frames_;
  std::shared_ptr<FrameScript> script_;
};

}  // namespace usard::testing
