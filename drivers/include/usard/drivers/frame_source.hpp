#pragma once

// The transport of the camera drivers: a source of whole frames (libuvc's
// callback thread, or a capture thread around OpenCV's VideoCapture) handed
// to the device thread through a keep-newest mailbox, so that the device
// thread never blocks for longer than it asks to and never allocates.

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/core/time.hpp"

namespace usard::drivers {

/// One frame as the transport delivered it.
struct CapturedFrame {
  std::vector<std::uint8_t> bytes;  ///< capacity fixed at construction; size() = the frame's bytes
  int width{0};
  int height{0};
  int bytes_per_pixel{2};
  TimePoint arrival{};              ///< daemon clock, when the transport had it whole
  std::int64_t device_time_ns{-1};  ///< the transport's own stamp (V4L2 buffer time), -1: none
  std::uint64_t sequence{0};        ///< the transport's frame number
};

/// Producer (transport thread) to consumer (device thread), newest wins.
/// A frame that is replaced before the consumer took it is counted lost.
class FrameMailbox {
 public:
  explicit FrameMailbox(std::size_t max_frame_bytes);

  // --- transport thread ---
  /// Copies the frame in; a frame larger than the mailbox is counted and dropped.
  void put(const std::uint8_t* data, std::size_t bytes, int width, int height, int bytes_per_pixel, TimePoint arrival,
           std::int64_t device_time_ns, std::uint64_t sequence) noexcept;
  /// The transport failed (device gone); the consumer gets `message` next.
  void fail(std::string message);

  // --- device thread ---
  /// Waits up to `timeout` for a frame: true with `out` filled (its bytes'
  /// capacity must be max_frame_bytes), false when none came, an error when
  /// the transport failed.
  Expected<bool> take(CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept;
  void reset() noexcept;

  // --- any thread ---
  std::uint64_t replaced() const noexcept;
  std::uint64_t oversized() const noexcept;
  std::size_t maxFrameBytes() const noexcept { return max_bytes_; }

 private:
  mutable std::mutex mutex_;
  std::condition_variable ready_;
  CapturedFrame slot_;
  bool full_{false};
  std::string failure_;
  std::uint64_t replaced_{0};
  std::uint64_t oversized_{0};
  std::size_t max_bytes_;
};

/// What a camera driver needs from its transport.
class FrameSource {
 public:
  virtual ~FrameSource() = default;
  FrameSource() = default;
  FrameSource(const FrameSource&) = delete;
  FrameSource& operator=(const FrameSource&) = delete;

  /// Opens the device and starts streaming (the device thread's open()).
  virtual Status start() = 0;
  virtual void stop() noexcept = 0;
  /// Device thread: the next frame, waiting at most `timeout`.
  virtual Expected<bool> next(CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept = 0;
  /// Model, serial and firmware, once started.
  virtual std::string describe() const = 0;
  /// Frames the transport lost before the driver saw them.
  virtual std::uint64_t framesLost() const noexcept = 0;
};

/// A FrameSource fed through a FrameMailbox by a transport thread.
class MailboxFrameSource : public FrameSource {
 public:
  explicit MailboxFrameSource(std::size_t max_frame_bytes) : mailbox_(max_frame_bytes) {}
  Expected<bool> next(CapturedFrame& out, std::chrono::nanoseconds timeout) noexcept override {
    return mailbox_.take(out, timeout);
  }
  std::uint64_t framesLost() const noexcept override { return mailbox_.replaced() + mailbox_.oversized(); }

 protected:
  FrameMailbox mailbox_;
};

}  // namespace usard::drivers
