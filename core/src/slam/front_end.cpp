#include "usard/core/slam/front_end.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>

#include "usard/core/slam/branch_and_bound_matcher.hpp"

namespace usard::slam {

void rangesToPoints(std::span<const float> ranges, double angle_min_rad, double angle_increment_rad, double min_range_m,
                    double max_range_m, const Pose2D& laser_in_robot, std::vector<Eigen::Vector2d>& points_robot) {
  points_robot.clear();
  const double c = std::cos(laser_in_robot.yaw);
  const double s = std::sin(laser_in_robot.yaw);
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    const double r = ranges[i];
    if (!(r >= min_range_m && r <= max_range_m)) continue;  // also drops NaN
    const double a = angle_min_rad + angle_increment_rad * static_cast<double>(i);
    const double lx = r * std::cos(a);
    const double ly = r * std::sin(a);
    points_robot.emplace_back(c * lx - s * ly + laser_in_robot.x, s * lx + c * ly + laser_in_robot.y);
  }
}

Pose2D compose(const Pose2D& a, const Pose2D& delta) noexcept {
  const double c = std::cos(a.yaw);
  const double s = std::sin(a.yaw);
  return {a.x + c * delta.x - s * delta.y, a.y + s * delta.x + c * delta.y, normalizeAngle(a.yaw + delta.yaw)};
}

Pose2D between(const Pose2D& a, const Pose2D& b) noexcept {
  const double c = std::cos(a.yaw);
  const double s = std::sin(a.yaw);
  const double dx = b.x - a.x;
  const double dy = b.y - a.y;
  return {c * dx + s * dy, -s * dx + c * dy, normalizeAngle(b.yaw - a.yaw)};
}

MultiResolutionMap::MultiResolutionMap(const LogOddsGridOptions& finest, int levels) {
  for (int k = 0; k < std::max(1, levels); ++k) {
    LogOddsGridOptions grid = finest;
    grid.resolution_m = finest.resolution_m * std::ldexp(1.0, k);
    grid.growth_margin_cells = std::max(8, finest.growth_margin_cells >> k);
    grids_.emplace_back(grid);
  }
}

void MultiResolutionMap::applyScan(const Eigen::Vector2d& origin_world,
                                   std::span<const Eigen::Vector2d> endpoints_world) {
  for (auto& g : grids_) g.applyScan(origin_world, endpoints_world);
}

MultiResolutionMap MultiResolutionMap::fromFinest(const LogOddsGrid& finest, int levels) {
  MultiResolutionMap out(finest.options(), levels);
  out.grids_.front() = finest;
  if (finest.empty()) return out;
  const CellBox b = finest.bounds();
  const double res = finest.resolution();
  const auto world = [&](int x, int y) { return Eigen::Vector2d{x * res, y * res}; };
  std::vector<float> most_occupied, most_free;
  std::vector<std::uint8_t> known;
  for (int k = 1; k < out.levels(); ++k) {
    LogOddsGrid& coarse = out.grids_[static_cast<std::size_t>(k)];
    // Each fine cell goes to the coarse cell nearest its sample point, as a
    // scan endpoint there would have.
    coarse.growToContain({coarse.cellOf(world(b.min.x, b.min.y)), coarse.cellOf(world(b.max.x, b.max.y))});
    const CellBox cb = coarse.bounds();
    const auto cells = static_cast<std::size_t>(cb.width()) * static_cast<std::size_t>(cb.height());
    most_occupied.assign(cells, 0.0F);
    most_free.assign(cells, 0.0F);
    known.assign(cells, 0);
    for (int y = b.min.y; y <= b.max.y; ++y) {
      for (int x = b.min.x; x <= b.max.x; ++x) {
        if (!finest.isKnown({x, y})) continue;
        const std::size_t i = coarse.offsetOf(coarse.cellOf(world(x, y)));
        const float l = finest.logOdds({x, y});
        known[i] = 1;
        most_occupied[i] = std::max(most_occupied[i], l);
        most_free[i] = std::min(most_free[i], l);
      }
    }
    for (int y = cb.min.y; y <= cb.max.y; ++y) {
      for (int x = cb.min.x; x <= cb.max.x; ++x) {
        const std::size_t i = coarse.offsetOf({x, y});
        if (known[i] != 0) coarse.setLogOdds({x, y}, most_occupied[i] > 0.0F ? most_occupied[i] : most_free[i]);
      }
    }
  }
  return out;
}

std::size_t MultiResolutionMap::memoryBytes() const noexcept {
  std::size_t bytes = 0;
  for (const auto& g : grids_) bytes += g.memoryBytes();
  return bytes;
}

