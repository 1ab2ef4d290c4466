#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <span>
#include <vector>

namespace usard::slam {

/// Integer cell index. Cell (i, j) is sampled at the world point
/// (i * resolution, j * resolution): bilinear interpolation runs between
/// neighbouring cell samples, as in hector_mapping.
struct CellIndex {
  int x{0};
  int y{0};
  friend bool operator==(const CellIndex&, const CellIndex&) = default;
};

/// An inclusive rectangle of cells.
struct CellBox {
  CellIndex min;
  CellIndex max;
  [[nodiscard]] bool contains(CellIndex c) const noexcept {
    return c.x >= min.x && c.x <= max.x && c.y >= min.y && c.y <= max.y;
  }
  [[nodiscard]] int width() const noexcept { return max.x - min.x + 1; }
  [[nodiscard]] int height() const noexcept { return max.y - min.y + 1; }
};

struct LogOddsGridOptions {
  double resolution_m{0.05};
  /// Probability a free-space observation gives: logit(0.4) = -0.405.
  double free_probability{0.4};
  /// Probability an endpoint gives: logit(0.9) = +2.197.
  double occupied_probability{0.9};
  /// Both ends are clamped so that the map keeps changing: a wall seen
  /// a hundred times is carved away by a few dozen passes through it.
  float min_log_odds{-4.0F};
  float max_log_odds{4.0F};
  /// Growth rounds the bounds out by this many cells, so that a robot at the
  /// map's edge does not reallocate on every scan.
  int growth_margin_cells{64};
  /// What matching sees in a cell never observed. hector uses 0.5 (L = 0);
  /// that makes the residual's slope behind a wall shallower than in front
  /// of it and biases every match outwards by about a quarter cell.
  /// Cartographer treats unknown like free space, as the default here does.
  float unknown_match_probability{0.5F};
};

/// A log-odds occupancy grid that grows to hold every cell it is given, keeps
/// the probability of every cell cached for matching, and applies hector's
/// per-scan update: one free update per cell per scan along the ray, the
/// endpoint occupied with a free update of this scan undone.
class LogOddsGrid {
 public:
  explicit LogOddsGrid(const LogOddsGridOptions& options);

  [[nodiscard]] double resolution() const noexcept { return resolution_; }
  [[nodiscard]] const LogOddsGridOptions& options() const noexcept { return options_; }
  /// The cells the grid stores (all of them unknown until observed).
  [[nodiscard]] CellBox bounds() const noexcept;
  [[nodiscard]] bool empty() const noexcept { return width_ == 0; }
  /// Cells that have been observed at least once.
  [[nodiscard]] std::size_t knownCells() const noexcept;

  [[nodiscard]] float logOdds(CellIndex c) const noexcept;
  /// p = e^L / (1 + e^L); unknown_match_probability for cells never
  /// observed or outside the grid.
  [[nodiscard]] float probability(CellIndex c) const noexcept;
  [[nodiscard]] bool isKnown(CellIndex c) const noexcept;

  /// World point to continuous cell coordinates (cell samples at integers).
  [[nodiscard]] Eigen::Vector2d toCell(const Eigen::Vector2d& world) const noexcept { return world / resolution_; }
  /// Nearest cell of a world point.
  [[nodiscard]] CellIndex cellOf(const Eigen::Vector2d& world) const noexcept;

  /// Grows so that `box` is stored; existing cells keep their values.
  void growToContain(const CellBox& box);

  /// One scan's update from the laser's world position to each endpoint.
  void applyScan(const Eigen::Vector2d& origin_world, std::span<const Eigen::Vector2d> endpoints_world);

  /// Sets one cell directly (tests, loading a saved map).
  void setLogOdds(CellIndex c, float log_odds);

  /// Row-major storage of the bounds box, for exports and matching.
  [[nodiscard]] std::span<const float> probabilities() const noexcept { return probability_; }
  [[nodiscard]] std::span<const float> logOddsValues() const noexcept { return log_odds_; }
  [[nodiscard]] std::size_t memoryBytes() const noexcept;

  /// Row-major offset of a stored cell; the caller checks bounds().contains.
  [[nodiscard]] std::size_t offsetOf(CellIndex c) const noexcept {
    return static_cast<std::size_t>(c.y - origin_.y) * static_cast<std::size_t>(width_) +
           static_cast<std::size_t>(c.x - origin_.x);
  }

 private:
  void markFree(std::size_t offset) noexcept;
  void markOccupied(std::size_t offset) noexcept;
  void store(std::size_t offset, float log_odds) noexcept;

  LogOddsGridOptions options_;
  double resolution_;
  float free_update_;
  float occupied_update_;
  CellIndex origin_{};  ///< index of the stored cell at offset 0
  int width_{0};
  int height_{0};
  std::vector<float> log_odds_;
  std::vector<float> probability_;
  /// Per-cell stamp of the last scan that updated it (see applyScan).
  std::vector<std::uint32_t> stamp_;
  std::vector<std::uint8_t> known_;
  std::uint32_t scan_stamp_{0};
};

}  // namespace usard::slam
