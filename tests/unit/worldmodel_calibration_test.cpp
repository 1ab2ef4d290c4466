#include <gtest/gtest.h>

#include <string>

#include "usard/core/worldmodel/camera_calibration.hpp"
#include "usard/testing/files.hpp"

namespace usard::worldmodel {
namespace {

std::string issuesText(const CalibrationResult& r) {
  std::string out;
  if (!r) {
    for (const auto& i : r.error()) out += i.format() + "\n";
  }
  return out;
}

TEST(CameraCalibration, ReadsRosCameraInfoAsCameraCalibrationWritesIt) {
  const auto r = loadCameraCalibration(testing::sourcePath("config/calibration/visual-camera.example.yaml"));
  ASSERT_TRUE(r) << issuesText(r);
  EXPECT_EQ(r->width, 640);
  EXPECT_EQ(r->height, 480);
  EXPECT_DOUBLE_EQ(r->fx, 502.4);
  EXPECT_DOUBLE_EQ(r->fy, 502.4);
  EXPECT_DOUBLE_EQ(r->cx, 320);
  EXPECT_DOUBLE_EQ(r->cy, 240);
  EXPECT_EQ(r->distortion, (std::array<double, 5>{}));
}

TEST(CameraCalibration, ReadsOpenCvFileStorageYamlWithItsDirectiveAndMatrixTags) {
  const auto r = loadCameraCalibration(testing::sourcePath("tests/fuzz/corpus/camera_calibration/opencv.yaml"));
  ASSERT_TRUE(r) << issuesText(r);
  EXPECT_EQ(r->width, 160);
  EXPECT_DOUBLE_EQ(r->fx, 154.37);
  EXPECT_DOUBLE_EQ(r->cy, 60.0);
  EXPECT_DOUBLE_EQ(r->distortion[0], -0.31);
  EXPECT_DOUBLE_EQ(r->distortion[4], -0.02);
}

TEST(CameraCalibration, EveryProblemNamesItsKeyAndLine) {
  const auto missing = parseCameraCalibration("image_width: 640\nimage_height: 480\n", "cam.yaml");
  ASSERT_FALSE(missing);
  EXPECT_NE(issuesText(missing).find("camera_matrix: missing"), std::string::npos) << issuesText(missing);
  EXPECT_NE(issuesText(missing).find("distortion_coefficients: missing"), std::string::npos);

  const auto sizes = parseCameraCalibration(
      "image_width: 640\nimage_height: 480\ncamera_matrix: {rows: 3, cols: 3, data: [1, 0, 2]}\n"
      "distortion_coefficients: {rows: 1, cols: 8, data: [0, 0, 0, 0, 0, 0, 0, 0]}\n",
      "cam.yaml");
  ASSERT_FALSE(sizes);
  EXPECT_NE(issuesText(sizes).find("cam.yaml:3:"), std::string::npos) << issuesText(sizes);
  EXPECT_NE(issuesText(sizes).find("3 numbers for a 3x3 matrix"), std::string::npos);
  EXPECT_NE(issuesText(sizes).find("8 coefficients"), std::string::npos);

  const auto model = parseCameraCalibration(
      "image_width: 640\nimage_height: 480\ndistortion_model: equidistant\n"
      "camera_matrix: {rows: 3, cols: 3, data: [500, 0, 320, 0, 500, 240, 0, 0, 1]}\n"
      "distortion_coefficients: {rows: 1, cols: 4, data: [0, 0, 0, 0]}\n",
      "cam.yaml");
  ASSERT_FALSE(model);
  EXPECT_NE(issuesText(model).find("distortion_model"), std::string::npos) << issuesText(model);

  const auto skew = parseCameraCalibration(
      "image_width: 640\nimage_height: 480\n"
      "camera_matrix: {rows: 3, cols: 3, data: [500, 3, 320, 0, 500, 240, 0, 0, 1]}\n"
      "distortion_coefficients: [0, 0, 0, 0, 0]\n",
      "cam.yaml");
  ASSERT_FALSE(skew);
  EXPECT_NE(issuesText(skew).find("no skew"), std::string::npos) << issuesText(skew);

  EXPECT_FALSE(parseCameraCalibration("camera_matrix: [unclosed", "cam.yaml"));
  EXPECT_FALSE(parseCameraCalibration("- a list\n", "cam.yaml"));
  const auto absent = loadCameraCalibration("/nonexistent/cam.yaml");
  ASSERT_FALSE(absent);
  EXPECT_NE(issuesText(absent).find("/nonexistent/cam.yaml: cannot read"), std::string::npos);
}

}  // namespace
}  // namespace usard::worldmodel