const char* toString(LocalizationState state) noexcept {
  switch (state) {
    case LocalizationState::kMapping: return "mapping";
    case LocalizationState::kTracking: return "tracking";
    case LocalizationState::kRelocalizing: return "relocalizing";
    case LocalizationState::kLost: return "lost";
  }
  return "unknown";
}

TranslationObservability translationObservability(const Eigen::Matrix3d& hessian) noexcept {
  TranslationObservability out;
  Eigen::Matrix2d info = hessian.topLeftCorner<2, 2>();
  if (hessian(2, 2) > 0.0) info -= hessian.topRightCorner<2, 1>() * hessian.bottomLeftCorner<1, 2>() / hessian(2, 2);
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eigen(info);
  if (eigen.info() != Eigen::Success) return out;
  out.weak = std::max(0.0, eigen.eigenvalues()(0));  // ascending
  out.strong = std::max(0.0, eigen.eigenvalues()(1));
  out.weak_direction = eigen.eigenvectors().col(0);
  return out;
}

ScanMatchingFrontEnd::ScanMatchingFrontEnd(const FrontEndOptions& options) : options_(options) {
  active_.push_back(newMap(next_submap_id_++, Pose2D{}));
  if (separateMatching()) matching_.push_back(newMap(kMatchingMapId, Pose2D{}));
}

void ScanMatchingFrontEnd::useFixedMap(const LogOddsGrid& map, const Pose2D& start) {
  options_.grid = map.options();
  options_.submap_scans = 0;
  active_.clear();
  matching_.clear();
  finished_.clear();
  active_.push_back(std::make_shared<Submap>(
      Submap{next_submap_id_++, Pose2D{}, MultiResolutionMap::fromFinest(map, options_.levels), 0, true}));
  buildRelocalizer();
  fixed_map_ = true;
  last_update_pose_.reset();
  mean_score_ = 0.0;
  matched_scans_ = 0;
  relocalize(start);
}

void ScanMatchingFrontEnd::buildRelocalizer() {
  BranchAndBoundOptions search;
  search.linear_window_m = options_.relocalization_linear_window_m;
  search.angular_window_rad = options_.relocalization_angular_window_rad;
  search.min_score = options_.lost_score;
  search.ambiguity_radius_m = options_.relocalization_ambiguity_radius_m;
  search.ambiguity_floor = options_.relocalization_max_ambiguity;
  relocalizer_ = std::make_unique<BranchAndBoundMatcher>(active_.front()->map.level(0), search);
}

void ScanMatchingFrontEnd::resumeMapping(const LogOddsGrid& map, std::span<const Pose2D> guesses) {
  options_.grid = map.options();
  active_.clear();
  finished_.clear();
  // Its origin is set where the scans relocalise: the pose graph takes a
  // submap's origin to be the pose of the first scan inserted into it.
  active_.push_back(std::make_shared<Submap>(
      Submap{next_submap_id_++, Pose2D{}, MultiResolutionMap::fromFinest(map, options_.levels), 0, false}));
  matching_.clear();
  if (separateMatching()) matching_.push_back(std::make_shared<Submap>(*active_.front()));
  buildRelocalizer();
  resume_guesses_.assign(guesses.begin(), guesses.end());
  resuming_ = true;
  fixed_map_ = false;
  last_update_pose_.reset();
  mean_score_ = 0.0;
  matched_scans_ = 0;
  state_ = LocalizationState::kRelocalizing;
  good_in_row_ = 0;
  poor_in_row_ = 0;
}

bool ScanMatchingFrontEnd::relocalizeWhileResuming(std::span<const Eigen::Vector2d> points_robot, const Pose2D& guess,
                                                   FrontEndResult& out) {
  out.matched_against = {active_.front()->id, active_.front()->origin};
  out.searched = true;
  ++searches_;
  MatchResult match;
  double fit = 0.0;
  if (points_robot.size() >= 3) {
    if (good_in_row_ == 0) {
      // The first find: the best of the prediction and every guess.
      std::vector<Pose2D> starts{guess};
      starts.insert(starts.end(), resume_guesses_.begin(), resume_guesses_.end());
      for (const Pose2D& start : starts) {
        const MatchResult m = relocalizeAround(points_robot, start);
        const double f = m.valid ? relocalizer_->scoreAt(points_robot, m.pose) : 0.0;
        if (m.valid && f > fit) {
          match = m;
          fit = f;
        }
      }
    } else {
      // A second find must agree with the first moved by the prediction.
      match = relocalizeAround(points_robot, guess);
      if (match.valid && (std::hypot(match.pose.x - guess.x, match.pose.y - guess.y) > 0.3 ||
                          std::fabs(normalizeAngle(match.pose.yaw - guess.yaw)) > 0.2)) {
        match.valid = false;
      }
      fit = match.valid ? relocalizer_->scoreAt(points_robot, match.pose) : 0.0;
    }
  }
  const bool good = match.valid && fit >= options_.lost_score;
  good_in_row_ = good ? good_in_row_ + 1 : 0;
  pose_ = good ? match.pose : guess;
  out.matched = good;
  out.score = fit;
  out.iterations = match.iterations;
  out.pose.pose = pose_;
  if (good) out.pose.covariance = match.covariance;
  if (good_in_row_ < options_.found_after_scans) return false;
  // Found: map on from here. The relocaliser's pyramid is not needed again.
  resuming_ = false;
  resume_guesses_.clear();
  relocalizer_.reset();
  state_ = LocalizationState::kMapping;
  active_.front()->origin = pose_;
  return true;
}

