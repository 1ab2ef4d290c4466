// The robot-state EKF on the simulator's own streams: the shipped config's
// IMU (gyro, attitude, magnetometer) and CAN wheel encoders on the office-loop
// scenario, through the sim backends and the fusion thread, as the daemon runs
// them. No laser: dead reckoning with the compass, so the covariance must grow
// as fast as the error does. NEES over Monte-Carlo runs (different seeds) must
// stay in its 95% band.

#include <gtest/gtest.h>

#include <Eigen/Cholesky>

#include <boost/math/distributions/chi_squared.hpp>

#include <cmath>
#include <memory>
#include <numbers>
#include <thread>
#include <vector>

#include "usard/core/slam/front_end.hpp"
#include "usard/daemon/config.hpp"
#include "usard/daemon/fusion.hpp"
#include "usard/hal/sim/sim_backends.hpp"
#include "usard/hal/sim/sim_world.hpp"
#include "usard/testing/files.hpp"
#include "usard/testing/sanitized.hpp"

namespace usard::daemon {
namespace {

struct Streams {
  hal::Doorbell bell;
  hal::SensorStream<hal::WheelEncoderSample> wheels{8192, bell};
  hal::SensorStream<hal::ImuSample> imu{16384, bell};
  hal::SensorStream<hal::LaserScan> laser{4, bell};
  hal::SensorStream<hal::DetectionBatch> detections{4, bell};
};

template <typename Iface, typename Msg, typename Options>
void runDevice(hal::BackendRegistry& registry, const Options& options, hal::SensorStream<Msg>& stream,
               hal::Clock& clock) {
  hal::DeviceHealth health;
  hal::SensorPublisher<Msg> pub(hal::DeviceId::fromString(options.id), stream, health, clock, options.rate_hz);
  auto device = registry.create<Iface>(options, pub);
  ASSERT_TRUE(device.has_value());
  ASSERT_TRUE((*device)->open().has_value());
  std::stop_source stop;
  for (int guard = 0; guard < 1'000'000; ++guard) {
    if ((*device)->step(stop.get_token()) == hal::StepResult::kFinished) break;
  }
  ASSERT_TRUE(stream.progress.finished());
  EXPECT_EQ(health.overflows.load(), 0U);
}

/// One mission: the trajectory (pose and covariance at 1 Hz) and the truth
/// in the frame the fusion starts in (the robot's first pose).
struct Mission {
  std::vector<TrajectoryPoint> estimate;
  std::vector<Pose2D> truth;
};

Mission runMission(const DaemonConfig& config, const std::shared_ptr<const hal::sim::SimWorld>& world,
                   std::uint64_t seed, double seconds) {
  hal::sim::SimContext ctx;
  ctx.world = world;
  ctx.seed = seed;
  ctx.mission_end = TimePoint{} + durationFromSeconds(seconds);
  hal::BackendRegistry registry;
  hal::sim::registerSimBackends(registry, ctx);
  hal::SimClock clock(0.0);
  auto streams = std::make_unique<Streams>();
  runDevice<hal::WheelEncoders>(registry, config.wheel_encoders, streams->wheels, clock);
  runDevice<hal::Imu>(registry, config.imu, streams->imu, clock);
  streams->laser.progress.finish();
  streams->detections.progress.finish();

  SharedSnapshots<FusionSnapshot> snapshots{FusionSnapshot::reserved()};
  TrajectoryLog trajectory(static_cast<std::size_t>(seconds) + 8);
  DaemonConfig c = config;
  c.outputs.trajectory_rate_hz = 1.0;
  auto fusion = std::make_unique<Fusion>(
      c, clock, FusionInputs{streams->wheels, streams->imu, streams->laser, streams->detections}, streams->bell,
      snapshots, trajectory);
  {
    std::jthread t([&](const std::stop_token& st) { fusion->run(st); });
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
    while (!fusion->missionComplete() && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    EXPECT_TRUE(fusion->missionComplete());
  }
  Mission m;
  if (trajectory.size() == 0) return m;
  // The filter starts at the first sample, at the origin of its frame.
  const Pose2D start = world->robotAt(trajectory[0].time).pose;
  for (std::size_t i = 0; i < trajectory.size(); ++i) {
    m.estimate.push_back(trajectory[i]);
    m.truth.push_back(slam::between(start, world->robotAt(trajectory[i].time).pose));
  }
  return m;
}

TEST(FusionNees, DeadReckoningOnTheSimulatorsStreamsStaysInItsNinetyFivePercentBand) {
  auto config = loadConfigFile(usard::testing::sourcePath("config/sim.yaml").string());
  ASSERT_TRUE(config.has_value());
  ASSERT_NE(config->simulation.scenario_file, nullptr);
  constexpr double kSeconds = 60.0;
  auto world = hal::sim::SimWorld::fromScenario(*config->simulation.scenario_file, durationFromSeconds(kSeconds + 1));
  ASSERT_TRUE(world.has_value()) << world.error().message;
  const auto shared = std::make_shared<const hal::sim::SimWorld>(std::move(*world));

  // 4 runs under a sanitizer, where one takes 2.5 s (usard/testing/sanitized.hpp).
  constexpr int kRuns = usard::testing::kSanitizedBuild ? 4 : 16;
  std::vector<double> mean_nees;
  std::vector<double> rms_error;
  for (int run = 0; run < kRuns; ++run) {
    const Mission m = runMission(*config, shared, 100U + static_cast<std::uint64_t>(run), kSeconds);
    ASSERT_GE(m.estimate.size(), static_cast<std::size_t>(kSeconds) - 1);
    if (mean_nees.empty()) {
      mean_nees.assign(m.estimate.size(), 0.0);
      rms_error.assign(m.estimate.size(), 0.0);
    }
    for (std::size_t i = 1; i < mean_nees.size() && i < m.estimate.size(); ++i) {
      const Pose2D& x = m.estimate[i].pose;
      const Eigen::Vector3d e{x.x - m.truth[i].x, x.y - m.truth[i].y, normalizeAngle(x.yaw - m.truth[i].yaw)};
      mean_nees[i] += e.dot(m.estimate[i].covariance.ldlt().solve(e)) / kRuns;
      rms_error[i] += e.head<2>().squaredNorm() / kRuns;
    }
  }
  // kRuns runs of a 3-dof NEES: the mean lies in chi2(3 kRuns)/kRuns with 95%.
  const boost::math::chi_squared chi2(3.0 * kRuns);
  const double low = boost::math::quantile(chi2, 0.025) / kRuns;
  const double high = boost::math::quantile(chi2, 0.975) / kRuns;
  int inside = 0, above = 0, samples = 0;
  double overall = 0.0;
  for (std::size_t i = 1; i < mean_nees.size(); ++i) {
    ++samples;
    overall += mean_nees[i];
    if (mean_nees[i] >= low && mean_nees[i] <= high) ++inside;
    if (mean_nees[i] > high) ++above;
  }
  overall /= samples;
  std::string trace;
  for (std::size_t i = 5; i < mean_nees.size(); i += 5)
    trace += fmt::format(" t={}s NEES {:.2f} error {:.3f} m;", i, mean_nees[i], std::sqrt(rms_error[i]));
  const std::string summary = fmt::format("{} of {} seconds in [{:.2f}, {:.2f}], {} above; mean {:.2f};{}", inside,
                                          samples, low, high, above, overall, trace);
  // Over the mission the filter is consistent: its mean NEES lies in the band.
  EXPECT_GT(overall, low) << summary;
  EXPECT_LT(overall, high) << summary;
  // Overconfidence is the dangerous side (a gate then rejects good
  // measurements): by chance the band is left above about one second in
  // forty. The first 14 s (a straight corridor) are conservative, below the
  // band: the wheels' yaw-rate noise is taken as white, and the simulated
  // encoders' errors are mostly quantisation, which does not accumulate.
  EXPECT_LE(above, samples / 10) << summary;
  EXPECT_GE(inside, samples * 2 / 3) << summary;
  // Consistent without being vague: dead reckoning with the compass stays
  // within 0.3 m after 60 s (0.51 m before the compass's offset was learnt
  // over a second and its error modelled).
  EXPECT_LT(std::sqrt(rms_error.back()), 0.3) << summary;
  std::printf("%s\n", summary.c_str());
}

}  // namespace
}  // namespace usard::daemon
