#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <vector>

#include "usard/core/worldmodel/hypothesis_builder.hpp"

namespace usard::worldmodel {
namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

struct Rig {
  CameraModel camera = CameraModel::fromHorizontalFov(640, 480, 65 * kDeg);
  SensorMount camera_mount{0.15, 0.0, 0.62, 0.0, 5 * kDeg, 0.0};
  SensorMount laser_mount{0.2, 0.0, 0.18, 0.0, 0.0, 0.0};
  std::vector<float> ranges;
  LaserScanView scan;

  /// A board facing the robot at x = board_x, across y in [y0, y1], from
  /// z0 to z1; a wall 6 m ahead behind it.
  ImageBox board(double board_x, double y0, double y1, double z0, double z1) {
    ranges.assign(1081, 0.0F);
    scan.angle_min_rad = -135 * kDeg;
    scan.angle_increment_rad = 0.25 * kDeg;
    scan.range_min_m = 0.05;
    scan.range_max_m = 30;
    scan.mount = laser_mount;
    for (std::size_t i = 0; i < ranges.size(); ++i) {
      const double a = scan.angle_min_rad + static_cast<double>(i) * scan.angle_increment_rad;
      const double c = std::cos(a);
      const double s = std::sin(a);
      double r = c > 0.05 ? (6.0 - laser_mount.x_m) / c : 30.0;
      if (z0 <= laser_mount.z_m && laser_mount.z_m <= z1 && c > 0.05) {
        const double t = (board_x - laser_mount.x_m) / c;
        const double y = t * s;
        if (y >= y0 && y <= y1) r = std::min(r, t);
      }
      ranges[i] = static_cast<float>(r);
    }
    scan.ranges = ranges;
    // The box around the board's corners, as the camera sees them.
    const Eigen::Matrix3d m = camera_mount.rotation();
    double u0 = 1e9, u1 = -1e9, v0 = 1e9, v1 = -1e9;
    for (double y : {y0, y1}) {
      for (double z : {z0, z1}) {
        const Eigen::Vector3d p_cam = m.transpose() * (Eigen::Vector3d(board_x, y, z) - camera_mount.translation());
        const auto px = camera.pixel(p_cam);
        EXPECT_TRUE(px);
        u0 = std::min(u0, px->x());
        u1 = std::max(u1, px->x());
        v0 = std::min(v0, px->y());
        v1 = std::max(v1, px->y());
      }
    }
    return {u0, v0, u1 - u0, v1 - v0, 0.5 * (u0 + u1), 0.5 * (v0 + v1)};
  }
};

HypothesisOptions personOptions() {
  HypothesisOptions o;
  o.box_height_m = 1.7;
  return o;
}

TEST(HypothesisBuilder, TheLaserGivesTheDistanceOfAPersonItsPlaneCrosses) {
  Rig rig;
  const ImageBox box = rig.board(3.2, 0.15, 0.65, 0.0, 1.7);
  const BuiltHypothesis b = buildHypothesis(box, rig.camera, rig.camera_mount, &rig.scan, {}, personOptions());
  ASSERT_EQ(b.hypothesis.distance_source, DistanceSource::kLaser);
  EXPECT_GE(b.laser_beams, 3);
  // The box's centre ray meets the board at about 3.2 - 0.15 m ahead of the camera.
  const Eigen::Vector3d centre =
      rig.camera_mount.rotation().transpose() * (Eigen::Vector3d(3.2, 0.4, 0.85) - rig.camera_mount.translation());
  EXPECT_NEAR(b.hypothesis.z[kDistance], centre.norm(), 0.06);
  EXPECT_NEAR(b.hypothesis.z[kBearing], std::atan2(centre.y(), centre.x()), 0.01);
  EXPECT_NEAR(b.hypothesis.z[kElevation], std::atan2(centre.z(), centre.head<2>().norm()), 0.01);
  EXPECT_DOUBLE_EQ(b.hypothesis.covariance(0, 0), 0.01);
}

TEST(HypothesisBuilder, WithoutTheLaserTheBoxHeightPriorAndWithNeitherBearingOnly) {
  Rig rig;
  const ImageBox box = rig.board(3.2, 0.15, 0.65, 0.0, 1.7);
  const BuiltHypothesis prior = buildHypothesis(box, rig.camera, rig.camera_mount, nullptr, {}, personOptions());
  ASSERT_EQ(prior.hypothesis.distance_source, DistanceSource::kBoxPrior);
  EXPECT_NEAR(prior.hypothesis.z[kDistance], 3.2, 0.35);
  EXPECT_NEAR(std::sqrt(prior.hypothesis.covariance(0, 0)), 0.3 * prior.hypothesis.z[kDistance], 1e-9);
  HypothesisOptions blob;  // a thermal blob: no size prior
  const BuiltHypothesis none = buildHypothesis(box, rig.camera, rig.camera_mount, nullptr, {}, blob);
  EXPECT_EQ(none.hypothesis.distance_source, DistanceSource::kNone);
}

TEST(HypothesisBuilder, AVictimLyingUnderTheScanPlaneIsNotGivenTheWallsDistance) {
  Rig rig;
  // 0.12 m high, under the laser at 0.18 m: the beams in its span see the wall.
  const ImageBox box = rig.board(2.5, -0.4, 0.4, 0.0, 0.12);
  const BuiltHypothesis b = buildHypothesis(box, rig.camera, rig.camera_mount, &rig.scan, {}, personOptions());
  EXPECT_NE(b.hypothesis.distance_source, DistanceSource::kLaser);
}

TEST(HypothesisBuilder, TheScanIsMovedToTheFramesPose) {
  Rig rig;
  const ImageBox box = rig.board(3.2, 0.15, 0.65, 0.0, 1.7);
  // The frame was taken 0.3 m further on than the scan: the board the scan
  // shows 3.2 m ahead is 2.9 m ahead of the camera's robot pose.
  const BuiltHypothesis moved =
      buildHypothesis(box, rig.camera, rig.camera_mount, &rig.scan, {0.3, 0.0, 0.0}, personOptions());
  const BuiltHypothesis still = buildHypothesis(box, rig.camera, rig.camera_mount, &rig.scan, {}, personOptions());
  ASSERT_EQ(moved.hypothesis.distance_source, DistanceSource::kLaser);
  EXPECT_NEAR(still.hypothesis.z[kDistance] - moved.hypothesis.z[kDistance], 0.3, 0.05);
}

TEST(HypothesisBuilder, ThinLegsInFrontOfAWallGiveTheLegsDistanceNotTheWalls) {
  Rig rig;
  // A person's box 3 m ahead; at the laser's height only two legs, each
  // 4 beams wide, between which and beside which the beams reach the wall.
  const ImageBox box = rig.board(3.0, -0.25, 0.25, 0.0, 1.7);
  for (std::size_t i = 0; i < rig.ranges.size(); ++i) {
    const double a = rig.scan.angle_min_rad + static_cast<double>(i) * rig.scan.angle_increment_rad;
    const double y = 3.0 * std::tan(a);
    if (std::abs(y) <= 0.25) {
      const bool leg = std::abs(y - 0.12) < 0.05 || std::abs(y + 0.12) < 0.05;
      rig.ranges[i] = leg ? static_cast<float>((3.0 - rig.laser_mount.x_m) / std::cos(a))
                          : static_cast<float>((6.0 - rig.laser_mount.x_m) / std::cos(a));
    }
  }
  const BuiltHypothesis b = buildHypothesis(box, rig.camera, rig.camera_mount, &rig.scan, {}, personOptions());
  ASSERT_EQ(b.hypothesis.distance_source, DistanceSource::kLaser);
  EXPECT_NEAR(b.laser_range_m, 2.8, 0.05) << "the nearest surface enough beams hit";
}

TEST(HypothesisBuilder, ALaserDistanceFarFromTheBoxPriorIsNotTheObjects) {
  Rig rig;
  // A full-body box of a 1.7 m person 3 m away, but the laser sees only the
  // wall 6 m away in its span (the person's legs hidden): 3 sigma off the prior.
  const ImageBox box = rig.board(3.0, -0.25, 0.25, 0.0, 1.7);
  for (std::size_t i = 0; i < rig.ranges.size(); ++i) {
    const double a = rig.scan.angle_min_rad + static_cast<double>(i) * rig.scan.angle_increment_rad;
    if (std::cos(a) > 0.05) rig.ranges[i] = static_cast<float>((6.0 - rig.laser_mount.x_m) / std::cos(a));
  }
  const BuiltHypothesis b = buildHypothesis(box, rig.camera, rig.camera_mount, &rig.scan, {}, personOptions());
  EXPECT_EQ(b.hypothesis.distance_source, DistanceSource::kBoxPrior);
}

TEST(HypothesisBuilder, TheAngularNoiseGrowsWithTheBoxsAngularSize) {
  Rig rig;
  HypothesisOptions o;
  const ImageBox narrow{300, 200, 4, 4, 302, 202};
  const ImageBox wide{250, 150, 104, 54, 302, 177};
  const BuiltHypothesis a = buildHypothesis(narrow, rig.camera, rig.camera_mount, nullptr, {}, o);
  const BuiltHypothesis b = buildHypothesis(wide, rig.camera, rig.camera_mount, nullptr, {}, o);
  // The box's edges as angles through the (undistorted) pinhole.
  const double width_rad =
      std::atan((354.0 - rig.camera.cx) / rig.camera.fx) - std::atan((250.0 - rig.camera.cx) / rig.camera.fx);
  const double height_rad =
      std::atan((204.0 - rig.camera.cy) / rig.camera.fy) - std::atan((150.0 - rig.camera.cy) / rig.camera.fy);
  EXPECT_NEAR(b.hypothesis.covariance(1, 1),
              o.angle_sigma_rad * o.angle_sigma_rad + std::pow(o.extent_sigma_fraction * width_rad, 2), 1e-6);
  EXPECT_NEAR(b.hypothesis.covariance(2, 2),
              o.angle_sigma_rad * o.angle_sigma_rad + std::pow(o.extent_sigma_fraction * height_rad, 2), 1e-6);
  EXPECT_LT(a.hypothesis.covariance(1, 1), 1.01 * o.angle_sigma_rad * o.angle_sigma_rad);
}

}  // namespace
}  // namespace usard::worldmodel