void ScanMatchingFrontEnd::relocalize(const Pose2D& start) {
  pose_ = start;
  if (!fixed_map_) return;
  state_ = LocalizationState::kRelocalizing;
  good_in_row_ = 0;
  poor_in_row_ = 0;
}

MatchResult ScanMatchingFrontEnd::relocalizeAround(std::span<const Eigen::Vector2d> points, const Pose2D& guess) const {
  MatchResult result;
  result.pose = guess;
  const auto found = relocalizer_->match(points, guess);
  if (!found || found->runner_up_score >= options_.relocalization_max_ambiguity * found->score) return result;
  return matchMultiResolution(points, found->pose);
}

void ScanMatchingFrontEnd::trackLocalization(bool good) noexcept {
  if (state_ == LocalizationState::kTracking) {
    poor_in_row_ = good ? 0 : poor_in_row_ + 1;
    if (poor_in_row_ >= options_.lost_after_scans) {
      state_ = LocalizationState::kLost;
      good_in_row_ = 0;
    }
    return;
  }
  good_in_row_ = good ? good_in_row_ + 1 : 0;
  if (good_in_row_ >= options_.found_after_scans) {
    state_ = LocalizationState::kTracking;
    poor_in_row_ = 0;
  }
}

FrontEndResult ScanMatchingFrontEnd::addScanOnFixedMap(std::span<const Eigen::Vector2d> points_robot,
                                                       const Pose2D& guess) {
  FrontEndResult out;
  out.matched_against = {active_.front()->id, active_.front()->origin};
  MatchResult match;
  if (points_robot.size() >= 3) {
    if (state_ == LocalizationState::kTracking) {
      match = matchMultiResolution(points_robot, guess);
      if (options_.search_enabled && (!match.valid || match.score < options_.lost_score)) {
        const MatchResult searched = searchAround(points_robot, guess);
        out.searched = true;
        ++searches_;
        if (searched.valid && (!match.valid || searched.score > match.score)) match = searched;
      }
    } else {
      match = relocalizeAround(points_robot, guess);
      out.searched = true;
      ++searches_;
      // A second relocalisation must agree with the first one moved by the
      // predicted motion (the caller restarts its prediction at pose()).
      if (match.valid && good_in_row_ > 0 &&
          (std::hypot(match.pose.x - guess.x, match.pose.y - guess.y) > 0.3 ||
           std::fabs(normalizeAngle(match.pose.yaw - guess.yaw)) > 0.2)) {
        match.valid = false;
        good_in_row_ = 0;
      }
    }
  }
  // The fraction of endpoints on the map's walls: unlike the match score,
  // endpoints past the map's edge count nothing.
  const double fit = match.valid ? relocalizer_->scoreAt(points_robot, match.pose) : 0.0;
  const bool good = match.valid && fit >= options_.lost_score;
  trackLocalization(good);
  pose_ = good ? match.pose : guess;  // dead reckoning while the match is poor
  out.matched = good;
  out.score = fit;
  out.iterations = match.iterations;
  out.pose.pose = pose_;
  if (good) out.pose.covariance = match.covariance;
  return out;
}

std::shared_ptr<Submap> ScanMatchingFrontEnd::newMap(int id, const Pose2D& origin) const {
  return std::make_shared<Submap>(Submap{id, origin, MultiResolutionMap(options_.grid, options_.levels), 0, false});
}

std::size_t ScanMatchingFrontEnd::memoryBytes() const noexcept {
  std::size_t bytes = 0;
  for (const auto& s : active_) bytes += s->map.memoryBytes();
  for (const auto& s : matching_) bytes += s->map.memoryBytes();
  return bytes;
}

