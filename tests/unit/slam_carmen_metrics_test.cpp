// The CARMEN log reader on the real raw snippet and on malformed lines, and
// the trajectory metrics on trajectories with known errors.

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>

#include "usard/core/slam/carmen_log.hpp"
#include "usard/core/slam/front_end.hpp"
#include "usard/core/slam/trajectory_metrics.hpp"
#include "usard/testing/files.hpp"

namespace usard::slam {
namespace {

const std::string kSnippet = usard::testing::sourcePath("../shared/data/carmen/raw-snippet.clf").string();

TEST(CarmenLog, ReadsTheRawSnippet) {
  const std::string text = usard::testing::readWholeFile(kSnippet);
  ASSERT_FALSE(text.empty()) << kSnippet;
  const auto log = parseCarmenLog(text, "raw-snippet.clf");
  ASSERT_TRUE(log.has_value()) << log.error().message;
  ASSERT_EQ(log->scans.size(), 3U);
  EXPECT_EQ(log->odometry.size(), 3U);
  EXPECT_EQ(log->params.at("simulator_num_readings"), "180");
  const CarmenLaserScan& s = log->scans.front();
  EXPECT_FALSE(s.rear);
  ASSERT_EQ(s.ranges_m.size(), 180U);
  EXPECT_FLOAT_EQ(s.ranges_m[0], 46.56F);
  EXPECT_FLOAT_EQ(s.ranges_m[2], 12.51F);
  EXPECT_NEAR(s.odometry.yaw, -1.570796, 1e-6);
  EXPECT_NEAR(log->odometry[1].time_s, 70.3097, 1e-6);
  EXPECT_FALSE(log->truncated_tail);
}

TEST(CarmenLog, MalformedLinesAreRejectedWithTheirLineNumber) {
  const std::string good = "ODOM 1 2 0.5 0 0 0 10.0 host 10.0\n";
  struct Case {
    std::string line;
    std::string says;
  };
  for (const Case& c :
       {Case{"FLASER 3 1 2 0 0 0 0 0 0 11 host 11", "need 14 fields"},
        Case{"FLASER 3 1 x 2 0 0 0 0 0 0 11 host 11", "not a number"},
        Case{"FLASER -2 0 0 0 0 0 0 11 host 11", "beam count"},
        Case{"FLASER 2 1 -3 0 0 0 0 0 0 11 host 11", "negative range"},
        Case{"ODOM 1 2 0.5 0 0 10.0 host 10.0", "needs 10 fields"},
        Case{"ODOM 1 2 nan 0 0 0 10.0 host 10.0", "not a number"}, Case{"PARAM lonely", "name and a value"}}) {
    const auto log = parseCarmenLog(good + c.line + "\n" + good, "test.log");
    ASSERT_FALSE(log.has_value()) << c.line;
    EXPECT_NE(log.error().message.find("test.log:2:"), std::string::npos) << log.error().message;
    EXPECT_NE(log.error().message.find(c.says), std::string::npos) << log.error().message;
  }
}

TEST(CarmenLog, ACutOffLastLineIsDroppedAndEverythingBeforeKept) {
  const std::string text =
      "# comment\n\nODOM 1 2 0.5 0 0 0 10.0 host 10.0\nFLASER 2 1.5 2.5 0 0 0 1 2 0.5 10.1 host 10.1\nFLASER 2 1.5";
  const auto log = parseCarmenLog(text, "cut.log");
  ASSERT_TRUE(log.has_value()) << log.error().message;
  EXPECT_TRUE(log->truncated_tail);
  ASSERT_EQ(log->scans.size(), 1U);
  EXPECT_EQ(log->odometry.size(), 1U);
  EXPECT_FLOAT_EQ(log->scans[0].ranges_m[1], 2.5F);
}

TEST(CarmenLog, OtherMessageTypesAreCountedNotFatal) {
  const auto log = parseCarmenLog("SYNC a\nNEFF 1 2 3\nRLASER 2 1 1 0 0 0 0 0 0 5 h 5\n", "x");
  ASSERT_TRUE(log.has_value());
  EXPECT_EQ(log->skipped.at("SYNC"), 1U);
  EXPECT_EQ(log->skipped.at("NEFF"), 1U);
  ASSERT_EQ(log->scans.size(), 1U);
  EXPECT_TRUE(log->scans[0].rear);
}

TEST(CarmenLog, BeamsFollowCarmensConvention) {
  // 181 and 361 beams: -90 to +90 degrees.
  const auto full = carmenBeamGeometry(181);
  EXPECT_NEAR(full.angle_min_rad, -std::numbers::pi / 2, 1e-12);
  EXPECT_NEAR(full.angle_increment_rad, std::numbers::pi / 180, 1e-12);
  // 180 and 360 beams: the same steps, one beam fewer, centred.
  const auto intel = carmenBeamGeometry(180);
  EXPECT_NEAR(intel.angle_increment_rad, std::numbers::pi / 180, 1e-12);
  EXPECT_NEAR(intel.angle_min_rad, -89.5 * std::numbers::pi / 180, 1e-12);
  EXPECT_NEAR(intel.angle_min_rad + 179 * intel.angle_increment_rad, 89.5 * std::numbers::pi / 180, 1e-12);
  const auto fr079 = carmenBeamGeometry(360);
  EXPECT_NEAR(fr079.angle_increment_rad, std::numbers::pi / 360, 1e-12);
  EXPECT_NEAR(fr079.angle_min_rad, -89.75 * std::numbers::pi / 180, 1e-12);
}

std::vector<Pose2D> loop(int n) {
  std::vector<Pose2D> p;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * std::numbers::pi * i / n;
    p.push_back({5 * std::cos(a), 5 * std::sin(a), normalizeAngle(a + std::numbers::pi / 2)});
  }
  return p;
}

TEST(TrajectoryMetrics, ARigidlyMovedCopyHasNoError) {
  const auto ref = loop(100);
  std::vector<Pose2D> est;
  const Pose2D t{3.0, -2.0, 0.7};
  for (const auto& p : ref) est.push_back(compose(t, p));
  const auto ate = absoluteTrajectoryError(est, ref);
  EXPECT_LT(ate.rmse_m, 1e-9);
  for (int k : {1, 10, 50}) {
    const auto rpe = relativePoseError(est, ref, k);
    EXPECT_EQ(rpe.pairs, static_cast<std::size_t>(100 - k));
    EXPECT_LT(rpe.translation_m.mean, 1e-9);
    EXPECT_LT(rpe.rotation_deg.mean, 1e-9);
  }
}

TEST(TrajectoryMetrics, KnownErrors) {
  const auto ref = loop(200);
  // 5 cm to the left of every pose, towards the centre: a circle of radius
  // 4.95 that no rigid motion moves onto the reference, RMSE 5 cm.
  std::vector<Pose2D> est;
  for (const auto& p : ref) est.push_back(compose(p, {0.0, 0.05, 0.0}));
  EXPECT_NEAR(absoluteTrajectoryError(est, ref).rmse_m, 0.05, 1e-6);
  // One step with a 0.1 m error and 2 degrees: K=1 sees it once.
  std::vector<Pose2D> jump = ref;
  const Pose2D error{0.1, 0.0, 2 * std::numbers::pi / 180};
  for (std::size_t i = 100; i < jump.size(); ++i)
    jump[i] = compose(compose(ref[100], error), between(ref[100], ref[i]));
  const auto rpe = relativePoseError(jump, ref, 1);
  EXPECT_NEAR(rpe.translation_m.max, 0.1, 1e-6);
  EXPECT_NEAR(rpe.rotation_deg.max, 2.0, 1e-6);
  EXPECT_NEAR(rpe.translation_m.mean, 0.1 / 199, 1e-6);
}

TEST(TrajectoryMetrics, TheWorstStretchIsWhereTheErrorIs) {
  std::vector<Pose2D> ref, est;
  for (int i = 0; i < 100; ++i) {
    ref.push_back({0.1 * i, 0.0, 0.0});
    // 1 cm everywhere, 30 cm over poses 40-49.
    est.push_back({0.1 * i, i >= 40 && i < 50 ? 0.3 : (i % 2 == 0 ? 0.01 : -0.01), 0.0});
  }
  const ErrorStretch w = worstStretch(est, ref, {}, 10);
  EXPECT_EQ(w.begin, 40U);
  EXPECT_EQ(w.end, 50U);
  EXPECT_NEAR(w.share, 0.9 / (0.9 + 90 * 1e-4), 1e-9);
  EXPECT_NEAR(w.rmse_elsewhere_m, 0.01, 1e-9);
  // An even error: the stretch holds its share of the poses.
  for (auto& p : est) p.y = 0.05;
  EXPECT_NEAR(worstStretch(est, ref, {}, 10).share, 0.1, 1e-9);
  // The fit's alignment is applied: a rotated copy has no error.
  std::vector<Pose2D> turned;
  const Pose2D a{1.0, -2.0, 0.5};
  for (const auto& p : ref)
    turned.push_back(compose(
        Pose2D{-a.x * std::cos(a.yaw) - a.y * std::sin(a.yaw), a.x * std::sin(a.yaw) - a.y * std::cos(a.yaw), -a.yaw},
        p));
  EXPECT_NEAR(worstStretch(turned, ref, a, 10).rmse_elsewhere_m, 0.0, 1e-9);
  EXPECT_EQ(worstStretch({}, {}, {}, 10).share, 0.0);
}

}  // namespace
}  // namespace usard::slam
