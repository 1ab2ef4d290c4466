// The camera drivers: the Lepton 3.5 (codec, session over a scripted UVC
// source: telemetry clock, short frames, FFC freezes, counter gaps, TLinear
// checks, stalls, USB reset, device loss) and the V4L2 camera (over a real
// OpenCV capture of a generated MJPEG file, and a scripted source for stale
// frames and stalls).

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "fake_frame_source.hpp"
#include "usard/drivers/lepton/lepton_codec.hpp"
#include "usard/drivers/opencv_capture.hpp"
#include "usard/drivers/v4l2/v4l2_camera.hpp"

namespace usard::drivers {
namespace {

using testing::FrameEvent;
using testing::FrameScript;
using testing::ManualClock;
using namespace std::chrono_literals;

// ------------------------------------------------------------------ codec

TEST(LeptonCodec, TelemetryRoundTripsAndSizesAreChecked) {
  lepton::Telemetry t;
  t.revision = 0x0E0A;
  t.uptime_ms = 0x12345678;
  t.ffc = lepton::FfcState::kInProgress;
  t.status = 0x00000008;
  t.frame_counter = 0xFEDCBA98;
  t.frame_mean = 29815;
  t.fpa_temperature_ck = 30915;
  t.fpa_temperature_at_ffc_ck = 30900;
  t.uptime_at_ffc_ms = 1000;
  std::vector<std::uint8_t> row(2 * lepton::kWidth);
  lepton::encodeTelemetry(t, row.data());
  EXPECT_EQ(row[2], 0x78) << "uptime: low word first, little-endian words";
  EXPECT_EQ(row[4], 0x34);
  EXPECT_EQ(row[6], 0x28) << "FFC state in status bits 4-5 (2: in progress), bit 3 kept";
  const lepton::Telemetry back = lepton::decodeTelemetry(row.data());
  EXPECT_EQ(back.uptime_ms, t.uptime_ms);
  EXPECT_EQ(back.frame_counter, t.frame_counter);
  EXPECT_EQ(back.ffc, lepton::FfcState::kInProgress);
  EXPECT_EQ(back.fpa_temperature_ck, 30915);
  EXPECT_EQ(back.uptime_at_ffc_ms, 1000U);

  using lepton::FrameLayout;
  EXPECT_EQ(lepton::classifyFrame(38400, 160, 120), FrameLayout::kImage);
  EXPECT_EQ(lepton::classifyFrame(39040, 160, 122), FrameLayout::kImageWithTelemetry);
  EXPECT_EQ(lepton::classifyFrame(38398, 160, 120), FrameLayout::kInvalid) << "a short transfer";
  EXPECT_EQ(lepton::classifyFrame(9600, 80, 60), FrameLayout::kInvalid) << "a Lepton 2 is not a 3.5";
  EXPECT_EQ(lepton::classifyFrame(39040, 160, 120), FrameLayout::kInvalid);
  EXPECT_DOUBLE_EQ(lepton::centiKelvinToCelsius(29815), 25.0);
}

TEST(LeptonCodec, ExtensionUnitAddressesMatchTheFirmwareMapping) {
  auto sys = lepton::xuControlFor(lepton::kSysFlirSerial);
  ASSERT_TRUE(sys);
  EXPECT_EQ(sys->unit, 6);
  EXPECT_EQ(sys->selector, 3);
  auto oem = lepton::xuControlFor(lepton::kOemSoftwareVersion);
  ASSERT_TRUE(oem);
  EXPECT_EQ(oem->unit, 4);
  EXPECT_EQ(oem->selector, 9);
  auto rad = lepton::xuControlFor(lepton::kRadTLinearEnable);
  ASSERT_TRUE(rad);
  EXPECT_EQ(rad->unit, 0x15) << "past 31 controls: the module's second unit";
  EXPECT_EQ(rad->selector, 18);
  EXPECT_FALSE(lepton::xuControlFor(0x0500));
  EXPECT_EQ(lepton::leptonResultName(-109), "LEP_TIMEOUT_ERROR");
}

// ------------------------------------------------------------------ Lepton session

constexpr std::uint16_t kRoomCk = 29515;  // 22 °C
constexpr std::uint16_t kBodyCk = 30965;  // 36.5 °C

struct LeptonRig {
  ManualClock clock;
  hal::Doorbell bell;
  hal::FrameExchange exchange{4, 160 * 120 * 2, bell};
  hal::DeviceHealth health;
  hal::ThermalCamera::Publisher publisher{
      hal::DeviceId::fromString("thermal0"), exchange, health, clock, 8.7, hal::PixelFormat::kY16, 160, 120};
  std::shared_ptr<FrameScript> script = std::make_shared<FrameScript>();
  std::unique_ptr<lepton::LeptonCamera> camera;
  std::vector<hal::FrameRef> published;
  std::vector<std::vector<std::uint8_t>> pixels;

