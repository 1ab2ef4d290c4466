// Map exports: the map_server pair reads back to the same trinary grid, the
// GeoTIFF's georeference reads back through libgeotiff, and bad files give
// clear errors.

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <vector>

#include <opencv2/core.hpp>

#include "usard/daemon/map_export.hpp"
#include "usard/daemon/persistence.hpp"

namespace usard::daemon {
namespace {

using slam::CellIndex;
using slam::LogOddsGrid;

class MapExport : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() / ("usard-map-" + std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    ASSERT_TRUE(ensureDirectory(dir_.string()).has_value());
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

/// A room scanned from two places: free, occupied and unknown cells, with an
/// origin away from (0, 0) and negative cell indices.
LogOddsGrid scannedRoom() {
  slam::LogOddsGridOptions o;
  o.resolution_m = 0.05;
  o.growth_margin_cells = 4;
  LogOddsGrid g(o);
  std::vector<Eigen::Vector2d> ends;
  for (int i = 0; i < 90; ++i) {
    const double a = i * 0.07;
    ends.emplace_back(-1.0 + 3.0 * std::cos(a), 0.5 + 2.0 * std::sin(a));
  }
  // Five scans: free cells need four updates of logit(0.4) to fall below
  // map_server's free threshold.
  for (int k = 0; k < 5; ++k) g.applyScan({-1.0 + 0.1 * k, 0.5 - 0.06 * k}, ends);
  return g;
}

unsigned char classOf(const LogOddsGrid& g, CellIndex c) {
  if (!g.isKnown(c)) return 'u';
  const float p = g.probability(c);
  return p > kOccupiedThreshold ? 'o' : (p < kFreeThreshold ? 'f' : 'u');
}

TEST_F(MapExport, TheMapServerPairReadsBackToTheSameGrid) {
  const LogOddsGrid g = scannedRoom();
  const std::string stem = (dir_ / "map").string();
  ASSERT_TRUE(writeMapServerPair(g, stem).has_value());
  std::ifstream yaml(stem + ".yaml");
  std::string text((std::istreambuf_iterator<char>(yaml)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("image: map.pgm"), std::string::npos) << text;
  EXPECT_NE(text.find("occupied_thresh: 0.65"), std::string::npos);
  EXPECT_NE(text.find("free_thresh: 0.196"), std::string::npos);
  EXPECT_NE(text.find("negate: 0"), std::string::npos);
  const auto back = readMapServerPair(stem + ".yaml");
  ASSERT_TRUE(back.has_value()) << back.error().message;
  EXPECT_DOUBLE_EQ(back->resolution(), g.resolution());
  EXPECT_TRUE(back->bounds().contains(g.bounds().min));
  EXPECT_TRUE(back->bounds().contains(g.bounds().max));
  std::size_t occupied = 0, free = 0;
  for (int y = g.bounds().min.y; y <= g.bounds().max.y; ++y) {
    for (int x = g.bounds().min.x; x <= g.bounds().max.x; ++x) {
      const unsigned char want = classOf(g, {x, y});
      ASSERT_EQ(classOf(*back, {x, y}), want) << x << "," << y;
      occupied += want == 'o';
      free += want == 'f';
    }
  }
  // Every cell outside the saved image is unknown in the loaded grid.
  for (int x = back->bounds().min.x; x <= back->bounds().max.x; ++x) {
    EXPECT_EQ(classOf(*back, {x, back->bounds().max.y}),
              g.bounds().contains({x, back->bounds().max.y}) ? classOf(g, {x, back->bounds().max.y}) : 'u');
  }
  EXPECT_GT(occupied, 50U);
  EXPECT_GT(free, 1000U);
}

TEST_F(MapExport, PixelValuesFollowMapServer) {
  slam::LogOddsGridOptions o;
  o.resolution_m = 0.1;
  LogOddsGrid g(o);
  g.setLogOdds({0, 0}, 3.0F);   // occupied
  g.setLogOdds({1, 0}, -3.0F);  // free
  g.setLogOdds({2, 0}, 0.1F);   // in between: unknown
  const std::string stem = (dir_ / "tiny").string();
  ASSERT_TRUE(writeMapServerPair(g, stem).has_value());
  std::ifstream in(stem + ".pgm", std::ios::binary);
  std::string magic, comment;
  int w = 0, h = 0, maxval = 0;
  in >> magic >> std::ws;
  std::getline(in, comment);
  in >> w >> h >> maxval;
  in.get();
  std::vector<unsigned char> px(static_cast<std::size_t>(w * h));
  in.read(reinterpret_cast<char*>(px.data()), static_cast<std::streamsize>(px.size()));
  const auto at = [&](CellIndex c) {
    const int col = c.x - g.bounds().min.x, row = g.bounds().max.y - c.y;
    return px[static_cast<std::size_t>(row * w + col)];
  };
  EXPECT_EQ(at({0, 0}), 0);
  EXPECT_EQ(at({1, 0}), 254);
  EXPECT_EQ(at({2, 0}), 205);
  EXPECT_EQ(at({5, 5}), 205) << "never observed";
}

TEST_F(MapExport, BadPairsAreClearErrors) {
  const std::string yaml = (dir_ / "bad.yaml").string();
  std::ofstream(yaml) << "image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n";
  auto r = readMapServerPair(yaml);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("missing.pgm"), std::string::npos);
  std::ofstream(yaml) << "image: cut.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n";
  std::ofstream(dir_ / "cut.pgm", std::ios::binary) << "P5\n10 10\n255\n" << std::string(30, '\0');
  r = readMapServerPair(yaml);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(r.error().message.find("truncated"), std::string::npos) << r.error().message;
  std::ofstream(yaml) << "image: cut.pgm\nresolution: -1\norigin: [0, 0, 0]\n";
  EXPECT_FALSE(readMapServerPair(yaml).has_value());
  std::ofstream(yaml) << "resolution: [oops\n";
  EXPECT_FALSE(readMapServerPair(yaml).has_value());
}

TEST_F(MapExport, TheGeoTiffCarriesItsGeoreference) {
  const LogOddsGrid g = scannedRoom();
  const std::vector<Pose2D> path{{-1.0, 0.5, 0.0}, {-0.5, 0.2, 0.3}};
  const std::string file = (dir_ / "map.tif").string();
  ASSERT_TRUE(writeGeoTiff(g, path, {}, file).has_value());
  const auto ref = readGeoReference(file);
  ASSERT_TRUE(ref.has_value()) << ref.error().message;
  EXPECT_EQ(ref->width, g.bounds().width());
  EXPECT_EQ(ref->height, g.bounds().height());
  EXPECT_DOUBLE_EQ(ref->pixel_size_x, 0.05);
  EXPECT_DOUBLE_EQ(ref->pixel_size_y, 0.05);
  EXPECT_NEAR(ref->upper_left_x, (g.bounds().min.x - 0.5) * 0.05, 1e-9);
  EXPECT_NEAR(ref->upper_left_y, (g.bounds().max.y + 0.5) * 0.05, 1e-9);
  EXPECT_TRUE(ref->projected_user_defined);
  EXPECT_TRUE(ref->metres);
  EXPECT_FALSE(std::filesystem::exists(file + ".tmp"));
  // A PNG is not a GeoTIFF.
  ASSERT_TRUE(writeMapPng(g, {}, {}, (dir_ / "map.png").string()).has_value());
  EXPECT_FALSE(readGeoReference((dir_ / "map.png").string()).has_value());
}

TEST_F(MapExport, AnEmptyMapIsRefused) {
  const LogOddsGrid empty(slam::LogOddsGridOptions{});
  EXPECT_FALSE(writeMapServerPair(empty, (dir_ / "e").string()).has_value());
  EXPECT_FALSE(writeGeoTiff(empty, {}, {}, (dir_ / "e.tif").string()).has_value());
}

TEST_F(MapExport, TheOperatorsPictureDrawsEachObjectWhereItIsInItsStatesColour) {
  const LogOddsGrid g = scannedRoom();
  const slam::CellBox b = g.bounds();
  const double res = g.resolution();
  // A confirmed victim and a hazmat sign inside the map.
  const double vx = (b.min.x + 0.6 * b.width()) * res, vy = (b.min.y + 0.3 * b.height()) * res;
  const double hx = (b.min.x + 0.3 * b.width()) * res, hy = (b.min.y + 0.6 * b.height()) * res;
  const std::vector<MapObject> objects{
      {7, worldmodel::ObjectClass::kVictim, worldmodel::ObjectState::kConfirmed, vx, vy, 0.01, 0.0, 0.01, 1.0, ""},
      {9, worldmodel::ObjectClass::kHazmat, worldmodel::ObjectState::kActive, hx, hy, 0.01, 0.0, 0.01, 0.9,
       "corrosive"}};
  const cv::Mat plain = renderOperatorMap(g, {}, {});
  const cv::Mat image = renderOperatorMap(g, {}, objects);
  ASSERT_EQ(image.size(), plain.size());
  ASSERT_EQ(image.size(), cv::Size(b.width(), b.height())) << "one pixel per cell, as the georeference says";
  const auto pixelAt = [&](double x, double y) {
    return image.at<cv::Vec3b>(b.max.y - static_cast<int>(std::lround(y / res)),
                               static_cast<int>(std::lround(x / res)) - b.min.x);
  };
  // The victim's disc is green (confirmed) just off its centre; the sign's
  // diamond is orange.
  const cv::Vec3b v = pixelAt(vx + 3 * res, vy);
  EXPECT_GT(v[1], 100);
  EXPECT_LT(v[2], 60);
  const cv::Vec3b h = pixelAt(hx, hy + 2 * res);
  EXPECT_GT(h[2], 200);
  EXPECT_GT(h[1], 90);
  EXPECT_LT(h[0], 60);
  EXPECT_GT(cv::norm(image, plain, cv::NORM_L1), 0.0);
  const std::string png = (dir_ / "objects.png").string();
  ASSERT_TRUE(writeMapPng(g, {}, objects, png).has_value());
  EXPECT_TRUE(std::filesystem::file_size(png) > 0);
}

TEST(GeoAnchor, TheMapOriginIsProjectedIntoItsUtmZone) {
  // On the equator at zone 31's central meridian: E = 500000 m, N = 0 m,
  // and grid north is true north.
  const auto c = utmOfMapOrigin({0.0, 3.0, 90.0});
  ASSERT_TRUE(c.has_value()) << c.error().message;
  EXPECT_EQ(c->epsg, 32631);
  EXPECT_NEAR(c->easting_m, 500000.0, 1e-3);
  EXPECT_NEAR(c->northing_m, 0.0, 1e-3);
  EXPECT_NEAR(c->grid_heading_rad, std::numbers::pi / 2, 1e-9);
  // Southern hemisphere, zone 33 (15 E): 327xx, false northing 10000 km.
  const auto south = utmOfMapOrigin({-10.0, 15.0, 0.0});
  ASSERT_TRUE(south.has_value());
  EXPECT_EQ(south->epsg, 32733);
  EXPECT_NEAR(south->easting_m, 500000.0, 1e-3);
  EXPECT_LT(south->northing_m, 10'000'000.0);
  // One degree east of the central meridian at 45 N, true north lies west
  // of grid north by the convergence atan(tan 1° sin 45°) = 0.707°.
  const auto east = utmOfMapOrigin({45.0, 4.0, 0.0});
  ASSERT_TRUE(east.has_value());
  EXPECT_NEAR(east->grid_heading_rad * 180.0 / std::numbers::pi, -0.707, 0.01);
  EXPECT_FALSE(utmOfMapOrigin({85.0, 0.0, 0.0}).has_value()) << "UTM ends at 84 N";
  EXPECT_FALSE(utmOfMapOrigin({std::nan(""), 0.0, 0.0}).has_value());
}

TEST_F(MapExport, AnAnchoredGeoTiffIsInUtmAndRotatedByTheHeading) {
  const LogOddsGrid g = scannedRoom();
  const std::string file = (dir_ / "utm.tif").string();
  // The map's +x axis points east on the equator at 3 E.
  ASSERT_TRUE(writeGeoTiff(g, {}, {}, file, GeoAnchor{0.0, 3.0, 90.0}).has_value());
  const auto ref = readGeoReference(file);
  ASSERT_TRUE(ref.has_value()) << ref.error().message;
  EXPECT_EQ(ref->epsg, 32631);
  EXPECT_FALSE(ref->projected_user_defined);
  ASSERT_TRUE(ref->has_transformation);
  EXPECT_NEAR(ref->pixel_size_x, 0.05, 1e-9);
  // The map origin's pixel corner lands on (500000, 0) and a step along the
  // map's x (a column) goes east, along its y (up a row) north.
  const slam::CellBox b = g.bounds();
  const auto& m = ref->transformation;
  const double col = 0.5 - b.min.x, row = b.max.y + 0.5;  // the map origin, in pixels
  EXPECT_NEAR(m[0] * col + m[1] * row + m[3], 500000.0, 1e-6);
  EXPECT_NEAR(m[4] * col + m[5] * row + m[7], 0.0, 1e-6);
  EXPECT_NEAR(m[0], 0.05, 1e-9) << "a column is 5 cm east";
  EXPECT_NEAR(m[4], 0.0, 1e-9);
  EXPECT_NEAR(m[5], -0.05, 1e-9) << "a row down is 5 cm south";
  EXPECT_FALSE(writeGeoTiff(g, {}, {}, file, GeoAnchor{89.0, 0.0, 0.0}).has_value()) << "outside UTM: refused";
}

}  // namespace
}  // namespace usard::daemon
