#include "usard/core/slam/compact_grid.hpp"

#include <algorithm>
#include <cmath>

namespace usard::slam {

CompactGrid::CompactGrid(const LogOddsGrid& grid) : options_(grid.options()), resolution_(grid.resolution()) {
  const float min_l = options_.min_log_odds;
  const float max_l = options_.max_log_odds;
  const float step = (max_l - min_l) / 254.0F;
  probability_of_code_[kUnknown] = options_.unknown_match_probability;
  log_odds_of_code_[kUnknown] = 0.0F;
  for (int code = 1; code < 256; ++code) {
    const float l = min_l + static_cast<float>(code - 1) * step;
    log_odds_of_code_[static_cast<std::size_t>(code)] = l;
    probability_of_code_[static_cast<std::size_t>(code)] = 1.0F / (1.0F + std::exp(-l));
  }
  if (grid.empty()) return;
  // The box of observed cells: a grown grid's margins were never seen.
  const CellBox g = grid.bounds();
  bool any = false;
  for (int y = g.min.y; y <= g.max.y; ++y) {
    for (int x = g.min.x; x <= g.max.x; ++x) {
      if (!grid.isKnown({x, y})) continue;
      if (!any) box_ = {{x, y}, {x, y}};
      any = true;
      box_.min = {std::min(box_.min.x, x), std::min(box_.min.y, y)};
      box_.max = {std::max(box_.max.x, x), std::max(box_.max.y, y)};
    }
  }
  if (!any) return;
  blocks_x_ = (box_.width() + kBlockCells - 1) >> kBlockShift;
  blocks_y_ = (box_.height() + kBlockCells - 1) >> kBlockShift;
  block_index_.assign(static_cast<std::size_t>(blocks_x_) * static_cast<std::size_t>(blocks_y_), -1);
  constexpr std::size_t kBlockSize = std::size_t{1} << (2 * kBlockShift);
  // Two passes: which blocks hold an observed cell, then their cells, so
  // that cells_ is allocated once at its final size.
  std::int32_t blocks = 0;
  for (int by = 0; by < blocks_y_; ++by) {
    for (int bx = 0; bx < blocks_x_; ++bx) {
      bool observed = false;
      for (int iy = 0; iy < kBlockCells && !observed; ++iy) {
        for (int ix = 0; ix < kBlockCells && !observed; ++ix) {
          observed = grid.isKnown({box_.min.x + (bx << kBlockShift) + ix, box_.min.y + (by << kBlockShift) + iy});
        }
      }
      if (observed) {
        block_index_[static_cast<std::size_t>(by) * static_cast<std::size_t>(blocks_x_) +
                     static_cast<std::size_t>(bx)] = blocks++;
      }
    }
  }
  cells_.assign(static_cast<std::size_t>(blocks) * kBlockSize, kUnknown);
  for (int by = 0; by < blocks_y_; ++by) {
    for (int bx = 0; bx < blocks_x_; ++bx) {
      const std::int32_t block = block_index_[static_cast<std::size_t>(by) * static_cast<std::size_t>(blocks_x_) +
                                              static_cast<std::size_t>(bx)];
      if (block < 0) continue;
      std::uint8_t* out = &cells_[static_cast<std::size_t>(block) * kBlockSize];
      for (int iy = 0; iy < kBlockCells; ++iy) {
        for (int ix = 0; ix < kBlockCells; ++ix) {
          const CellIndex c{box_.min.x + (bx << kBlockShift) + ix, box_.min.y + (by << kBlockShift) + iy};
          if (!grid.isKnown(c)) continue;
          ++known_cells_;
          const float scaled = (std::clamp(grid.logOdds(c), min_l, max_l) - min_l) / step;
          out[(iy << kBlockShift) + ix] = static_cast<std::uint8_t>(1 + std::lround(scaled));
        }
      }
    }
  }
}

std::size_t CompactGrid::memoryBytes() const noexcept {
  return sizeof(*this) + block_index_.capacity() * sizeof(std::int32_t) + cells_.capacity();
}

}  // namespace usard::slam