  LeptonRig() {
    lepton::LeptonSourceFactory make = [this]() -> Expected<std::unique_ptr<lepton::LeptonSource>> {
      return std::unique_ptr<lepton::LeptonSource>(std::make_unique<testing::ScriptedLeptonSource>(script, clock));
    };
    camera = std::make_unique<lepton::LeptonCamera>("lepton-uvc", std::move(make), lepton::LeptonOptions{}, publisher);
  }

  /// A 160x122 frame: a warm square on a room-temperature scene, with telemetry.
  void addFrame(TimePoint arrival, std::uint32_t counter, std::uint32_t uptime_ms,
                lepton::FfcState ffc = lepton::FfcState::kComplete, bool telemetry = true,
                std::uint16_t scene = kRoomCk) {
    FrameEvent e;
    e.width = 160;
    e.height = telemetry ? 122 : 120;
    e.bytes.resize(static_cast<std::size_t>(2 * e.width * e.height));
    for (int y = 0; y < 120; ++y) {
      for (int x = 0; x < 160; ++x) {
        const std::uint16_t hot = scene == kRoomCk ? kBodyCk : static_cast<std::uint16_t>(scene + 500);
        const std::uint16_t v = (x > 60 && x < 80 && y > 40 && y < 60) ? hot : scene;
        e.bytes[static_cast<std::size_t>(2 * (y * 160 + x))] = static_cast<std::uint8_t>(v & 0xFF);
        e.bytes[static_cast<std::size_t>(2 * (y * 160 + x) + 1)] = static_cast<std::uint8_t>(v >> 8);
      }
    }
    if (telemetry) {
      lepton::Telemetry t;
      t.uptime_ms = uptime_ms;
      t.frame_counter = counter;
      t.ffc = ffc;
      lepton::encodeTelemetry(t, e.bytes.data() + 2 * 160 * 120);
    }
    e.arrival = arrival;
    script->events.push_back(std::move(e));
  }

