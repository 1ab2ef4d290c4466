#include "usard/core/slam/log_odds_grid.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace usard::slam {
namespace {

float logit(double p) {
  return static_cast<float>(std::log(p / (1.0 - p)));
}

float probabilityOf(float log_odds) {
  return 1.0F / (1.0F + std::exp(-log_odds));
}

int floorDiv(int value, int step) {
  const int q = value / step;
  return (value % step != 0 && value < 0) ? q - 1 : q;
}

}  // namespace

LogOddsGrid::LogOddsGrid(const LogOddsGridOptions& options)
    : options_(options),
      resolution_(options.resolution_m),
      free_update_(logit(options.free_probability)),
      occupied_update_(logit(options.occupied_probability)) {}

CellBox LogOddsGrid::bounds() const noexcept {
  return {origin_, {origin_.x + width_ - 1, origin_.y + height_ - 1}};
}

std::size_t LogOddsGrid::knownCells() const noexcept {
  return static_cast<std::size_t>(std::count(known_.begin(), known_.end(), std::uint8_t{1}));
}

float LogOddsGrid::logOdds(CellIndex c) const noexcept {
  return bounds().contains(c) ? log_odds_[offsetOf(c)] : 0.0F;
}

float LogOddsGrid::probability(CellIndex c) const noexcept {
  return bounds().contains(c) ? probability_[offsetOf(c)] : options_.unknown_match_probability;
}

bool LogOddsGrid::isKnown(CellIndex c) const noexcept {
  return bounds().contains(c) && known_[offsetOf(c)] != 0;
}

CellIndex LogOddsGrid::cellOf(const Eigen::Vector2d& world) const noexcept {
  const Eigen::Vector2d c = toCell(world);
  return {static_cast<int>(std::floor(c.x() + 0.5)), static_cast<int>(std::floor(c.y() + 0.5))};
}

std::size_t LogOddsGrid::memoryBytes() const noexcept {
  return log_odds_.capacity() * sizeof(float) + probability_.capacity() * sizeof(float) +
         stamp_.capacity() * sizeof(std::uint32_t) + known_.capacity();
}

void LogOddsGrid::growToContain(const CellBox& box) {
  if (!empty() && bounds().contains(box.min) && bounds().contains(box.max)) return;
  // Round out to whole blocks plus a margin, so the robot drives a while
  // before the next growth. A side that must grow grows by a quarter of the
  // map at least: the copy then costs O(1) per cell over the mission.
  const int block = std::max(1, options_.growth_margin_cells);
  CellBox want = box;
  if (empty()) {
    want.min = {want.min.x - block, want.min.y - block};
    want.max = {want.max.x + block, want.max.y + block};
  } else {
    const CellBox have = bounds();
    const int grow_x = std::max(block, width_ / 4), grow_y = std::max(block, height_ / 4);
    want.min = {box.min.x < have.min.x ? box.min.x - grow_x : have.min.x,
                box.min.y < have.min.y ? box.min.y - grow_y : have.min.y};
    want.max = {box.max.x > have.max.x ? box.max.x + grow_x : have.max.x,
                box.max.y > have.max.y ? box.max.y + grow_y : have.max.y};
  }
  want.min = {floorDiv(want.min.x, block) * block, floorDiv(want.min.y, block) * block};
  want.max = {(floorDiv(want.max.x, block) + 1) * block - 1, (floorDiv(want.max.y, block) + 1) * block - 1};
  if (!empty()) {
    // Never shrink what is stored.
    want.min = {std::min(want.min.x, origin_.x), std::min(want.min.y, origin_.y)};
    want.max = {std::max(want.max.x, bounds().max.x), std::max(want.max.y, bounds().max.y)};
  }
  const std::size_t cells = static_cast<std::size_t>(want.width()) * static_cast<std::size_t>(want.height());
  std::vector<float> log_odds(cells, 0.0F);
  std::vector<float> probability(cells, options_.unknown_match_probability);
  std::vector<std::uint32_t> stamp(cells, 0U);
  std::vector<std::uint8_t> known(cells, 0U);
  for (int row = 0; row < height_; ++row) {
    const auto from = static_cast<std::size_t>(row) * static_cast<std::size_t>(width_);
    const auto to = static_cast<std::size_t>(origin_.y + row - want.min.y) * static_cast<std::size_t>(want.width()) +
                    static_cast<std::size_t>(origin_.x - want.min.x);
    std::copy_n(log_odds_.begin() + static_cast<std::ptrdiff_t>(from), width_,
                log_odds.begin() + static_cast<std::ptrdiff_t>(to));
    std::copy_n(probability_.begin() + static_cast<std::ptrdiff_t>(from), width_,
                probability.begin() + static_cast<std::ptrdiff_t>(to));
    std::copy_n(stamp_.begin() + static_cast<std::ptrdiff_t>(from), width_,
                stamp.begin() + static_cast<std::ptrdiff_t>(to));
    std::copy_n(known_.begin() + static_cast<std::ptrdiff_t>(from), width_,
                known.begin() + static_cast<std::ptrdiff_t>(to));
  }
  log_odds_ = std::move(log_odds);
  probability_ = std::move(probability);
  stamp_ = std::move(stamp);
  known_ = std::move(known);
  origin_ = want.min;
  width_ = want.width();
  height_ = want.height();
}

