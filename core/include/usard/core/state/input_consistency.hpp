#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string_view>

namespace usard::state {

/// The inputs the robot's motion comes from, each checked against the others.
enum class MotionInput : std::uint8_t { kGyro, kWheels, kLaser, kCount };
inline constexpr std::size_t kMotionInputs = static_cast<std::size_t>(MotionInput::kCount);
[[nodiscard]] std::string_view toString(MotionInput input) noexcept;

struct ConsistencyOptions {
  /// Motion is compared over windows of at least this much time [s].
  double window_s{0.5};
  /// Two inputs disagree on the turn rate by more than this [rad/s] ...
  double max_yaw_rate_error{0.15};
  /// ... or on the speed by more than this [m/s] plus speed_error_fraction
  /// of the scans' speed (wheels slip most when they go fast).
  double max_speed_error{0.15};
  double speed_error_fraction{0.25};
  /// Consecutive windows of disagreement before an input is suspect, and of
  /// agreement before it is trusted again.
  int windows_to_suspect{2};
  int windows_to_clear{3};
  /// Exactly equal samples in a row that make a sensor "stuck": real IMUs
  /// and lasers always show noise in their last bits.
  std::uint32_t identical_samples_stuck{10};
};

/// Checks the gyro, the wheels and the laser's scan matches against each
/// other, as a vote: when two agree on the turn rate and the third does not,
/// the third is suspect; wheels whose distance disagrees with the scans'
/// slip (or are stuck). A laser that repeats itself, or an IMU, is suspect
/// at once (noteIdentical). A suspect input is trusted again after
/// windows_to_clear windows of agreement. No allocation; no I/O.
class InputConsistency {
 public:
  explicit InputConsistency(const ConsistencyOptions& options = {});

  /// The motion between two scans that both matched well: the scans'
  /// change of heading and distance, and what the gyro and the wheels said
  /// over the same interval (nullopt: that input sent nothing in it).
  void addInterval(double dt_s, double scan_dyaw, double scan_distance, std::optional<double> gyro_dyaw,
                   std::optional<double> wheel_dyaw, std::optional<double> wheel_distance) noexcept;
  /// A sample that is bit for bit the one before (`identical`) or not.
  void noteIdentical(MotionInput input, bool identical) noexcept;
  /// Forget the window in progress (a gap in the scans, a re-anchored filter).
  void restartWindow() noexcept;

  [[nodiscard]] bool suspect(MotionInput input) const noexcept { return state(input).suspect; }
  /// Why, in words (empty when trusted).
  [[nodiscard]] std::string_view reason(MotionInput input) const noexcept;
  /// How often each input became suspect.
  [[nodiscard]] std::uint64_t suspicions(MotionInput input) const noexcept { return state(input).suspicions; }

 private:
  enum class Why : std::uint8_t { kNone, kStuck, kYawAgainstOthers, kDistanceAgainstScans };
  struct InputState {
    bool suspect{false};
    Why why{Why::kNone};
    bool stuck{false};
    std::uint32_t identical_run{0};
    int bad_windows{0};
    int good_windows{0};
    std::uint64_t suspicions{0};
  };
  struct Window {
    double dt{0}, scan_dyaw{0}, scan_distance{0};
    double gyro_dyaw{0}, wheel_dyaw{0}, wheel_distance{0};
    bool gyro_missing{false}, wheels_missing{false};
  };

  void evaluate() noexcept;
  void vote(MotionInput input, std::optional<bool> disagrees, Why why) noexcept;
  [[nodiscard]] const InputState& state(MotionInput i) const noexcept { return inputs_[static_cast<std::size_t>(i)]; }
  [[nodiscard]] InputState& state(MotionInput i) noexcept { return inputs_[static_cast<std::size_t>(i)]; }

  ConsistencyOptions options_;
  std::array<InputState, kMotionInputs> inputs_{};
  Window window_{};
};

}  // namespace usard::state
