// A ByteTransport wired to an emulated device in virtual time: a read that
// would wait moves the manual clock on to the device's next byte (or to the
// end of the timeout), so a test of minutes of streaming runs in
// milliseconds and comes out the same every time.
#pragma once

#include <algorithm>
#include <random>
#include <vector>

#include "manual_clock.hpp"
#include "usard/drivers/transport.hpp"
#include "usard/emulators/byte_device.hpp"

namespace usard::testing {

class VirtualTransport final : public drivers::ByteTransport {
 public:
  VirtualTransport(emulators::ByteDevice& device, ManualClock& clock, std::uint32_t seed = 1)
      : device_(device), clock_(clock), rng_(seed) {}

  Expected<std::size_t> read(std::span<std::uint8_t> buffer, Duration timeout) noexcept override {
    if (hung_up_) return fail(Error::unavailable(name_ + ": the device hung up (unplugged?)"));
    if (pending_.empty()) {
      const TimePoint deadline = clock_.now() + timeout;
      const TimePoint due = device_.nextDue();
      clock_.set(std::max(clock_.now(), std::min(due, deadline)));
      device_.transmitDue(clock_.now(), pending_);
      if (pending_.empty()) return std::size_t{0};
    }
    // Reads split anywhere, as a USB-serial adapter or TCP does.
    std::size_t n = std::min(pending_.size(), buffer.size());
    if (random_splits_) n = std::min<std::size_t>(n, 1 + rng_() % 300);
    std::copy_n(pending_.begin(), n, buffer.begin());
    pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
  }
  Status write(std::span<const std::uint8_t> bytes) noexcept override {
    if (hung_up_) return fail(Error::unavailable(name_ + ": write: the device hung up"));
    writes_.emplace_back(bytes.begin(), bytes.end());
    device_.receive(bytes, clock_.now());
    return {};
  }
  void flushInput() noexcept override { pending_.clear(); }
  void close() noexcept override {}
  const std::string& describe() const noexcept override { return name_; }

  void hangUp() { hung_up_ = true; }
  void setRandomSplits(bool on) { random_splits_ = on; }
  /// Every command the driver sent, as text.
  std::vector<std::string> commands() const {
    std::vector<std::string> out;
    for (const auto& w : writes_) out.emplace_back(w.begin(), w.end());
    return out;
  }

 private:
  emulators::ByteDevice& device_;
  ManualClock& clock_;
  std::mt19937 rng_;
  std::vector<std::uint8_t> pending_;
  std::vector<std::vector<std::uint8_t>> writes_;
  bool hung_up_{false};
  bool random_splits_{true};
  std::string name_{"virtual"};
};

}  // namespace usard::testing