std::vector<std::shared_ptr<const Submap>> ScanMatchingFrontEnd::takeFinishedSubmaps() {
  std::vector<std::shared_ptr<const Submap>> out;
  out.swap(finished_);
  return out;
}

std::shared_ptr<const Submap> ScanMatchingFrontEnd::popFinishedSubmap() {
  if (finished_.empty()) return nullptr;
  std::shared_ptr<const Submap> oldest = std::move(finished_.front());
  finished_.erase(finished_.begin());
  return oldest;
}

std::size_t ScanMatchingFrontEnd::insertScan(std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose,
                                             std::array<std::pair<int, Pose2D>, 2>* into) {
  world_points_.clear();
  const double c = std::cos(pose.yaw);
  const double s = std::sin(pose.yaw);
  for (const auto& p : points_robot) {
    world_points_.emplace_back(c * p.x() - s * p.y() + pose.x, s * p.x() + c * p.y() + pose.y);
  }
  const Pose2D laser = compose(pose, options_.laser_in_robot);
  std::size_t n = 0;
  insertInto(active_, options_.submap_scans, true, pose, {laser.x, laser.y}, into, n);
  if (separateMatching()) {
    std::size_t unused = 0;
    insertInto(matching_, options_.matching_scans, false, pose, {laser.x, laser.y}, nullptr, unused);
  }
  return n;
}

void ScanMatchingFrontEnd::insertInto(std::vector<std::shared_ptr<Submap>>& maps, int half, bool submaps,
                                      const Pose2D& pose, const Eigen::Vector2d& laser,
                                      std::array<std::pair<int, Pose2D>, 2>* into, std::size_t& n) {
  if (half > 0 && maps.back()->scans >= half) {
    maps.push_back(newMap(submaps ? next_submap_id_++ : kMatchingMapId, pose));
  }
  for (auto& map : maps) {
    map->map.applyScan(laser, world_points_);
    ++map->scans;
    if (into != nullptr && n < into->size()) (*into)[n] = {map->id, map->origin};
    ++n;
  }
  if (half > 0 && maps.front()->scans >= 2 * half) {
    if (submaps) {
      maps.front()->finished = true;
      finished_.push_back(maps.front());
    }
    maps.erase(maps.begin());
  }
}

void ScanMatchingFrontEnd::constrainObservableDirections(MatchResult& match, const Pose2D& guess, FrontEndResult& out) {
  const TranslationObservability o = translationObservability(match.hessian);
  if (o.ratio() >= options_.degenerate_ratio) return;
  if (!(o.strong > 0.0) && match.hessian(2, 2) <= 0.0) return;  // nothing observed at all
  // Along the weak direction the match is noise: keep the prediction there
  // (odometry carries it), and the match across it.
  const Eigen::Vector2d& v = o.weak_direction;
  const Eigen::Vector2d moved{match.pose.x - guess.x, match.pose.y - guess.y};
  const double along = v.dot(moved);
  match.pose.x -= along * v.x();
  match.pose.y -= along * v.y();
  // The covariance along it is the odometry's over the predicted step.
  const double step = std::hypot(guess.x - pose_.x, guess.y - pose_.y);
  const double sigma = options_.degenerate_sigma_floor_m + options_.degenerate_sigma_fraction * step;
  Eigen::Matrix2d xy = match.covariance.topLeftCorner<2, 2>();
  const double variance_along = v.dot(xy * v);
  if (sigma * sigma > variance_along) xy += (sigma * sigma - variance_along) * v * v.transpose();
  match.covariance.topLeftCorner<2, 2>() = xy;
  match.valid = true;  // a partial match: the observed directions are good
  out.degenerate = true;
  ++degenerate_;
}

MatchResult ScanMatchingFrontEnd::matchMultiResolution(std::span<const Eigen::Vector2d> points,
                                                       const Pose2D& guess) const {
  MatchResult result;
  result.pose = guess;
  ScanMatcherOptions matcher = options_.matcher;
  if (matcher.prior_translation_weight > 0.0 || matcher.prior_rotation_weight > 0.0) matcher.prior_pose = guess;
  const MultiResolutionMap& map = matchingMap();
  for (int k = map.levels() - 1; k >= 0; --k) {
    matcher.max_iterations = k == 0 ? options_.fine_iterations : options_.coarse_iterations;
    const MatchResult level = matchScan(map.level(k), points, result.pose, matcher);
    // A coarse level with no gradient: try the finer one. One with some
    // (a corridor's walls but not its length) moved the pose in those.
    if (!level.valid && !level.partial && k > 0) continue;
    result.iterations += level.iterations;
    const int total = result.iterations;
    result = level;
    result.iterations = total;
  }
  return result;
}

