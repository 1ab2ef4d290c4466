// The robot-state EKF: consistency (NEES in its 95% band over Monte-Carlo
// missions), gates that keep an outlier from moving the state, compass
// readings ignored near metal, and late measurements re-filtered in order.

#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <boost/math/distributions/chi_squared.hpp>

#include <cmath>
#include <memory>
#include <numbers>
#include <random>
#include <vector>

#include "usard/core/state/robot_state_ekf.hpp"
#include "usard/testing/sanitized.hpp"

namespace usard::state {
namespace {

constexpr double kDt = 0.01;  // IMU at 100 Hz

/// A simulated mission drawn from the filter's own process model: forward
/// speed and yaw rate as random walks, a slowly drifting gyro bias, small
/// roll and pitch from an uneven floor; sensors with known white noise.
struct Mission {
  explicit Mission(unsigned seed) : rng(seed) {}
  std::mt19937 rng;
  std::normal_distribution<double> n{0.0, 1.0};
  double x = 0, y = 0, yaw = 0.3, v = 0.4, w = 0.0, roll = 0, pitch = 0;
  Eigen::Vector3d bias{0.004, -0.003, 0.006};
};

struct Sigmas {
  double gyro = 0.01, attitude = 0.01, speed = 0.03, yaw_rate = 0.02, compass = 0.05;
  double slam_xy = 0.03, slam_yaw = 0.01;
};

/// Mean NEES of (x, y, yaw) over `runs` missions, sampled once a second.
std::vector<double> meanNees(int runs, double seconds) {
  const Sigmas s;
  const int samples = static_cast<int>(seconds);
  std::vector<double> nees(static_cast<std::size_t>(samples), 0.0);
  EkfOptions o;
  o.gyro_noise = s.gyro;
  for (int run = 0; run < runs; ++run) {
    Mission m(1000U + static_cast<unsigned>(run));
    auto ekf = std::make_unique<RobotStateEkf>(o);
    ekf->reset(0.0, m.x, m.y, m.yaw);
    const int steps = static_cast<int>(seconds / kDt);
    for (int k = 1; k <= steps; ++k) {
      const double t = k * kDt;
      // Truth: random-walk speed (vy = vz = 0) and yaw rate, bias walk. The
      // gyro is sampled at the start of each interval and held over it, as
      // the filter assumes: the truth turns at the previous sample's rate.
      const double w_held = m.w;
      m.v += o.velocity_walk * std::sqrt(kDt) * m.n(m.rng) * 0.2;
      m.w = std::clamp(m.w + 0.05 * m.n(m.rng), -0.6, 0.6);
      for (int i = 0; i < 3; ++i) m.bias[i] += o.gyro_bias_walk * std::sqrt(kDt) * m.n(m.rng);
      m.roll = 0.02 * std::sin(0.7 * t);
      m.pitch = 0.015 * std::sin(0.4 * t + 1.0);
      const double roll_rate = 0.014 * std::cos(0.7 * t), pitch_rate = 0.006 * std::cos(0.4 * t + 1.0);
      // Body rates that produce these Euler rates (small angles, exact
      // enough at 10 mrad), and the truth's integration with them.
      const Eigen::Vector3d body_rate{roll_rate, pitch_rate, m.w};
      m.yaw = std::remainder(m.yaw + w_held * kDt, 2 * std::numbers::pi);
      m.x += m.v * std::cos(m.yaw) * kDt;
      m.y += m.v * std::sin(m.yaw) * kDt;
      const Eigen::Vector3d gyro = body_rate + m.bias + s.gyro * Eigen::Vector3d(m.n(m.rng), m.n(m.rng), m.n(m.rng));
      ekf->addImu(t, gyro, m.roll + s.attitude * m.n(m.rng), m.pitch + s.attitude * m.n(m.rng), s.attitude);
      if (k % 2 == 0) {
        ekf->addWheels(t, m.v + s.speed * m.n(m.rng), m.w + s.yaw_rate * m.n(m.rng), s.speed, s.yaw_rate);
      }
      if (k % 10 == 0) ekf->addCompass(t, m.yaw + s.compass * m.n(m.rng), s.compass, 1.0);
      if (k % 10 == 5) {
        Eigen::Matrix3d c = Eigen::Matrix3d::Zero();
        c(0, 0) = c(1, 1) = s.slam_xy * s.slam_xy;
        c(2, 2) = s.slam_yaw * s.slam_yaw;
        ekf->addSlamPose(t, m.x + s.slam_xy * m.n(m.rng), m.y + s.slam_xy * m.n(m.rng), m.yaw + s.slam_yaw * m.n(m.rng),
                         c);
      }
      if (k % 100 == 0) {
        const auto& x = ekf->state();
        const Eigen::Vector3d e{x[kX] - m.x, x[kY] - m.y, std::remainder(x[kYaw] - m.yaw, 2 * std::numbers::pi)};
        Eigen::Matrix3d p;
        const int idx[3] = {kX, kY, kYaw};
        for (int i = 0; i < 3; ++i)
          for (int j = 0; j < 3; ++j) p(i, j) = ekf->covariance()(idx[i], idx[j]);
        nees[static_cast<std::size_t>(k / 100 - 1)] += e.dot(p.ldlt().solve(e)) / runs;
      }
    }
  }
  return nees;
}

TEST(RobotStateEkf, NeesStaysInItsNinetyFivePercentBand) {
  // 5 runs under a sanitizer (usard/testing/sanitized.hpp).
  constexpr int kRuns = usard::testing::kSanitizedBuild ? 5 : 20;
  const std::vector<double> nees = meanNees(kRuns, 60.0);
  // kRuns runs of a 3-dof NEES: the mean lies in [chi2(0.025, 3 kRuns),
  // chi2(0.975, 3 kRuns)] / kRuns for a consistent filter, 95% of the time
  // ([2.02, 4.17] with 20 runs).
  const boost::math::chi_squared chi2(3.0 * kRuns);
  const double lo = boost::math::quantile(chi2, 0.025) / kRuns;
  const double hi = boost::math::quantile(chi2, 0.975) / kRuns;
  int inside = 0;
  double mean = 0;
  for (double v : nees) {
    inside += v >= lo && v <= hi;
    mean += v / static_cast<double>(nees.size());
  }
  EXPECT_GE(inside, static_cast<int>(0.9 * static_cast<double>(nees.size())))
      << inside << " of " << nees.size() << " seconds in the band; mean NEES " << mean;
  EXPECT_NEAR(mean, 3.0, 0.6);
}

TEST(RobotStateEkf, AnOutlierIsGatedAndCounted) {
  RobotStateEkf ekf;
  ekf.reset(0.0, 1.0, 2.0, 0.5);
  Eigen::Matrix3d c = Eigen::Matrix3d::Identity() * 1e-4;
  for (int k = 1; k <= 50; ++k) {
    ekf.addImu(k * 0.01, Eigen::Vector3d::Zero(), 0.0, 0.0, 0.01);
    if (k % 10 == 0) ekf.addSlamPose(k * 0.01, 1.0, 2.0, 0.5, c);
  }
  const StateVector before = ekf.state();
  ekf.addSlamPose(0.51, 6.0, -3.0, 2.0, c);  // 7 m away
  EXPECT_EQ(ekf.counters(MeasurementKind::kSlamPose).gated, 1U);
  EXPECT_NEAR(ekf.state()[kX], before[kX], 0.01) << "the outlier did not move the filter";
  EXPECT_NEAR(ekf.state()[kYaw], before[kYaw], 0.01);
  ekf.addSlamPose(0.52, 1.01, 2.0, 0.5, c);
  EXPECT_EQ(ekf.counters(MeasurementKind::kSlamPose).applied, 6U);
}

TEST(RobotStateEkf, TheCompassIsIgnoredWhereTheFieldIsDisturbed) {
  RobotStateEkf ekf;
  ekf.reset(0.0, 0.0, 0.0, 0.0);
  ekf.addCompass(0.01, 0.02, 0.05, 1.4);  // 40% stronger field: metal nearby
  EXPECT_EQ(ekf.counters(MeasurementKind::kCompass).disturbed, 1U);
  EXPECT_EQ(ekf.counters(MeasurementKind::kCompass).applied, 0U);
  ekf.addCompass(0.02, 0.02, 0.05, 1.05);
  EXPECT_EQ(ekf.counters(MeasurementKind::kCompass).applied, 1U);
}

TEST(RobotStateEkf, WheelsAloneDeadReckonAStraightLine) {
  RobotStateEkf ekf;
  ekf.reset(0.0, 0.0, 0.0, std::numbers::pi / 2);
  for (int k = 1; k <= 200; ++k) {
    ekf.addImu(k * 0.01, Eigen::Vector3d::Zero(), 0.0, 0.0, 0.01);
    ekf.addWheels(k * 0.01, 0.5, 0.0, 0.01, 0.01);
  }
  EXPECT_NEAR(ekf.state()[kY], 1.0, 0.02) << "2 s at 0.5 m/s heading +y";
  EXPECT_NEAR(ekf.state()[kX], 0.0, 0.01);
  EXPECT_NEAR(ekf.state()[kVx], 0.5, 0.01);
  // With no heading reference, the heading's uncertainty grows, and with it
  // the cross-track one (x here) faster than the measured along-track one.
  EXPECT_GT(ekf.covariance()(kYaw, kYaw), 1e-4);
  EXPECT_GT(ekf.covariance()(kX, kX), ekf.covariance()(kY, kY));
}

TEST(RobotStateEkf, ALateMeasurementGivesTheSameResultAsOneInOrder) {
  const auto run = [](bool late) {
    auto ekf = std::make_unique<RobotStateEkf>();
    ekf->reset(0.0, 0.0, 0.0, 0.0);
    Eigen::Matrix3d c = Eigen::Matrix3d::Identity() * 4e-4;
    for (int k = 1; k <= 100; ++k) {
      const double t = k * 0.01;
      ekf->addImu(t, {0.0, 0.0, 0.1}, 0.0, 0.0, 0.01);
      if (k % 2 == 0) ekf->addWheels(t, 0.3, 0.1, 0.02, 0.02);
      if (!late && k == 50) ekf->addSlamPose(0.5, 0.16, 0.01, 0.06, c);
      if (late && k == 70) ekf->addSlamPose(0.5, 0.16, 0.01, 0.06, c);  // 200 ms late
    }
    return ekf;
  };
  const auto in_order = run(false);
  const auto late = run(true);
  EXPECT_EQ(late->counters(MeasurementKind::kSlamPose).refiltered, 1U);
  EXPECT_EQ(late->counters(MeasurementKind::kSlamPose).applied, 1U);
  EXPECT_TRUE(late->state().isApprox(in_order->state(), 1e-9)) << late->state().transpose() << "\n"
                                                               << in_order->state().transpose();
  EXPECT_TRUE(late->covariance().isApprox(in_order->covariance(), 1e-9));
  // Older than the history: dropped and counted.
  late->addSlamPose(-5.0, 0.0, 0.0, 0.0, Eigen::Matrix3d::Identity());
  EXPECT_EQ(late->counters(MeasurementKind::kSlamPose).too_late, 1U);
}

}  // namespace
}  // namespace usard::state