void LogOddsGrid::store(std::size_t offset, float log_odds) noexcept {
  log_odds = std::clamp(log_odds, options_.min_log_odds, options_.max_log_odds);
  log_odds_[offset] = log_odds;
  probability_[offset] = probabilityOf(log_odds);
  known_[offset] = 1U;
}

void LogOddsGrid::setLogOdds(CellIndex c, float log_odds) {
  growToContain({c, c});
  store(offsetOf(c), log_odds);
}

// Stamps: scan_stamp_ + 1 marks "freed by this scan", + 2 "occupied by this
// scan". A cell is freed at most once per scan, and occupied at most once,
// undoing its free update of the same scan first.
void LogOddsGrid::markFree(std::size_t offset) noexcept {
  if (stamp_[offset] >= scan_stamp_ + 1) return;
  stamp_[offset] = scan_stamp_ + 1;
  store(offset, log_odds_[offset] + free_update_);
}

void LogOddsGrid::markOccupied(std::size_t offset) noexcept {
  if (stamp_[offset] >= scan_stamp_ + 2) return;
  float value = log_odds_[offset];
  // Undo this scan's free update. The clamp may have eaten part of it; undoing
  // the full step is what hector does and errs towards occupied.
  if (stamp_[offset] == scan_stamp_ + 1) value -= free_update_;
  stamp_[offset] = scan_stamp_ + 2;
  store(offset, value + occupied_update_);
}

void LogOddsGrid::applyScan(const Eigen::Vector2d& origin_world, std::span<const Eigen::Vector2d> endpoints_world) {
  if (endpoints_world.empty()) return;
  const CellIndex start = cellOf(origin_world);
  CellBox box{start, start};
  for (const auto& p : endpoints_world) {
    const CellIndex c = cellOf(p);
    box.min = {std::min(box.min.x, c.x), std::min(box.min.y, c.y)};
    box.max = {std::max(box.max.x, c.x), std::max(box.max.y, c.y)};
  }
  growToContain(box);
  const auto stride = static_cast<std::ptrdiff_t>(width_);
  for (const auto& p : endpoints_world) {
    const CellIndex end = cellOf(p);
    // Integer Bresenham over offsets: every cell but the endpoint is free.
    const int dx = end.x - start.x;
    const int dy = end.y - start.y;
    const int ax = std::abs(dx);
    const int ay = std::abs(dy);
    const std::ptrdiff_t step_x = dx >= 0 ? 1 : -1;
    const std::ptrdiff_t step_y = dy >= 0 ? stride : -stride;
    const bool x_major = ax >= ay;
    const int steps = x_major ? ax : ay;
    const std::ptrdiff_t major = x_major ? step_x : step_y;
    const std::ptrdiff_t minor = x_major ? step_y : step_x;
    const int d_major = x_major ? ax : ay;
    const int d_minor = x_major ? ay : ax;
    auto offset = static_cast<std::ptrdiff_t>(offsetOf(start));
    int error = d_major / 2;
    for (int k = 0; k < steps; ++k) {
      markFree(static_cast<std::size_t>(offset));
      offset += major;
      error -= d_minor;
      if (error < 0) {
        offset += minor;
        error += d_major;
      }
    }
    markOccupied(offsetOf(end));
  }
  scan_stamp_ += 3;
}

}  // namespace usard::slam