MatchResult ScanMatchingFrontEnd::searchAround(std::span<const Eigen::Vector2d> points, const Pose2D& guess) {
  // An exhaustive search of the window on the finest level, pruned by
  // branch and bound, then Gauss-Newton from its best pose. The pyramid is
  // only as deep as the window needs, and only over the cells the window
  // reaches: over a whole building's map it cost 40 ms.
  const LogOddsGrid& finest = matchingMap().level(0);
  if (!search_matcher_) {
    BranchAndBoundOptions search;
    search.linear_window_m = options_.search_linear_window_m;
    search.angular_window_rad = options_.search_angular_window_rad;
    search.min_score = 0.0;
    search.ambiguity_radius_m = options_.search_ambiguity_radius_m;
    search.ambiguity_floor = options_.search_max_ambiguity;
    const int window_cells = static_cast<int>(std::ceil(2.0 * search.linear_window_m / options_.grid.resolution_m)) + 1;
    search.depth = 1;
    while ((1 << (search.depth - 1)) < window_cells) ++search.depth;
    search_matcher_ = std::make_unique<BranchAndBoundMatcher>(
        finest, search, BranchAndBoundMatcher::searchRegion(finest.resolution(), search, points, guess));
  } else {
    search_matcher_->rebuild(
        finest, BranchAndBoundMatcher::searchRegion(finest.resolution(), search_matcher_->options(), points, guess));
  }
  MatchResult winner;
  winner.pose = guess;
  const auto found = search_matcher_->match(points, guess);
  if (found && options_.search_ambiguity_radius_m > 0.0 &&
      found->runner_up_score >= options_.search_max_ambiguity * found->score) {
    ++ambiguous_searches_;
    return winner;  // invalid: the caller keeps its own match
  }
  if (found) winner = matchMultiResolution(points, found->pose);
  return winner;
}

FrontEndResult ScanMatchingFrontEnd::addScan(std::span<const Eigen::Vector2d> points_robot,
                                             const std::optional<Pose2D>& prediction) {
  const Pose2D guess = prediction.value_or(pose_);
  if (fixed_map_) return addScanOnFixedMap(points_robot, guess);
  FrontEndResult out;
  if (resuming_) {
    if (!relocalizeWhileResuming(points_robot, guess, out)) return out;
    // Relocalised on this scan: it is the first one mapped from here.
  } else if (matchingMap().empty() || points_robot.size() < 3) {
    pose_ = guess;
    out.pose.pose = guess;
  } else {
    out.matched_against = {active_.front()->id, active_.front()->origin};
    MatchResult match = matchMultiResolution(points_robot, guess);
    const bool poor = !match.valid || (matched_scans_ >= 3 && match.score < options_.search_score_ratio * mean_score_);
    if (options_.search_enabled && poor) {
      const MatchResult searched = searchAround(points_robot, guess);
      out.searched = true;
      ++searches_;
      if (searched.valid && (!match.valid || searched.score > match.score)) match = searched;
    }
    if ((match.valid || match.partial) && options_.degenerate_ratio > 0.0) {
      constrainObservableDirections(match, guess, out);
    }
    if (match.valid) {
      pose_ = match.pose;
      out.matched = true;
      out.score = match.score;
      out.iterations = match.iterations;
      out.pose.covariance = match.covariance;
      // The mean follows the map's typical agreement, slowly.
      mean_score_ = matched_scans_ == 0 ? match.score : 0.9 * mean_score_ + 0.1 * match.score;
      ++matched_scans_;
    } else {
      pose_ = guess;
    }
    out.pose.pose = pose_;
  }
  const bool moved =
      !last_update_pose_ ||
      std::hypot(pose_.x - last_update_pose_->x, pose_.y - last_update_pose_->y) > options_.update_distance_m ||
      std::fabs(normalizeAngle(pose_.yaw - last_update_pose_->yaw)) > options_.update_angle_rad;
  const bool confirmed = matchingMap().empty() || (out.matched && out.score >= options_.min_insert_score);
  if (moved && points_robot.size() >= 3 && !confirmed) {
    out.unconfirmed = true;
    ++unconfirmed_;
  } else if (moved && points_robot.size() >= 3) {
    out.inserted_count = insertScan(points_robot, pose_, &out.inserted_into);
    last_update_pose_ = pose_;
    out.map_updated = true;
  }
  return out;
}

}  // namespace usard::slam