  hal::StepResult step() {
    std::stop_source stop;
    const hal::StepResult r = camera->step(stop.get_token());
    hal::FrameRef f;
    while (exchange.tryPop(f)) {
      published.push_back(f);
      const auto* p = reinterpret_cast<const std::uint8_t*>(exchange.pixels(f.buffer));
      pixels.emplace_back(p, p + 160 * 120 * 2);
      exchange.release(f.buffer);
    }
    return r;
  }
};

TEST(LeptonCamera, PublishesTLinearFramesStampedByTheTelemetryClock) {
  LeptonRig rig;
  // The camera's uptime runs 80 ppm fast; frames arrive 20-45 ms after they
  // were taken (USB and the board's buffering), 8.7 per second.
  const std::int64_t boot_ns = 5'000'000'000;  // daemon time of uptime 0
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> delay_ms(20, 45);
  std::vector<TimePoint> taken;
  for (std::uint32_t i = 0; i < 200; ++i) {
    const std::int64_t t_ns = boot_ns + 10'000'000'000LL + static_cast<std::int64_t>(i) * 114'942'528;
    const auto uptime_ms =
        static_cast<std::uint32_t>(std::llround(static_cast<double>(t_ns - boot_ns) * 1.00008 / 1e6));
    taken.push_back(timeFromNanos(t_ns));
    rig.addFrame(timeFromNanos(t_ns + delay_ms(rng) * 1'000'000LL), 3 * i, uptime_ms);
  }
  ASSERT_TRUE(rig.camera->open());
  for (int i = 0; i < 205; ++i) ASSERT_EQ(rig.step(), hal::StepResult::kOk) << "step " << i;
  EXPECT_TRUE(rig.camera->hasTelemetry());
  EXPECT_EQ(rig.camera->counters().discarded, 3U) << "the first frames after a start are not trusted";
  ASSERT_EQ(rig.published.size(), 197U);
  EXPECT_EQ(rig.health.drops.load(), 0U) << "steps of 3 in the counter are the Lepton's own cadence";
  // Pixels come through as TLinear centi-kelvin, telemetry rows stripped.
  const auto& px = rig.pixels.back();
  EXPECT_EQ(px[2 * (50 * 160 + 70)] | (px[2 * (50 * 160 + 70) + 1] << 8), kBodyCk);
  EXPECT_EQ(rig.published.back().telemetry_frame_counter, 3U * 199U);
  // Stamps: the minimum-delay mapping leaves the fastest link delay (20 ms)
  // in, and nothing of the jitter beyond it once it has seen enough frames.
  // Measured here: within 5.3 ms from 7 s on (the drift is still being
  // learnt), within 1.3 ms from 15 s on, against 25 ms of arrival jitter.
  double worst_ms = 0, settled_ms = 0;
  for (std::size_t k = 60; k < rig.published.size(); ++k) {
    const double err_ms = std::abs(toSeconds(rig.published[k].header.sample_time - taken[k + 3]) * 1e3 - 20.0);
    worst_ms = std::max(worst_ms, err_ms);
    if (k >= 130) settled_ms = std::max(settled_ms, err_ms);
  }
  EXPECT_LT(worst_ms, 7.0) << "stamp error beyond the fixed 20 ms link delay";
  EXPECT_LT(settled_ms, 2.0) << "once the drift is known";
  EXPECT_EQ(rig.health.clock_source.load(), hal::ClockSource::kStream);
}

TEST(LeptonCamera, DropsShortFramesCountsGapsAndSkipsFfcFreezes) {
  LeptonRig rig;
  TimePoint t = timeFromNanos(1'000'000'000);
  std::uint32_t counter = 0, uptime = 1000;
  auto next = [&](lepton::FfcState ffc = lepton::FfcState::kComplete) {
    t += 115ms;
    counter += 3;
    uptime += 115;
    rig.addFrame(t, counter, uptime, ffc);
  };
  for (int i = 0; i < 6; ++i) next();  // 3 discarded, 3 published
  FrameEvent short_frame;
  short_frame.width = 160;
  short_frame.height = 122;
  short_frame.bytes.resize(39040 - 640);  // a transfer cut short
  short_frame.arrival = t + 10ms;
  rig.script->events.push_back(short_frame);
  counter += 6;  // two frames lost on the way (the counter jumps by 9)
  next();
  next(lepton::FfcState::kInProgress);  // shutter closed: the image is frozen
  next(lepton::FfcState::kInProgress);
  next();
  ASSERT_TRUE(rig.camera->open());
  for (int i = 0; i < 12; ++i) ASSERT_EQ(rig.step(), hal::StepResult::kOk);
  const auto& c = rig.camera->counters();
  EXPECT_EQ(c.wrong_size, 1U);
  EXPECT_EQ(c.counter_gaps, 2U);
  EXPECT_EQ(c.ffc_frames, 2U);
  EXPECT_EQ(rig.published.size(), 5U);
  EXPECT_EQ(rig.health.drops.load(), 3U) << "the short frame and the two the counter says were lost";
  EXPECT_NE(rig.health.lastError().find("short transfer"), std::string::npos) << rig.health.lastError();
}

TEST(LeptonCamera, RefusesACameraWithoutTLinear) {
  LeptonRig rig;
  rig.script->tlinear = false;
  auto opened = rig.camera->open();
  ASSERT_FALSE(opened);
  EXPECT_NE(opened.error().message.find("TLinear off"), std::string::npos);

  // The V4L2 path cannot ask: the pixels tell. 14-bit counts fail the session.
  LeptonRig counts;
  counts.script->tlinear = std::nullopt;
  TimePoint t = timeFromNanos(1'000'000'000);
  for (std::uint32_t i = 0; i < 5; ++i) {
    t += 115ms;
    counts.addFrame(t, 3 * i, 1000 + 115 * i, lepton::FfcState::kComplete, false, 8000);
  }
  ASSERT_TRUE(counts.camera->open());
  hal::StepResult r = hal::StepResult::kOk;
  for (int i = 0; i < 5 && r == hal::StepResult::kOk; ++i) r = counts.step();
  EXPECT_EQ(r, hal::StepResult::kFailed);
  EXPECT_NE(counts.health.lastError().find("14-bit counts"), std::string::npos) << counts.health.lastError();
  EXPECT_TRUE(counts.published.empty());
}

TEST(LeptonCamera, AStallFailsTheSessionAndRepeatedStallsResetTheUsbDevice) {
  LeptonRig rig;
  for (int round = 0; round < 3; ++round) {
    ASSERT_TRUE(rig.camera->open());
    hal::StepResult r = hal::StepResult::kOk;
    int steps = 0;
    for (; r == hal::StepResult::kOk && steps < 100; ++steps) r = rig.step();  // nothing ever comes
    EXPECT_EQ(r, hal::StepResult::kFailed);
    EXPECT_GE(steps, 17) << "2 s of 115 ms waits before the watchdog fires";
    rig.camera->close();
  }
  EXPECT_EQ(rig.script->usb_resets, 0);
  ASSERT_TRUE(rig.camera->open());
  EXPECT_EQ(rig.script->usb_resets, 1) << "the last resort, after three stalls in a row";
  EXPECT_EQ(rig.camera->counters().stalls, 3U);

  // An unplug: the transport reports the device gone; the next open works
  // again once it is back.
  FrameEvent lost;
  lost.kind = FrameEvent::Kind::kDeviceLost;
  rig.script->events.push_back(lost);
  EXPECT_EQ(rig.step(), hal::StepResult::kFailed);
  EXPECT_NE(rig.health.lastError().find("NO_DEVICE"), std::string::npos);
  rig.camera->close();
  rig.script->fail_start = true;
  EXPECT_FALSE(rig.camera->open());
  rig.script->fail_start = false;
  TimePoint t = rig.clock.now();
  for (std::uint32_t i = 0; i < 5; ++i) rig.addFrame(t += 115ms, 3 * i, 100 + 115 * i);
  ASSERT_TRUE(rig.camera->open());
  for (int i = 0; i < 5; ++i) ASSERT_EQ(rig.step(), hal::StepResult::kOk);
  EXPECT_EQ(rig.published.size(), 2U) << "streaming again after the replug (3 discarded)";
}

TEST(LeptonCamera, AThermalCameraConfiguredForAnotherSizeIsAConfigError) {
  ManualClock clock;
  hal::Doorbell bell;
  hal::FrameExchange exchange(4, 80 * 60 * 2, bell);
  hal::DeviceHealth health;
  hal::ThermalCamera::Publisher publisher(hal::DeviceId::fromString("thermal0"), exchange, health, clock, 8.7,
                                          hal::PixelFormat::kY16, 80, 60);
  auto script = std::make_shared<FrameScript>();
  lepton::LeptonCamera camera(
      "lepton-uvc",
      [&]() -> Expected<std::unique_ptr<lepton::LeptonSource>> {
        return std::unique_ptr<lepton::LeptonSource>(std::make_unique<testing::ScriptedLeptonSource>(script, clock));
      },
      {}, publisher);
  auto opened = camera.open();
  ASSERT_FALSE(opened);
  EXPECT_EQ(opened.error().code, Error::Code::kConfig);
}

// ------------------------------------------------------------------ V4L2 camera

std::string writeTestVideo(const std::string& name, int frames) {
  const std::string path =
      (std::filesystem::temp_directory_path() / ("usard-camera-" + std::to_string(::getpid()) + "-" + name + ".avi"))
          .string();
  cv::VideoWriter writer(path, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 15.0,
                         cv::Size(64, 48));
  EXPECT_TRUE(writer.isOpened());
  for (int i = 0; i < frames; ++i) {
    cv::Mat bgr(48, 64, CV_8UC3, cv::Scalar(0, 0, 255));  // red, in OpenCV's BGR
    cv::rectangle(bgr, cv::Rect(i % 32, 10, 16, 16), cv::Scalar(255, 0, 0), cv::FILLED);
    writer.write(bgr);
  }
  return path;
}

TEST(V4l2Camera, PublishesRgbFramesFromARealCaptureAndFailsWhenItEnds) {
  const std::string path = writeTestVideo("capture", 30);
  hal::MonotonicClock clock;
  hal::Doorbell bell;
  hal::FrameExchange exchange(4, 64 * 48 * 3, bell);
  hal::DeviceHealth health;
  hal::VisualCamera::Publisher publisher(hal::DeviceId::fromString("camera0"), exchange, health, clock, 15.0,
                                         hal::PixelFormat::kRgb8, 64, 48);
  CaptureSettings settings;
  settings.api_preference = cv::CAP_OPENCV_MJPEG;  // a file: CI has no camera
  settings.sizes = {{64, 48}};
  v4l2::V4l2CameraOptions options;
  options.width = 64;
  options.height = 48;
  v4l2::V4l2Camera camera(
      [&]() -> Expected<std::unique_ptr<FrameSource>> {
        return std::unique_ptr<FrameSource>(std::make_unique<OpenCvCaptureSource>(path, settings, clock));
      },
      options, publisher);
  ASSERT_TRUE(camera.open());
  std::stop_source stop;
  hal::StepResult r = hal::StepResult::kOk;
  std::size_t frames = 0;
  for (int i = 0; i < 200 && r == hal::StepResult::kOk; ++i) {
    r = camera.step(stop.get_token());
    hal::FrameRef f;
    while (exchange.tryPop(f)) {
      const auto* px = reinterpret_cast<const std::uint8_t*>(exchange.pixels(f.buffer));
      // Top-left pixel: red, now in RGB order (JPEG leaves it near 255, 0, 0).
      EXPECT_GT(px[0], 200);
      EXPECT_LT(px[2], 60);
      EXPECT_EQ(f.width, 64);
      exchange.release(f.buffer);
      ++frames;
    }
  }
  EXPECT_GE(frames, 1U);
  EXPECT_EQ(frames + health.drops.load(), 30U) << "every frame of the file is published or counted lost";
  EXPECT_EQ(r, hal::StepResult::kFailed) << "the end of the stream looks like an unplugged camera";
  EXPECT_NE(health.lastError().find("gave no frame"), std::string::npos) << health.lastError();
  EXPECT_NE(health.deviceInfo().find("64x48"), std::string::npos) << health.deviceInfo();
  camera.close();
  std::filesystem::remove(path);
}

TEST(V4l2Camera, AMissingDeviceNodeFailsToOpenWithAClearMessage) {
  hal::MonotonicClock clock;
  OpenCvCaptureSource source("/dev/v4l/by-id/usb-no-such-camera-video-index0", {}, clock);
  auto started = source.start();
  ASSERT_FALSE(started);
  EXPECT_EQ(started.error().code, Error::Code::kUnavailable);
  EXPECT_NE(started.error().message.find("unplugged?"), std::string::npos);
}

struct CameraRig {
  ManualClock clock;
  hal::Doorbell bell;
  hal::FrameExchange exchange{4, 8 * 6 * 3, bell};
  hal::DeviceHealth health;
  hal::VisualCamera::Publisher publisher{
      hal::DeviceId::fromString("camera0"), exchange, health, clock, 15.0, hal::PixelFormat::kRgb8, 8, 6};
  std::shared_ptr<FrameScript> script = std::make_shared<FrameScript>();
  std::unique_ptr<v4l2::V4l2Camera> camera;
  std::size_t published{0};
  std::vector<TimePoint> times;

  CameraRig() {
    v4l2::V4l2CameraOptions o;
    o.width = 8;
    o.height = 6;
    camera = std::make_unique<v4l2::V4l2Camera>(
        [this]() -> Expected<std::unique_ptr<FrameSource>> {
          return std::unique_ptr<FrameSource>(std::make_unique<testing::ScriptedSource<FrameSource>>(script, clock));
        },
        o, publisher);
  }
  void add(TimePoint arrival, std::int64_t stamp_ns, int w = 8, int h = 6) {
    FrameEvent e;
    e.width = w;
    e.height = h;
    e.bytes_per_pixel = 3;
    e.bytes.assign(static_cast<std::size_t>(w * h * 3), 128);
    e.arrival = arrival;
    e.device_time_ns = stamp_ns;
    script->events.push_back(e);
  }
  hal::StepResult step() {
    std::stop_source stop;
    const hal::StepResult r = camera->step(stop.get_token());
    hal::FrameRef f;
    while (exchange.tryPop(f)) {
      ++published;
      times.push_back(f.header.sample_time);
      exchange.release(f.buffer);
    }
    return r;
  }
};

TEST(V4l2Camera, StampsWithTheKernelTimeAndReopensOnStaleFrames) {
  CameraRig rig;
  ASSERT_TRUE(rig.camera->open());
  // Kernel stamps 12 ms before arrival: the sample time.
  TimePoint t = timeFromNanos(10'000'000'000);
  for (int i = 0; i < 3; ++i) {
    t += 66ms;
    rig.add(t, toNanos(t - 12ms));
  }
  // A stamp in the future is not trusted: the arrival is used.
  t += 66ms;
  rig.add(t, toNanos(t + 1s));
  for (int i = 0; i < 4; ++i) ASSERT_EQ(rig.step(), hal::StepResult::kOk);
  ASSERT_EQ(rig.published, 4U);
  EXPECT_EQ(rig.times[0], timeFromNanos(10'066'000'000 - 12'000'000));
  EXPECT_EQ(rig.times[3], t);
  EXPECT_EQ(rig.camera->counters().host_stamped, 1U);

  // After an unplug a camera may repeat its last frame: five in a row fail.
  const std::int64_t stuck = toNanos(t + 1s);  // the last frame's stamp, again and again
  for (int i = 0; i < 5; ++i) rig.add(t += 66ms, stuck);
  hal::StepResult r = hal::StepResult::kOk;
  int steps = 0;
  for (; r == hal::StepResult::kOk && steps < 10; ++steps) r = rig.step();
  EXPECT_EQ(r, hal::StepResult::kFailed);
  EXPECT_EQ(steps, 5);
  EXPECT_NE(rig.health.lastError().find("stale"), std::string::npos);

  // A camera that sends nothing at all: the watchdog (1 s).
  rig.camera->close();
  ASSERT_TRUE(rig.camera->open());
  r = hal::StepResult::kOk;
  for (steps = 0; r == hal::StepResult::kOk && steps < 100; ++steps) r = rig.step();
  EXPECT_EQ(r, hal::StepResult::kFailed);
  EXPECT_EQ(rig.camera->counters().stalls, 1U);

  // A camera that gives another size than the config's is reported.
  rig.camera->close();
  ASSERT_TRUE(rig.camera->open());
  rig.add(rig.clock.now() + 66ms, -1, 16, 12);
  EXPECT_EQ(rig.step(), hal::StepResult::kOk);
  EXPECT_NE(rig.health.lastError().find("gives 16x12; devices.visual_camera says 8x6"), std::string::npos)
      << rig.health.lastError();
}

}  // namespace
}  // namespace usard::drivers
