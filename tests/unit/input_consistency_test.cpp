#include <gtest/gtest.h>

#include <cmath>

#include "usard/core/state/input_consistency.hpp"
#include "usard/core/state/robot_state_ekf.hpp"

namespace usard::state {
namespace {

/// Feeds `seconds` of 25 ms scan intervals: the robot turns at `turn`
/// rad/s and drives at `speed` m/s; the gyro and the wheels report `gyro`
/// and `wheel_turn` / `wheel_speed` (nullopt: silent).
void drive(InputConsistency& c, double seconds, double turn, double speed, std::optional<double> gyro,
           std::optional<double> wheel_turn, std::optional<double> wheel_speed) {
  constexpr double kStepS = 0.025;
  for (double t = 0; t < seconds; t += kStepS) {
    c.addInterval(kStepS, turn * kStepS, speed * kStepS, gyro ? std::optional<double>(*gyro * kStepS) : std::nullopt,
                  wheel_turn ? std::optional<double>(*wheel_turn * kStepS) : std::nullopt,
                  wheel_speed ? std::optional<double>(*wheel_speed * kStepS) : std::nullopt);
  }
}

TEST(InputConsistency, AgreeingInputsStayTrusted) {
  InputConsistency c;
  drive(c, 10.0, 0.4, 0.5, 0.42, 0.38, 0.52);
  for (auto i : {MotionInput::kGyro, MotionInput::kWheels, MotionInput::kLaser}) {
    EXPECT_FALSE(c.suspect(i)) << toString(i);
    EXPECT_EQ(c.suspicions(i), 0U);
  }
}

TEST(InputConsistency, AGyroThatReadsAConstantWhileScansAndWheelsTurnIsSuspectAndComesBack) {
  InputConsistency c;
  drive(c, 2.0, 0.5, 0.4, 0.5, 0.5, 0.4);
  // Stuck at 0.5 rad/s while the robot now drives straight.
  drive(c, 1.5, 0.0, 0.4, 0.5, 0.0, 0.4);
  EXPECT_TRUE(c.suspect(MotionInput::kGyro));
  EXPECT_NE(c.reason(MotionInput::kGyro).find("turn rate"), std::string_view::npos);
  EXPECT_FALSE(c.suspect(MotionInput::kWheels));
  EXPECT_FALSE(c.suspect(MotionInput::kLaser));
  // Fixed: trusted again after three windows of agreement, not before.
  drive(c, 1.0, 0.0, 0.4, 0.0, 0.0, 0.4);
  EXPECT_TRUE(c.suspect(MotionInput::kGyro));
  drive(c, 1.0, 0.0, 0.4, 0.0, 0.0, 0.4);
  EXPECT_FALSE(c.suspect(MotionInput::kGyro));
  EXPECT_EQ(c.suspicions(MotionInput::kGyro), 1U);
}

TEST(InputConsistency, WheelsThatSlipOrStickAreSuspect) {
  InputConsistency slipping;
  drive(slipping, 2.0, 0.0, 0.3, 0.0, 0.0, 0.9);  // they spin three times too far
  EXPECT_TRUE(slipping.suspect(MotionInput::kWheels));
  EXPECT_NE(slipping.reason(MotionInput::kWheels).find("distance"), std::string_view::npos);
  InputConsistency stuck;
  drive(stuck, 2.0, 0.3, 0.5, 0.3, 0.0, 0.0);  // no ticks while the robot turns and drives
  EXPECT_TRUE(stuck.suspect(MotionInput::kWheels));
  EXPECT_FALSE(stuck.suspect(MotionInput::kGyro));
}

TEST(InputConsistency, ScansThatDisagreeWithGyroAndWheelsTogetherAreTheSuspect) {
  InputConsistency c;
  drive(c, 2.0, 0.6, 0.4, 0.0, 0.0, 0.4);  // scans turn, gyro and wheels agree they do not
  EXPECT_TRUE(c.suspect(MotionInput::kLaser));
  EXPECT_FALSE(c.suspect(MotionInput::kGyro));
  EXPECT_FALSE(c.suspect(MotionInput::kWheels));
}

TEST(InputConsistency, ASilentInputIsNoEvidenceAndGapsRestartTheWindow) {
  InputConsistency c;
  drive(c, 3.0, 0.5, 0.4, std::nullopt, 0.5, 0.4);  // no IMU samples
  EXPECT_FALSE(c.suspect(MotionInput::kGyro));
  // A gap between scans says nothing of the motion over it.
  c.addInterval(5.0, 1.0, 2.0, 0.0, 0.0, 0.0);
  EXPECT_FALSE(c.suspect(MotionInput::kGyro));
}

TEST(InputConsistency, SamplesRepeatedBitForBitAreStuckAtOnceAndFreeWhenTheyChange) {
  InputConsistency c;
  for (int i = 0; i < 9; ++i) c.noteIdentical(MotionInput::kLaser, true);
  EXPECT_FALSE(c.suspect(MotionInput::kLaser));
  c.noteIdentical(MotionInput::kLaser, true);
  EXPECT_TRUE(c.suspect(MotionInput::kLaser));
  EXPECT_NE(c.reason(MotionInput::kLaser).find("stuck"), std::string_view::npos);
  c.noteIdentical(MotionInput::kLaser, false);
  EXPECT_FALSE(c.suspect(MotionInput::kLaser));
}

TEST(RobotStateEkf, WithoutGyroReadingsTheTurnRateIsAStateTheWheelsMeasure) {
  // The old filter held the last gyro reading for ever: an IMU that went
  // silent while turning kept the heading turning.
  RobotStateEkf ekf;
  ekf.reset(0.0, 0.0, 0.0, 0.0);
  double t = 0.0;
  for (; t < 1.0; t += 0.01) {
    ekf.addImu(t, {0.0, 0.0, 0.5}, 0.0, 0.0, 0.01);
    ekf.addWheels(t, 0.3, 0.5, 0.05, 0.05);
  }
  EXPECT_TRUE(ekf.predictingFromGyro());
  const double yaw_at_silence = ekf.state()[kYaw];
  // The IMU stops; the robot stops turning, and the wheels say so.
  for (; t < 4.0; t += 0.02) ekf.addWheels(t, 0.3, 0.0, 0.05, 0.05);
  EXPECT_FALSE(ekf.predictingFromGyro());
  EXPECT_NEAR(ekf.state()[kWz], 0.0, 0.05);
  EXPECT_LT(std::fabs(ekf.state()[kYaw] - yaw_at_silence), 0.15) << "the heading must not keep turning at 0.5 rad/s";
}

TEST(RobotStateEkf, ReanchorPutsThePoseOnTheMatchAndKeepsTheRest) {
  RobotStateEkf ekf;
  ekf.reset(0.0, 0.0, 0.0, 0.0);
  for (double t = 0.0; t < 1.0; t += 0.01) ekf.addWheels(t, 0.5, 0.0, 0.05, 0.05);
  const double speed = ekf.state()[kVx];
  Eigen::Matrix3d c = Eigen::Matrix3d::Identity() * 1e-4;
  ekf.reanchor(1.0, 2.0, -1.0, 0.5, c);
  EXPECT_DOUBLE_EQ(ekf.state()[kX], 2.0);
  EXPECT_DOUBLE_EQ(ekf.state()[kY], -1.0);
  EXPECT_DOUBLE_EQ(ekf.state()[kYaw], 0.5);
  EXPECT_NEAR(ekf.state()[kVx], speed, 1e-9);
  EXPECT_DOUBLE_EQ(ekf.covariance()(kX, kX), 1e-4);
  EXPECT_DOUBLE_EQ(ekf.covariance()(kX, kVx), 0.0);
  // A SLAM pose next to the anchor is taken, not gated.
  ekf.addSlamPose(1.02, 2.01, -1.0, 0.5, c);
  EXPECT_EQ(ekf.counters(MeasurementKind::kSlamPose).gated, 0U);
}

}  // namespace
}  // namespace usard::state
