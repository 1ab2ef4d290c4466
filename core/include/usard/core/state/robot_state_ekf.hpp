#pragma once

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <cstdint>

namespace usard::state {

/// Indices into the 16-element state: position in the map frame, roll,
/// pitch, yaw, body-frame linear velocity, body-frame angular rate, gyro
/// bias, and the compass's heading error (metal nearby bends the field).
enum StateIndex : int {
  kX = 0,
  kY,
  kZ,
  kRoll,
  kPitch,
  kYaw,
  kVx,
  kVy,
  kVz,
  kWx,
  kWy,
  kWz,
  kBx,
  kBy,
  kBz,
  kCompassBias,
  kStateSize
};
using StateVector = Eigen::Matrix<double, kStateSize, 1>;
using StateCovariance = Eigen::Matrix<double, kStateSize, kStateSize>;

struct EkfOptions {
  /// Gyro white noise per sample [rad/s] and bias random walk [rad/s/sqrt(s)].
  double gyro_noise{0.01};
  double gyro_bias_walk{0.0005};
  /// Linear velocity random walk [m/s/sqrt(s)]: how fast the robot may
  /// change speed between measurements.
  double velocity_walk{0.5};
  /// Measurements are kept this long so that a late one can be re-filtered.
  double history_s{1.0};
  /// A gyro reading drives the prediction for at most this long [s]. With
  /// no newer one (the IMU is off, its samples are corrupt, or fusion stopped
  /// trusting it), the angular rate becomes a state of its own, a random walk
  /// that the wheels' yaw rate measures, instead of the last reading held
  /// for ever.
  double gyro_timeout_s{0.1};
  /// That random walk [rad/s/sqrt(s)]: how fast the turn rate may change.
  double angular_rate_walk{2.0};
  /// Chi-square gates at 99% for 1, 2 and 3 degrees of freedom.
  std::array<double, 3> gate{6.63, 9.21, 11.34};
  /// Compass readings are not used while the field's magnitude is off the
  /// expected one by more than this fraction (metal nearby).
  double max_field_deviation{0.15};
  /// The compass's heading error as a first-order Gauss-Markov process: its
  /// standard deviation [rad] and correlation time [s]. Iron and steel
  /// nearby bend the field by a few degrees, and the error stays while the
  /// robot is near them; a filter that took each reading's error as
  /// independent would grow overconfident of its yaw. 0: white errors only.
  double compass_bias_sigma{0.0};
  double compass_bias_time_s{5.0};
  double initial_position_sigma{0.01};
  double initial_angle_sigma{0.01};  ///< roll and pitch
  double initial_yaw_sigma{0.01};
  double initial_velocity_sigma{0.1};
  double initial_bias_sigma{0.01};
};

enum class MeasurementKind : std::uint8_t { kImu, kWheels, kCompass, kSlamPose, kCount };

/// How each kind of measurement fared.
struct UpdateCounters {
  std::uint64_t applied{0};
  std::uint64_t gated{0};       ///< rejected by the chi-square gate
  std::uint64_t disturbed{0};   ///< compass only: the field was disturbed
  std::uint64_t refiltered{0};  ///< arrived late and was re-filtered in order
  std::uint64_t too_late{0};    ///< older than the history: dropped
};

/// The robot's 6-DOF state from IMU rates (prediction), IMU roll and pitch,
/// compass yaw, wheel velocities (robot_localization's convention: the body
/// velocity, with the lateral and vertical components measured as zero) and
/// the SLAM 2-D pose with its covariance. Measurements are applied in time
/// order; one that arrives late is re-filtered from a fixed history. Every
/// update has a chi-square gate. Fixed-size storage: nothing is allocated
/// after construction, and nothing throws.
class RobotStateEkf {
 public:
  explicit RobotStateEkf(const EkfOptions& options = {});

  /// Starts (or restarts) the filter at a time and a planar pose.
  void reset(double time_s, double x, double y, double yaw) noexcept;

