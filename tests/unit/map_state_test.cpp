// The map state a restarted mission maps on from: every observed cell comes
// back within its 8-bit step, unknown cells stay unknown, and a torn,
// corrupt or out-of-range file is refused with a reason, falling back to
// the previous state.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "usard/daemon/map_state.hpp"
#include "usard/testing/scratch_dir.hpp"

namespace usard::daemon {
namespace {

std::span<const std::uint8_t> mapBytesOf(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

/// A room's walls with free space inside, scanned from its middle.
slam::LogOddsGrid sampleMap() {
  slam::LogOddsGrid grid{slam::LogOddsGridOptions{}};
  std::vector<Eigen::Vector2d> ends;
  for (int i = 0; i < 360; ++i) {
    const double a = i * M_PI / 180.0;
    const double r =
        std::min(3.0 / std::max(std::fabs(std::cos(a)), 1e-3), 2.0 / std::max(std::fabs(std::sin(a)), 1e-3));
    ends.emplace_back(0.5 + r * std::cos(a), -0.25 + r * std::sin(a));
  }
  for (int k = 0; k < 3; ++k) grid.applyScan({0.5, -0.25}, ends);
  return grid;
}

TEST(MapState, EveryObservedCellComesBackWithinItsStepAndUnknownCellsStayUnknown) {
  const slam::LogOddsGrid map = sampleMap();
  const std::string bytes = encodeMapState(map, {1.5, -2.0, 0.75}, 123.5);
  // Only the observed box is stored (not the grid's growth margins).
  EXPECT_LT(bytes.size(),
            static_cast<std::size_t>(map.bounds().width()) * static_cast<std::size_t>(map.bounds().height()));
  const auto back = decodeMapState(mapBytesOf(bytes));
  ASSERT_TRUE(back.has_value()) << back.error().message;
  EXPECT_EQ(back->robot_pose.x, 1.5);
  EXPECT_EQ(back->robot_pose.y, -2.0);
  EXPECT_EQ(back->robot_pose.yaw, 0.75);
  EXPECT_EQ(back->time_s, 123.5);
  EXPECT_EQ(back->grid.resolution(), map.resolution());
  EXPECT_EQ(back->grid.knownCells(), map.knownCells());
  const float step = map.options().max_log_odds / 127.0F;
  const slam::CellBox b = map.bounds();
  std::size_t compared = 0;
  for (int y = b.min.y; y <= b.max.y; ++y) {
    for (int x = b.min.x; x <= b.max.x; ++x) {
      ASSERT_EQ(back->grid.isKnown({x, y}), map.isKnown({x, y})) << x << "," << y;
      if (!map.isKnown({x, y})) continue;
      EXPECT_NEAR(back->grid.logOdds({x, y}), map.logOdds({x, y}), 0.5F * step + 1e-6F);
      ++compared;
    }
  }
  EXPECT_GT(compared, 1000U);
}

TEST(MapState, AnEmptyMapRoundTrips) {
  const slam::LogOddsGrid empty{slam::LogOddsGridOptions{}};
  const auto back = decodeMapState(mapBytesOf(encodeMapState(empty, {}, 0.0)));
  ASSERT_TRUE(back.has_value()) << back.error().message;
  EXPECT_EQ(back->grid.knownCells(), 0U);
}

TEST(MapState, TornCorruptAndOutOfRangeFilesAreRefusedWithAReason) {
  const std::string good = encodeMapState(sampleMap(), {0, 0, 0}, 1.0);
  // Torn: every prefix is refused.
  for (const std::size_t n : {std::size_t{0}, std::size_t{7}, std::size_t{40}, good.size() / 2, good.size() - 1}) {
    EXPECT_FALSE(decodeMapState(mapBytesOf(good.substr(0, n))).has_value()) << n;
  }
  // A flipped bit anywhere: the CRC.
  std::string flipped = good;
  flipped[good.size() / 3] = static_cast<char>(flipped[good.size() / 3] ^ 0x10);
  const auto bad_crc = decodeMapState(mapBytesOf(flipped));
  ASSERT_FALSE(bad_crc.has_value());
  EXPECT_NE(bad_crc.error().message.find("CRC"), std::string::npos) << bad_crc.error().message;
  std::string magic = good;
  magic[0] = 'X';
  EXPECT_NE(decodeMapState(mapBytesOf(magic)).error().message.find("does not start with"), std::string::npos);
  // A header with a valid CRC but numbers that are not a map.
  const slam::LogOddsGrid map = sampleMap();
  slam::LogOddsGridOptions nan_resolution = map.options();
  nan_resolution.resolution_m = std::nan("");
  slam::LogOddsGrid odd{nan_resolution};
  const auto refused = decodeMapState(mapBytesOf(encodeMapState(odd, {0, 0, 0}, 0.0)));
  ASSERT_FALSE(refused.has_value());
  EXPECT_NE(refused.error().message.find("out of range"), std::string::npos) << refused.error().message;
  const auto no_pose = decodeMapState(mapBytesOf(encodeMapState(map, {std::nan(""), 0, 0}, 0.0)));
  ASSERT_FALSE(no_pose.has_value());
  EXPECT_NE(no_pose.error().message.find("pose"), std::string::npos);
}

TEST(MapState, ACorruptNewestStateFallsBackToThePreviousOneAndAMissingOneIsNoMap) {
  testing::ScratchDir dir("usard-map-state");
  std::filesystem::create_directories(dir.path());
  RestoredMap none = readMapState(dir.path());
  EXPECT_FALSE(none.map.has_value());
  EXPECT_TRUE(none.warnings.empty());
  const slam::LogOddsGrid map = sampleMap();
  ASSERT_TRUE(writeMapState(dir.path(), map, {1, 1, 0}, 10.0).has_value());
  ASSERT_TRUE(writeMapState(dir.path(), map, {2, 2, 0}, 20.0).has_value());
  RestoredMap newest = readMapState(dir.path());
  ASSERT_TRUE(newest.map.has_value());
  EXPECT_EQ(newest.map->time_s, 20.0);
  EXPECT_TRUE(newest.warnings.empty());
  // The newest torn (a crash while a disk lied about its fsync).
  const auto path = std::filesystem::path(dir.path()) / kMapStateFile;
  std::filesystem::resize_file(path, std::filesystem::file_size(path) / 2);
  RestoredMap fallback = readMapState(dir.path());
  ASSERT_TRUE(fallback.map.has_value());
  EXPECT_EQ(fallback.map->time_s, 10.0);
  EXPECT_EQ(fallback.map->robot_pose.x, 1.0);
  ASSERT_EQ(fallback.warnings.size(), 2U);
  EXPECT_NE(fallback.warnings[0].find("not used"), std::string::npos) << fallback.warnings[0];
  EXPECT_NE(fallback.warnings[1].find("previous"), std::string::npos) << fallback.warnings[1];
  // Both bad: no map, and it says why.
  std::ofstream(std::filesystem::path(dir.path()) / kPreviousMapStateFile) << "USDMAP01 garbage";
  RestoredMap neither = readMapState(dir.path());
  EXPECT_FALSE(neither.map.has_value());
  EXPECT_EQ(neither.warnings.size(), 2U);
}

}  // namespace
}  // namespace usard::daemon
