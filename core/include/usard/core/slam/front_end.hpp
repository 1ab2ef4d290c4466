#pragma once

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

#include "usard/core/pose.hpp"
#include "usard/core/slam/branch_and_bound_matcher.hpp"
#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/core/slam/scan_matcher.hpp"

namespace usard::slam {

/// Endpoints in the robot frame from a planar range scan. Ranges outside
/// [min_range, max_range] (and NaN) are dropped: max-range readings carve no
/// free space, as in hector.
void rangesToPoints(std::span<const float> ranges, double angle_min_rad, double angle_increment_rad, double min_range_m,
                    double max_range_m, const Pose2D& laser_in_robot, std::vector<Eigen::Vector2d>& points_robot);

/// Applies `delta` (in a's frame) to `a`.
[[nodiscard]] Pose2D compose(const Pose2D& a, const Pose2D& delta) noexcept;
/// The motion from a to b, in a's frame.
[[nodiscard]] Pose2D between(const Pose2D& a, const Pose2D& b) noexcept;

/// One map at several resolutions: level k has the finest resolution times
/// 2^k, and every level is updated from the scan itself (not downsampled).
class MultiResolutionMap {
 public:
  MultiResolutionMap(const LogOddsGridOptions& finest, int levels);
  /// A pyramid over a loaded map: coarser cells take the most occupied of
  /// the finer cells they cover (as a scan would have marked them), else the
  /// freest known one.
  static MultiResolutionMap fromFinest(const LogOddsGrid& finest, int levels);
  [[nodiscard]] int levels() const noexcept { return static_cast<int>(grids_.size()); }
  [[nodiscard]] const LogOddsGrid& level(int k) const noexcept { return grids_[static_cast<std::size_t>(k)]; }
  [[nodiscard]] bool empty() const noexcept { return grids_.front().empty(); }
  void applyScan(const Eigen::Vector2d& origin_world, std::span<const Eigen::Vector2d> endpoints_world);
  [[nodiscard]] std::size_t memoryBytes() const noexcept;