  /// Gyro rates [rad/s] drive the prediction from this sample on; roll and
  /// pitch from the IMU's attitude filter update the state.
  void addImu(double time_s, const Eigen::Vector3d& gyro, double roll, double pitch, double attitude_sigma) noexcept;
  /// Wheel odometry as body velocities: forward speed and yaw rate.
  void addWheels(double time_s, double forward_speed, double yaw_rate, double speed_sigma,
                 double yaw_rate_sigma) noexcept;
  /// Compass heading with the field magnitude relative to the expected one.
  void addCompass(double time_s, double yaw, double sigma, double field_ratio) noexcept;
  /// The SLAM pose and its covariance over (x, y, yaw).
  void addSlamPose(double time_s, double x, double y, double yaw, const Eigen::Matrix3d& covariance) noexcept;
  /// Puts the planar pose at (x, y, yaw) with `covariance`, uncorrelated
  /// with the rest of the state, which is kept: for when the filter has
  /// rejected a run of good scan matches because a dead-reckoning input led
  /// it astray. Forgets the history (late measurements before it are
  /// dropped as too late).
  void reanchor(double time_s, double x, double y, double yaw, const Eigen::Matrix3d& covariance) noexcept;
  /// Whether the last prediction step ran on a gyro reading (false: on the
  /// angular-rate state, see gyro_timeout_s).
  [[nodiscard]] bool predictingFromGyro() const noexcept { return gyro_used_; }

  [[nodiscard]] double time() const noexcept { return time_; }
  [[nodiscard]] const StateVector& state() const noexcept { return x_; }
  [[nodiscard]] const StateCovariance& covariance() const noexcept { return p_; }
  [[nodiscard]] const UpdateCounters& counters(MeasurementKind kind) const noexcept {
    return counters_[static_cast<std::size_t>(kind)];
  }

 private:
  struct Measurement {
    MeasurementKind kind{MeasurementKind::kImu};
    double time_s{0.0};
    std::array<double, 6> values{};
    Eigen::Matrix3d covariance{Eigen::Matrix3d::Zero()};
    // The filter right after this measurement, for re-filtering.
    StateVector x_after{StateVector::Zero()};
    StateCovariance p_after{StateCovariance::Zero()};
    Eigen::Vector3d gyro_after{Eigen::Vector3d::Zero()};
    double gyro_time_after{-1e300};
  };
  static constexpr std::size_t kHistory = 256;

  void add(const Measurement& m) noexcept;
  void apply(Measurement& m, bool count) noexcept;
  void predictTo(double time_s) noexcept;
  /// z[i] measures x[indices[i]] (plus x[also[i]] where also is given and
  /// also[i] >= 0).
  bool update(MeasurementKind kind, const double* z, const int* indices, int rows, const Eigen::Matrix3d& r,
              const int* also = nullptr) noexcept;

  EkfOptions options_;
  StateVector x_{StateVector::Zero()};
  StateCovariance p_{StateCovariance::Identity()};
  Eigen::Vector3d gyro_{Eigen::Vector3d::Zero()};
  double gyro_time_{-1e300};  ///< when gyro_ was read; none yet: far past
  bool gyro_used_{false};
  double time_{0.0};
  bool started_{false};
  // Applied measurements in time order, oldest first, in a ring.
  [[nodiscard]] Measurement& entry(std::size_t i) noexcept { return history_[(history_head_ + i) % kHistory]; }
  void dropOldest() noexcept;
  /// Empties the history; the state now is the one to re-filter from.
  void restartHistory() noexcept;
  std::array<Measurement, kHistory> history_{};
  std::size_t history_head_{0};
  std::size_t history_size_{0};
  std::array<UpdateCounters, static_cast<std::size_t>(MeasurementKind::kCount)> counters_{};
  // The state at reset, for re-filtering from before the first measurement.
  StateVector x_start_{StateVector::Zero()};
  StateCovariance p_start_{StateCovariance::Identity()};
  Eigen::Vector3d gyro_start_{Eigen::Vector3d::Zero()};
  double gyro_time_start_{-1e300};
  double time_start_{0.0};
  /// False once the history has dropped entries: the start state is stale.
  bool start_valid_{true};
  bool counting_{true};
};

}  // namespace usard::state
