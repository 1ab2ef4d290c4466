#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "usard/core/slam/log_odds_grid.hpp"

namespace usard::slam {

/// A finished (frozen) grid, kept for matching only: each observed cell's
/// log-odds in 8 bits, stored in 16x16-cell blocks of which only those with
/// an observed cell exist. About 1 byte per observed cell, where a
/// LogOddsGrid holds 13 per cell of its box, growth margins included: what
/// keeps a long mission's finished submaps within a few times the map.
///
/// Log-odds are quantised linearly over [min_log_odds, max_log_odds] in 254
/// steps (0.03 for the default ±4, at most 0.004 in probability); code 0 is
/// "never observed".
class CompactGrid {
 public:
  static constexpr int kBlockShift = 4;
  static constexpr int kBlockCells = 1 << kBlockShift;
  static constexpr std::uint8_t kUnknown = 0;

  /// The observed cells of `grid`, quantised.
  explicit CompactGrid(const LogOddsGrid& grid);

  [[nodiscard]] double resolution() const noexcept { return resolution_; }
  [[nodiscard]] const LogOddsGridOptions& options() const noexcept { return options_; }
  /// The box of observed cells (min > max when none was).
  [[nodiscard]] const CellBox& bounds() const noexcept { return box_; }
  [[nodiscard]] bool empty() const noexcept { return known_cells_ == 0; }
  [[nodiscard]] std::size_t knownCells() const noexcept { return known_cells_; }

  /// The cell's code: kUnknown, or 1..255 for an observed cell.
  [[nodiscard]] std::uint8_t code(CellIndex c) const noexcept {
    if (!box_.contains(c)) return kUnknown;
    const int bx = (c.x - box_.min.x) >> kBlockShift;
    const int by = (c.y - box_.min.y) >> kBlockShift;
    const std::int32_t block =
        block_index_[static_cast<std::size_t>(by) * static_cast<std::size_t>(blocks_x_) + static_cast<std::size_t>(bx)];
    if (block < 0) return kUnknown;
    const int ix = (c.x - box_.min.x) & (kBlockCells - 1);
    const int iy = (c.y - box_.min.y) & (kBlockCells - 1);
    return cells_[(static_cast<std::size_t>(block) << (2 * kBlockShift)) +
                  static_cast<std::size_t>((iy << kBlockShift) + ix)];
  }
  [[nodiscard]] bool isKnown(CellIndex c) const noexcept { return code(c) != kUnknown; }
  /// What matching sees: the cell's probability, unknown_match_probability
  /// for a cell never observed (as LogOddsGrid::probability).
  [[nodiscard]] float probability(CellIndex c) const noexcept { return probability_of_code_[code(c)]; }
  [[nodiscard]] float logOdds(CellIndex c) const noexcept { return log_odds_of_code_[code(c)]; }
  [[nodiscard]] float probabilityOfCode(std::uint8_t code) const noexcept { return probability_of_code_[code]; }

  [[nodiscard]] std::size_t memoryBytes() const noexcept;

 private:
  LogOddsGridOptions options_;
  double resolution_;
  CellBox box_{{0, 0}, {-1, -1}};
  int blocks_x_{0};
  int blocks_y_{0};
  std::size_t known_cells_{0};
  /// Per block of the box, row-major: its index in cells_, or -1.
  std::vector<std::int32_t> block_index_;
  std::vector<std::uint8_t> cells_;
  std::array<float, 256> probability_of_code_{};
  std::array<float, 256> log_odds_of_code_{};
};

}  // namespace usard::slam
