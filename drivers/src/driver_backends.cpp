#include "usard/drivers/driver_backends.hpp"

#include <cmath>
#include <cstdlib>

#include "usard/drivers/can/can_channel.hpp"
#include "usard/drivers/canopen/canopen_wheels.hpp"
#include "usard/drivers/hokuyo/hokuyo_laser.hpp"
#include "usard/drivers/lepton/lepton_camera.hpp"
#include "usard/drivers/lepton/lepton_sources.hpp"
#include "usard/drivers/opencv_capture.hpp"
#include "usard/drivers/transport.hpp"
#include "usard/drivers/v4l2/v4l2_camera.hpp"
#include "usard/drivers/xsens/xsens_imu.hpp"

namespace usard::drivers {
namespace {

hokuyo::ScipSessionOptions scipOptions(const hal::LaserOptions& o) {
  hokuyo::ScipSessionOptions s;
  s.measurement = o.scip.measurement;
  if (o.scip.first_step >= 0) s.first_step = static_cast<std::uint32_t>(o.scip.first_step);
  if (o.scip.last_step >= 0) s.last_step = static_cast<std::uint32_t>(o.scip.last_step);
  s.cluster = static_cast<std::uint32_t>(o.scip.cluster);
  s.interval = static_cast<std::uint32_t>(o.scip.interval);
  s.time_sync_round_trips = o.scip.time_sync_round_trips;
  s.reset_on_start = o.scip.reset_on_start;
  return s;
}

lepton::LeptonOptions leptonOptions(const hal::ThermalCameraOptions& o) {
  lepton::LeptonOptions l;
  l.rate_hz = o.rate_hz;
  return l;
}

/// lepton-uvc's endpoint: "1e4e:0100" or "usb:any" (the first PureThermal
/// board), "1e4e:0100:SERIAL" or "usb:SERIAL" (that board).
std::string usbSerial(const std::string& endpoint) {
  std::string rest = endpoint.rfind("usb:", 0) == 0 ? endpoint.substr(4) : endpoint;
  if (rest.rfind("1e4e:0100", 0) == 0) rest = rest.size() > 10 ? rest.substr(10) : std::string();
  return rest == "any" ? std::string() : rest;
}

}  // namespace

void registerDriverBackends(hal::BackendRegistry& registry) {
  // OpenCV's V4L2 backend waits up to this many seconds in select() for a
  // frame (default 10): a camera that is gone must not hold a capture
  // thread, and a stop, that long.
  ::setenv("OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT", "2", 0);
  using Visual = hal::VisualCamera;
  registry.add<Visual>(
      "v4l2", [](const hal::VisualCameraOptions& o, Visual::Publisher& p) -> Expected<std::unique_ptr<Visual>> {
        v4l2::V4l2CameraOptions options;
        options.rate_hz = o.rate_hz;
        options.width = o.width;
        options.height = o.height;
        const std::string path = o.endpoint;
        const hal::Clock* clock = &p.core().clock();
        CaptureSettings settings;
        settings.fourcc = "MJPG";  // several YUYV cameras on one bus run out of USB bandwidth
        settings.sizes = {{o.width, o.height}};
        settings.fps = o.rate_hz;
        settings.buffer_size = 2;
        v4l2::FrameSourceFactory make = [path, settings, clock]() -> Expected<std::unique_ptr<FrameSource>> {
          return std::unique_ptr<FrameSource>(std::make_unique<OpenCvCaptureSource>(path, settings, *clock));
        };
        return std::make_unique<v4l2::V4l2Camera>(std::move(make), options, p);
      });
  using Thermal = hal::ThermalCamera;
  registry.add<Thermal>(
      "lepton-uvc",
      [](const hal::ThermalCameraOptions& o, Thermal::Publisher& p) -> Expected<std::unique_ptr<Thermal>> {
        const std::string serial = usbSerial(o.endpoint);
        const hal::Clock* clock = &p.core().clock();
        lepton::LeptonSourceFactory make = [serial, clock]() -> Expected<std::unique_ptr<lepton::LeptonSource>> {
          return lepton::makeLibuvcSource(serial, *clock);
        };
        return std::make_unique<lepton::LeptonCamera>("lepton-uvc", std::move(make), leptonOptions(o), p);
      });
  registry.add<Thermal>(
      "lepton-v4l2",
      [](const hal::ThermalCameraOptions& o, Thermal::Publisher& p) -> Expected<std::unique_ptr<Thermal>> {
        const std::string device = o.endpoint;
        const hal::Clock* clock = &p.core().clock();
        lepton::LeptonSourceFactory make = [device, clock]() -> Expected<std::unique_ptr<lepton::LeptonSource>> {
          return lepton::makeV4l2Source(device, *clock);
        };
        return std::make_unique<lepton::LeptonCamera>("lepton-v4l2", std::move(make), leptonOptions(o), p);
      });
  using Laser = hal::LaserScanner;
  registry.add<Laser>(
      "hokuyo-serial", [](const hal::LaserOptions& o, Laser::Publisher& p) -> Expected<std::unique_ptr<Laser>> {
        const std::string path = o.endpoint;
        const int baud = o.scip.baud;
        TransportFactory open = [path, baud]() -> Expected<std::unique_ptr<ByteTransport>> {
          auto t = openSerialPort(path, baud);
          if (!t) return fail(t.error());
          return std::unique_ptr<ByteTransport>(std::move(*t));
        };
        return std::make_unique<hokuyo::HokuyoLaser>("hokuyo-serial", std::move(open), scipOptions(o), p);
      });
  registry.add<Laser>("hokuyo-tcp",
                      [](const hal::LaserOptions& o, Laser::Publisher& p) -> Expected<std::unique_ptr<Laser>> {
                        const std::string endpoint = o.endpoint;
                        TransportFactory open = [endpoint]() -> Expected<std::unique_ptr<ByteTransport>> {
                          auto t = connectTcp(endpoint, std::chrono::seconds(1));
                          if (!t) return fail(t.error());
                          return std::unique_ptr<ByteTransport>(std::move(*t));
                        };
                        return std::make_unique<hokuyo::HokuyoLaser>("hokuyo-tcp", std::move(open), scipOptions(o), p);
                      });
  using Imu = hal::Imu;
  registry.add<Imu>("xsens-mti", [](const hal::ImuOptions& o, Imu::Publisher& p) -> Expected<std::unique_ptr<Imu>> {
    xsens::XsensOptions options;
    options.rate_hz = static_cast<int>(std::lround(o.rate_hz));
    options.baud = o.xsens.baud;
    options.magnetic_field_ut_per_unit = o.xsens.magnetic_field_ut_per_unit;
    const std::string path = o.endpoint;
    const int baud = o.xsens.baud;
    TransportFactory open = [path, baud]() -> Expected<std::unique_ptr<ByteTransport>> {
      auto t = openSerialPort(path, baud);
      if (!t) return fail(t.error());
      return std::unique_ptr<ByteTransport>(std::move(*t));
    };
    return std::make_unique<xsens::XsensImu>(std::move(open), options, p);
  });
  using Wheels = hal::WheelEncoders;
  registry.add<Wheels>(
      "canopen", [](const hal::WheelEncoderOptions& o, Wheels::Publisher& p) -> Expected<std::unique_ptr<Wheels>> {
        canopen::CanopenWheelOptions options;
        options.left_node = static_cast<std::uint8_t>(o.canopen.left_node);
        options.right_node = static_cast<std::uint8_t>(o.canopen.right_node);
        options.heartbeat_ms = static_cast<std::uint16_t>(o.canopen.heartbeat_ms);
        options.left_sign = o.canopen.left_sign;
        options.right_sign = o.canopen.right_sign;
        options.sync_rate_hz = o.rate_hz;
        const std::string interface = o.endpoint;
        canopen::CanChannelFactory open = [interface]() -> Expected<std::unique_ptr<CanChannel>> {
          auto c = openSocketCan(interface);
          if (!c) return fail(c.error());
          return std::unique_ptr<CanChannel>(std::move(*c));
        };
        return std::make_unique<canopen::CanopenWheels>(std::move(open), options, p);
      });
}

const KnownBackendNames& knownBackendNames() {
  static const KnownBackendNames names{
      {"sim", "replay", "hokuyo-serial", "hokuyo-tcp"},
      {"sim", "replay", "v4l2"},
      {"sim", "replay", "lepton-uvc", "lepton-v4l2"},
      {"sim", "replay", "xsens-mti"},
      {"sim", "replay", "canopen"},
  };
  return names;
}

bool isHardwareBackend(std::string_view backend) {
  return backend != "sim" && backend != "replay";
}

}  // namespace usard::drivers