 private:
  std::vector<LogOddsGrid> grids_;
};

/// A local map built from a run of consecutive scans (Cartographer's
/// submap): matched against while active, then frozen for loop closure.
struct Submap {
  int id{0};
  /// The front-end pose of the robot when the submap was started.
  Pose2D origin;
  MultiResolutionMap map;
  int scans{0};
  bool finished{false};
};

struct FrontEndOptions {
  LogOddsGridOptions grid{};
  /// Pyramid levels; level k has resolution grid.resolution_m * 2^k.
  int levels{3};
  ScanMatcherOptions matcher{};
  /// Gauss-Newton iterations on the coarser levels and on the finest one.
  int coarse_iterations{5};
  int fine_iterations{10};
  /// The map is updated only after this much motion since its last update
  /// (hector's node defaults).
  double update_distance_m{0.4};
  double update_angle_rad{0.9};
  /// Where the laser sits on the robot (its rays start there).
  Pose2D laser_in_robot{};
  /// Correlative search around the prediction when Gauss-Newton ends on a
  /// poor score: a robot that turned or slipped more than the matcher's
  /// basin of convergence (the CARMEN logs move up to 1 m and 35 degrees
  /// between stored scans, with odometry off by up to 0.4 m and 25 degrees).
  bool search_enabled{true};
  double search_linear_window_m{0.6};
  double search_angular_window_rad{0.45};
  /// Search when the score is below this fraction of the recent mean.
  double search_score_ratio{0.85};
  /// A search result is used only when it is unambiguous: no pose farther
  /// than search_ambiguity_radius_m from it scores search_max_ambiguity of
  /// its score. In a corridor every pose along it scores alike, and taking
  /// the best of them moved the robot by up to the window (0 radius: no
  /// test). Measured on generated buildings 1001-1010 and Intel/ACES:
  /// a rival within 1% of the best over 0.5 m away.
  double search_ambiguity_radius_m{0.5};
  double search_max_ambiguity{0.99};
  /// Degenerate scenes (a long featureless corridor): when the match's
  /// translation information, with the yaw marginalised out, is weaker in
  /// one direction than this fraction of the other, the match has nothing
  /// to say along it. The pose keeps the prediction's component along that
  /// direction and the match's across it, and its covariance along it is
  /// the odometry's: degenerate_sigma_fraction of the predicted step plus
  /// degenerate_sigma_floor_m. 0 turns the check off.
  double degenerate_ratio{0.0};
  double degenerate_sigma_fraction{0.1};
  double degenerate_sigma_floor_m{0.02};
  /// A scan goes into the map only from a pose its match confirms: a valid
  /// match scoring at least this (the first scan of an empty map excepted).
  /// A scan matched worse is matched but not inserted, so that a pose a bad
  /// prediction led astray does not draw a second copy of the walls.
  double min_insert_score{0.0};
  /// 0: one map for the whole mission, as hector. N > 0: scans go into two
  /// overlapping submaps of 2N inserted scans each, a new one every N, and
  /// the scan is matched against the older (fuller) one; finished submaps
  /// are handed to loop closure.
  int submap_scans{0};
  /// With submaps: 0 matches each scan against the older active submap, as
  /// Cartographer. M > 0 matches it against a map of its own, two
  /// overlapping halves of 2M inserted scans (0 with no submaps: the
  /// whole map), so that the loop-closure submaps can be small without
  /// the front end matching against a handful of scans.
  int matching_scans{0};
  /// Localisation on a fixed map (see useFixedMap): a scan fits when this
  /// fraction of its endpoints lands on the map's walls (within a cell);
  /// lost after lost_after_scans misfits in a row, tracking again after
  /// found_after_scans consistent relocalisations.
  double lost_score{0.6};
  int lost_after_scans{5};
  int found_after_scans{2};
  /// The search window when relocalising from a given pose or when lost.
  double relocalization_linear_window_m{2.0};
  double relocalization_angular_window_rad{3.1416};
  /// A relocalisation is refused when a pose this far from the winner scores
  /// this fraction of it (the map looks the same in two places).
  double relocalization_ambiguity_radius_m{0.5};
  double relocalization_max_ambiguity{0.9};
};

/// The translation's information in a scan match, with the yaw
/// marginalised out (the Schur complement of the 3x3 Gauss-Newton matrix),
/// and its weak direction.
struct TranslationObservability {
  double weak{0.0};    ///< smaller eigenvalue, m^-2
  double strong{0.0};  ///< larger eigenvalue
  Eigen::Vector2d weak_direction{1.0, 0.0};
  [[nodiscard]] double ratio() const noexcept { return strong > 0.0 ? weak / strong : 0.0; }
};
[[nodiscard]] TranslationObservability translationObservability(const Eigen::Matrix3d& hessian) noexcept;

/// What the front end knows about where it is.
enum class LocalizationState : std::uint8_t {
  kMapping,       ///< building the map as it goes
  kTracking,      ///< on a fixed map, matching well
  kRelocalizing,  ///< on a fixed map, searching from a given pose
  kLost,          ///< on a fixed map, no good match for several scans
};
[[nodiscard]] const char* toString(LocalizationState state) noexcept;

struct FrontEndResult {
  PoseWithCovariance2D pose;
  double score{0.0};
  bool map_updated{false};
  bool searched{false};
  bool matched{false};  ///< false for the first scan and an empty map
  /// Matched in a degenerate scene: only the observable directions came
  /// from the match (see FrontEndOptions::degenerate_ratio).
  bool degenerate{false};
  /// Matched too poorly (or not at all) to be inserted, though the robot moved.
  bool unconfirmed{false};
  int iterations{0};
  /// Submaps the scan went into (id, origin); none if the update was gated off.
  std::array<std::pair<int, Pose2D>, 2> inserted_into{};
  std::size_t inserted_count{0};
  /// The submap the scan was matched against (id, origin); id -1 for none.
  std::pair<int, Pose2D> matched_against{-1, {}};
};

/// hector_mapping's front end, with the fixes: the right gradient, an
/// odometry or EKF prediction as the initial guess, a correlative search
/// when the match is poor, a real covariance and a map that grows.
class ScanMatchingFrontEnd {
 public:
  explicit ScanMatchingFrontEnd(const FrontEndOptions& options);

  /// Matches a scan (endpoints in the robot frame) against the map, then
  /// updates the map if the robot moved enough. `prediction` is the pose the
  /// odometry or the EKF expects; without it, the last pose is the guess.
  FrontEndResult addScan(std::span<const Eigen::Vector2d> points_robot, const std::optional<Pose2D>& prediction);

  /// Restarts from a pose, keeping the map.
  void setPose(const Pose2D& pose) noexcept { pose_ = pose; }

