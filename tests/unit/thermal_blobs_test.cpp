#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "usard/core/thermal_blobs.hpp"

namespace usard {
namespace {

std::uint16_t ck(double celsius) {
  return static_cast<std::uint16_t>((celsius + 273.15) * 100.0 + 0.5);
}

struct Image {
  int w, h;
  std::vector<std::uint16_t> px;
  Image(int width, int height, double background) : w(width), h(height), px(width * height, ck(background)) {}
  void fill(int x0, int y0, int x1, int y1, double c) {
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) px[y * w + x] = ck(c);
  }
  ThermalImageView view() const { return {px.data(), w, h, w}; }
};

TEST(ThermalBlobs, FindsABodyTemperatureRegion) {
  Image img(160, 120, 20.0);
  img.fill(40, 30, 49, 59, 34.0);  // 10 x 30 px at 34 °C
  ThermalBlobDetector det(160, 120, {});
  std::array<ThermalBlob, 4> out{};
  ASSERT_EQ(det.detect(img.view(), out), 1U);
  EXPECT_EQ(out[0].area_px, 300);
  EXPECT_NEAR(out[0].centroid_x, 44.5, 1e-9);
  EXPECT_NEAR(out[0].centroid_y, 44.5, 1e-9);
  EXPECT_NEAR(out[0].mean_celsius, 34.0, 0.01);
  EXPECT_EQ(out[0].min_x, 40);
  EXPECT_EQ(out[0].max_y, 59);
}

TEST(ThermalBlobs, IgnoresHeatSourcesOutsideTheBand) {
  Image img(160, 120, 20.0);
  img.fill(0, 0, 20, 20, 70.0);        // a radiator
  img.fill(100, 100, 110, 110, 15.0);  // a cold window
  ThermalBlobDetector det(160, 120, {});
  std::array<ThermalBlob, 4> out{};
  EXPECT_EQ(det.detect(img.view(), out), 0U);
}

TEST(ThermalBlobs, SeparatesBlobsAndSortsLargestFirst) {
  Image img(160, 120, 20.0);
  img.fill(10, 10, 12, 12, 33.0);      // 9 px
  img.fill(50, 50, 69, 69, 36.0);      // 400 px
  img.fill(100, 10, 109, 19, 31.0);    // 100 px
  img.fill(150, 110, 150, 110, 35.0);  // 1 px: below min area
  ThermalBlobDetector det(160, 120, {});
  std::array<ThermalBlob, 2> out{};  // room for two only
  EXPECT_EQ(det.detect(img.view(), out), 3U);
  EXPECT_EQ(out[0].area_px, 400);
  EXPECT_EQ(out[1].area_px, 100);
}

TEST(ThermalBlobs, DiagonalPixelsAreNotConnected) {
  Image img(16, 16, 20.0);
  img.fill(2, 2, 3, 3, 34.0);
  img.fill(4, 4, 5, 5, 34.0);  // touches the first only at a corner
  ThermalBlobDetector det(16, 16, {28.0, 40.0, 1});
  std::array<ThermalBlob, 4> out{};
  EXPECT_EQ(det.detect(img.view(), out), 2U);
}

TEST(ThermalBlobs, RejectsImagesLargerThanItsBuffers) {
  Image img(32, 32, 34.0);
  ThermalBlobDetector det(16, 16, {});
  std::array<ThermalBlob, 4> out{};
  EXPECT_EQ(det.detect(img.view(), out), 0U);
  EXPECT_EQ(det.detect({nullptr, 16, 16, 16}, out), 0U);
}

TEST(ThermalBlobs, WholeFrameInBandIsOneBlob) {
  Image img(160, 120, 35.0);  // worst case for the flood fill's stack
  ThermalBlobDetector det(160, 120, {});
  std::array<ThermalBlob, 1> out{};
  ASSERT_EQ(det.detect(img.view(), out), 1U);
  EXPECT_EQ(out[0].area_px, 160 * 120);
}

TEST(ThermalBlobs, TheRimOfAHotObjectBordersHotterPixelsAPersonDoesNot) {
  Image img(160, 120, 20.0);
  img.fill(20, 20, 39, 39, 36.0);    // a radiator's blurred rim, in the band,
  img.fill(23, 23, 36, 36, 55.0);    // around its 55 °C core
  img.fill(100, 30, 109, 59, 34.0);  // a person
  ThermalBlobDetector det(160, 120, {});
  std::array<ThermalBlob, 4> out{};
  ASSERT_EQ(det.detect(img.view(), out), 2U);
  const ThermalBlob& rim = out[0].min_x == 20 ? out[0] : out[1];
  const ThermalBlob& person = out[0].min_x == 20 ? out[1] : out[0];
  // The rim's border: 14 x 4 inner edges at 55 °C, 20 x 4 outer ones at 20 °C.
  EXPECT_NEAR(rim.hotter_border_share, 56.0 / (56.0 + 80.0), 1e-9);
  EXPECT_EQ(person.hotter_border_share, 0.0);
}

}  // namespace
}  // namespace usard
