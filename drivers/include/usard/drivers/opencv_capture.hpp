#pragma once

// A FrameSource around OpenCV's VideoCapture: the visual camera (V4L2,
// MJPG) and the Lepton's V4L2 fallback (Y16, CAP_PROP_CONVERT_RGB = 0 so
// that the 16-bit radiometry survives). VideoCapture::read blocks (the V4L2
// backend's select() waits up to OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT s), so a
// capture thread reads and hands frames over through the mailbox.

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "usard/drivers/frame_source.hpp"
#include "usard/hal/clock.hpp"

namespace usard::drivers {

struct CaptureSettings {
  int api_preference{200};                 ///< cv::CAP_V4L2; tests read files with another backend
  std::string fourcc;                      ///< "MJPG", "Y16 "; empty: the device's default
  std::vector<std::pair<int, int>> sizes;  ///< tried in order; the first the device takes wins
  double fps{0};
  int buffer_size{2};          ///< kernel buffers: fewer is less latency
  bool convert_rgb{true};      ///< false: raw (Y16 stays 16-bit)
  int bytes_per_pixel{3};      ///< 3: RGB8 out (converted from OpenCV's BGR); 2: 16-bit
  int failed_reads_limit{10};  ///< consecutive failed reads that mean the device is gone
};

class OpenCvCaptureSource final : public MailboxFrameSource {
 public:
  OpenCvCaptureSource(std::string path, CaptureSettings settings, const hal::Clock& clock);
  ~OpenCvCaptureSource() override;

  Status start() override;
  void stop() noexcept override;
  std::string describe() const override { return description_; }

 private:
  struct Capture;
  void run(const std::stop_token& stop) noexcept;

  std::string path_;
  CaptureSettings settings_;
  const hal::Clock& clock_;
  std::unique_ptr<Capture> capture_;
  std::string description_;
  std::jthread thread_;
};

}  // namespace usard::drivers