  /// Localisation only: matches against `map` from now on and never changes
  /// it. The next scan relocalises around `start` (a wide search). While
  /// relocalising, a caller with its own filter restarts it at pose() after
  /// every matched scan, so that the next prediction starts from there.
  void useFixedMap(const LogOddsGrid& map, const Pose2D& start);
  /// Searches around `start` on the next scans until the pose is found.
  void relocalize(const Pose2D& start);
  /// A mission that restarts: maps on from `map` (the state it saved) once
  /// the scans have relocalised in it. Until then (state kRelocalizing) each
  /// scan is searched for around the prediction and each of `guesses` (the
  /// last pose it saved, the mission's start), nothing is inserted, and a
  /// caller with its own filter restarts it at pose() after every matched
  /// scan. With submaps, `map` is the first submap's content, so that loop
  /// closure can close against what was mapped before the restart.
  void resumeMapping(const LogOddsGrid& map, std::span<const Pose2D> guesses);
  /// True from resumeMapping until the scans have relocalised.
  [[nodiscard]] bool resuming() const noexcept { return resuming_; }
  [[nodiscard]] bool localizationOnly() const noexcept { return fixed_map_; }
  [[nodiscard]] LocalizationState localizationState() const noexcept { return state_; }
  [[nodiscard]] const Pose2D& pose() const noexcept { return pose_; }
  [[nodiscard]] int levels() const noexcept { return active_.front()->map.levels(); }
  /// The map scans are matched against now (the whole map without submaps).
  [[nodiscard]] const LogOddsGrid& map(int level = 0) const noexcept { return matchingMap().level(level); }
  [[nodiscard]] std::size_t memoryBytes() const noexcept;
  /// Submaps finished since the last call, oldest first.
  [[nodiscard]] std::vector<std::shared_ptr<const Submap>> takeFinishedSubmaps();
  /// The oldest finished submap not taken yet, or null; keeps the queue's
  /// storage (the fusion thread's way).
  [[nodiscard]] std::shared_ptr<const Submap> popFinishedSubmap();
  [[nodiscard]] const FrontEndOptions& options() const noexcept { return options_; }
  /// Scans that needed the correlative search.
  [[nodiscard]] std::size_t searches() const noexcept { return searches_; }
  /// Searches whose result was ambiguous and not used.
  [[nodiscard]] std::size_t ambiguousSearches() const noexcept { return ambiguous_searches_; }
  /// Scans not inserted because their match did not confirm the pose.
  [[nodiscard]] std::size_t unconfirmedScans() const noexcept { return unconfirmed_; }
  /// Scans matched in a degenerate scene.
  [[nodiscard]] std::size_t degenerateScans() const noexcept { return degenerate_; }

  /// Inserts a scan at a given pose into every level (also used when the
  /// map is rebuilt after loop closure).
  std::size_t insertScan(std::span<const Eigen::Vector2d> points_robot, const Pose2D& pose,
                         std::array<std::pair<int, Pose2D>, 2>* into = nullptr);

 private:
  MatchResult matchMultiResolution(std::span<const Eigen::Vector2d> points, const Pose2D& guess) const;
  MatchResult searchAround(std::span<const Eigen::Vector2d> points, const Pose2D& guess);
  /// The wide search on the fixed map; invalid when nothing unambiguous.
  MatchResult relocalizeAround(std::span<const Eigen::Vector2d> points, const Pose2D& guess) const;
  void trackLocalization(bool good) noexcept;
  /// In a degenerate scene, keeps the prediction along the weak direction.
  void constrainObservableDirections(MatchResult& match, const Pose2D& guess, FrontEndResult& out);
  FrontEndResult addScanOnFixedMap(std::span<const Eigen::Vector2d> points_robot, const Pose2D& guess);
  /// One scan of the search after resumeMapping; true once relocalised.
  bool relocalizeWhileResuming(std::span<const Eigen::Vector2d> points_robot, const Pose2D& guess, FrontEndResult& out);
  void buildRelocalizer();

  FrontEndOptions options_;
  /// An empty map; loop-closure submaps take the next id, matching maps kMatchingMapId.
  [[nodiscard]] std::shared_ptr<Submap> newMap(int id, const Pose2D& origin) const;
  static constexpr int kMatchingMapId = -1;
  /// Scans are matched against their own maps (see matching_scans).
  [[nodiscard]] bool separateMatching() const noexcept {
    return options_.matching_scans > 0 && options_.submap_scans > 0;
  }
  /// The map scans are matched against.
  [[nodiscard]] const MultiResolutionMap& matchingMap() const noexcept {
    return separateMatching() ? matching_.front()->map : active_.front()->map;
  }
  /// Inserts world_points_ into a pair of overlapping maps of 2 * half scans
  /// (half 0: one map); `submaps` hands the finished ones to loop closure.
  void insertInto(std::vector<std::shared_ptr<Submap>>& maps, int half, bool submaps, const Pose2D& pose,
                  const Eigen::Vector2d& laser, std::array<std::pair<int, Pose2D>, 2>* into, std::size_t& n);

  std::vector<std::shared_ptr<Submap>> active_;
  /// The matching maps when separateMatching(); never handed to loop closure.
  std::vector<std::shared_ptr<Submap>> matching_;
  std::vector<std::shared_ptr<const Submap>> finished_;
  int next_submap_id_{0};
  Pose2D pose_{};
  std::optional<Pose2D> last_update_pose_;
  double mean_score_{0.0};
  std::size_t matched_scans_{0};
  std::size_t searches_{0};
  std::size_t unconfirmed_{0};
  std::size_t degenerate_{0};
  std::size_t ambiguous_searches_{0};
  bool fixed_map_{false};
  bool resuming_{false};
  std::vector<Pose2D> resume_guesses_;
  LocalizationState state_{LocalizationState::kMapping};
  int poor_in_row_{0};
  int good_in_row_{0};
  /// Built once for a fixed map: its pyramid costs more than a match.
  std::unique_ptr<BranchAndBoundMatcher> relocalizer_;
  /// The recovery search's pyramid, rebuilt in place for every search.
  std::unique_ptr<BranchAndBoundMatcher> search_matcher_;
  std::vector<Eigen::Vector2d> world_points_;
  std::vector<Eigen::Vector2d> scaled_points_;
};

}  // namespace usard::slam
