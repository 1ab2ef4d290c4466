#include <gtest/gtest.h>

#include <opencv2/calib3d.hpp>

#include <cmath>
#include <numbers>
#include <vector>

#include "usard/core/worldmodel/camera_model.hpp"

namespace usard::worldmodel {
namespace {

CameraModel distortedCamera() {
  CameraModel m;
  m.width = 640;
  m.height = 480;
  m.fx = 480;
  m.fy = 482;
  m.cx = 318;
  m.cy = 243;
  m.distortion = {-0.28, 0.09, 0.001, -0.0005, -0.012};  // a wide-angle lens
  return m;
}

TEST(CameraModel, UndistortsAsOpenCvDoes) {
  const CameraModel m = distortedCamera();
  const cv::Matx33d k(m.fx, 0, m.cx, 0, m.fy, m.cy, 0, 0, 1);
  const std::vector<double> d(m.distortion.begin(), m.distortion.end());
  std::vector<cv::Point2d> pixels;
  for (int v = 0; v <= 480; v += 60) {
    for (int u = 0; u <= 640; u += 80) pixels.emplace_back(u, v);
  }
  std::vector<cv::Point2d> expected;
  // OpenCV's iterative undistortion, run to convergence.
  cv::undistortPoints(pixels, expected, k, d, cv::noArray(), cv::noArray(),
                      cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 100, 1e-14));
  for (std::size_t i = 0; i < pixels.size(); ++i) {
    const Eigen::Vector2d n = m.undistort(pixels[i].x, pixels[i].y);
    EXPECT_NEAR(n.x(), expected[i].x, 1e-6) << pixels[i];
    EXPECT_NEAR(n.y(), expected[i].y, 1e-6) << pixels[i];
    // And back to the same pixel.
    const Eigen::Vector2d back = m.distort(n);
    EXPECT_NEAR(back.x(), pixels[i].x, 1e-4);
    EXPECT_NEAR(back.y(), pixels[i].y, 1e-4);
  }
}

TEST(CameraModel, RaysAreInTheSensorFrameAndPixelInvertsThem) {
  const CameraModel ideal = CameraModel::fromHorizontalFov(640, 480, 65.0 * std::numbers::pi / 180);
  const Eigen::Vector3d centre = ideal.ray(320, 240);
  EXPECT_TRUE(centre.isApprox(Eigen::Vector3d::UnitX())) << "the image centre looks forward";
  const Eigen::Vector3d left = ideal.ray(0, 240);
  EXPECT_NEAR(std::atan2(left.y(), left.x()), 32.5 * std::numbers::pi / 180, 1e-12) << "left of the image is +y";
  EXPECT_GT(ideal.ray(320, 0).z(), 0.0) << "the top row looks up";
  EXPECT_NEAR(ideal.halfHorizontalFov(), 32.5 * std::numbers::pi / 180, 1e-12);
  const CameraModel m = distortedCamera();
  for (const auto& [u, v] : std::vector<std::pair<double, double>>{{10, 20}, {320, 240}, {600, 400}}) {
    const auto p = m.pixel(3.0 * m.ray(u, v));
    ASSERT_TRUE(p);
    EXPECT_NEAR(p->x(), u, 1e-4);
    EXPECT_NEAR(p->y(), v, 1e-4);
  }
  EXPECT_FALSE(m.pixel({-1.0, 0.0, 0.0})) << "behind the camera";
}

}  // namespace
}  // namespace usard::worldmodel
