#pragma once

// One interface per sensor class. A backend (simulated, replayed or a real
// driver) implements one of them and publishes through that class's
// publisher. The backend for each device is picked at run time from the
// config by name (see BackendRegistry).

#include <stop_token>
#include <string>
#include <string_view>

#include "usard/core/error.hpp"
#include "usard/hal/messages.hpp"
#include "usard/hal/publisher.hpp"

namespace usard::hal {

/// Options every device has.
struct DeviceOptions {
  std::string backend;   ///< "sim", "replay" or a driver name
  std::string id;        ///< stable device id, e.g. "laser0"
  std::string endpoint;  ///< driver-specific: a device path, host:port or CAN interface
  double rate_hz{0};     ///< nominal sample rate
  std::size_t queue_capacity{32};
  /// A required device that cannot be opened at start stops the daemon
  /// from starting; any other one is retried with backoff while the rest
  /// runs without it (degraded, and reported in the status).
  bool required{false};
  /// The replay backend: endpoint is the recording (a ROS1 bag).
  struct Replay {
    /// Empty: the device's own topic in a usard recording, else the bag's
    /// only topic of the class's sensor_msgs type.
    std::string topic;
  } replay;
};

struct LaserOptions : DeviceOptions {
  int beams{1081};
  double fov_deg{270.0};
  double range_min_m{0.1};
  double range_max_m{30.0};
  double range_noise_m{0.01};
  /// Hokuyo SCIP 2.0 drivers (hokuyo-serial, hokuyo-tcp).
  struct Scip {
    std::string measurement{"MD"};  ///< MD, ME (with intensity) or MS
    int first_step{-1};             ///< -1: the sensor's AMIN
    int last_step{-1};              ///< -1: AMAX
    int cluster{1};
    int interval{0};
    int time_sync_round_trips{10};  ///< 0: no TM round trips
    bool reset_on_start{true};      ///< RS after QT (it also restarts the sensor clock)
    int baud{115200};               ///< serial only
  } scip;
};

struct VisualCameraOptions : DeviceOptions {
  int width{640};
  int height{480};
};

struct ThermalCameraOptions : DeviceOptions {
  int width{160};
  int height{120};
  double noise_celsius{0.1};
};

struct ImuOptions : DeviceOptions {
  double gyro_noise_rad_s{0.002};
  double accel_noise_m_s2{0.02};
  double attitude_noise_rad{0.002};
  double magnetic_noise_ut{0.5};
  /// Xsens MTi driver (xsens-mti).
  struct Xsens {
    int baud{921600};
    double magnetic_field_ut_per_unit{50.0};  ///< the MTi normalises the field to its calibration
  } xsens;
};

struct WheelEncoderOptions : DeviceOptions {
  double wheel_radius_m{0.1};
  double track_width_m{0.5};
  int ticks_per_revolution{4096};
  double slip_noise{0.01};  ///< simulated: relative standard deviation of each wheel's travel per sample
  /// CANopen drives (canopen); rate_hz is the SYNC rate.
  struct Canopen {
    int left_node{1};
    int right_node{2};
    int heartbeat_ms{100};
    int left_sign{1};    ///< -1 for a drive that counts backwards when the robot drives forwards
    int right_sign{-1};  ///< mirrored mounting
  } canopen;
};

/// What one step() of a device did.
enum class StepResult {
  kOk,        ///< keep going
  kFinished,  ///< the stream has ended (a simulated mission, a replayed log)
  kFailed,    ///< the device failed; the runner closes it and re-opens with backoff
};

/// Lifecycle every backend follows, driven by its own device thread:
/// open() once (and again after a failure), step() in a loop, close().
class Device {
 public:
  virtual ~Device() = default;
  Device() = default;
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  virtual std::string_view backendName() const noexcept = 0;
  /// Opens and configures the device. May allocate; not called in steady state.
  [[nodiscard]] virtual Status open() = 0;
  /// One cycle of work: waits at most about one sample period, publishes what
  /// arrived, and returns. Real-time: no exceptions, no allocation.
  [[nodiscard]] virtual StepResult step(const std::stop_token& stop) noexcept = 0;
  virtual void close() noexcept = 0;
};

class LaserScanner : public Device {
 public:
  using Options = LaserOptions;
  using Publisher = SensorPublisher<LaserScan>;
};

class VisualCamera : public Device {
 public:
  using Options = VisualCameraOptions;
  using Publisher = FramePublisher;
};

class ThermalCamera : public Device {
 public:
  using Options = ThermalCameraOptions;
  using Publisher = FramePublisher;
};

class Imu : public Device {
 public:
  using Options = ImuOptions;
  using Publisher = SensorPublisher<ImuSample>;
};

class WheelEncoders : public Device {
 public:
  using Options = WheelEncoderOptions;
  using Publisher = SensorPublisher<WheelEncoderSample>;
};

}  // namespace usard::hal
