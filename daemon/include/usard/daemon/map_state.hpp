#pragma once

// The map part of the mission state: what a restart of the same mission
// maps on (and relocalises in), written beside the world model's journal.
//
// One file, "map-state.bin" in the state folder, replaced atomically (temp
// file, fsync, rename, fsync of the folder); the one it replaced is kept as
// "map-state.prev", the fallback when the newest does not read. Layout,
// little endian:
//   "USDMAP01" | f64 resolution | f64 free p | f64 occupied p | f32 min L |
//   f32 max L | i32 min cell x | i32 min cell y | u32 width | u32 height |
//   f64 robot x | f64 robot y | f64 robot yaw | f64 time | i8 cells[w*h] |
//   u32 CRC-32 of everything before it
// A cell is its log-odds scaled to [-127, 127] over [min L, max L]; -128 is
// a cell never observed. Only the box of observed cells is stored.

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "usard/core/error.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/slam/log_odds_grid.hpp"

namespace usard::daemon {

inline constexpr std::string_view kMapStateMagic = "USDMAP01";
inline constexpr std::string_view kMapStateFile = "map-state.bin";
inline constexpr std::string_view kPreviousMapStateFile = "map-state.prev";
/// More cells than any building needs at 5 cm (40 km^2 at 5 cm is 1.6e10):
/// a header that claims more is corruption, refused before allocating.
inline constexpr std::uint64_t kMaxMapStateCells = std::uint64_t{1} << 28;

struct MapState {
  slam::LogOddsGrid grid;
  Pose2D robot_pose;  ///< in the map frame when the state was written
  double time_s{0.0};
};

[[nodiscard]] std::string encodeMapState(const slam::LogOddsGrid& grid, const Pose2D& robot_pose, double time_s);
/// A clear error for every bad file: short, wrong magic, bad CRC, a header
/// out of range. Never throws.
[[nodiscard]] Expected<MapState> decodeMapState(std::span<const std::uint8_t> bytes) noexcept;

/// Writes the state (the previous one becomes the fallback).
[[nodiscard]] Status writeMapState(const std::string& directory, const slam::LogOddsGrid& grid,
                                   const Pose2D& robot_pose, double time_s);

struct RestoredMap {
  std::optional<MapState> map;
  std::vector<std::string> warnings;  ///< a bad newest file, a fallback used
};
/// The newest map state that reads, else the previous one; none (with
/// warnings) when neither does. A missing file is no map and no warning.
[[nodiscard]] RestoredMap readMapState(const std::string& directory);

}  // namespace usard::daemon
