#pragma once

// The Hector paper's full-system rule for a mission's objects: an estimate
// finds a true object when it lies within a radius of it (1 m); several
// estimates of one object count once, and every further one is a false
// positive; the estimates are ranked by their label confidence pi. From the
// ranking: the precision-recall curve, its PASCAL VOC all-point average
// precision, and the maximum recall.

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace usard::worldmodel {

struct ScoredEstimate {
  std::uint32_t id{0};
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};  ///< map frame
  double confidence{0.0};                             ///< pi: the ranking
};

struct TruthObject {
  std::string id;
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};  ///< map frame
};

struct ObjectEvaluationOptions {
  double radius_m{1.0};
  /// Distance in the floor plane (x, y) only: a victim's estimate is at the
  /// height its sensors saw (a head, a chest), the truth at its body centre.
  bool horizontal{true};
};

struct ObjectEvaluation {
  double average_precision{0.0};
  double max_recall{0.0};
  std::size_t positives{0};  ///< true objects
  std::size_t estimates{0};
  /// By rank (falling confidence): the truth index it found, or -1 for a
  /// false positive (nothing within the radius, or only objects found
  /// already by a higher-ranked estimate).
  std::vector<int> found;
  std::vector<std::size_t> rank_order;    ///< estimate indices, by rank
  std::vector<double> recall, precision;  ///< after each rank
  /// Per truth object: the estimate that found it (-1: missed) and the
  /// distance from it.
  std::vector<int> found_by;
  std::vector<double> error_m;
};

/// Ties in confidence rank by the estimate's order (stable).
[[nodiscard]] ObjectEvaluation evaluateObjects(const std::vector<ScoredEstimate>& estimates,
                                               const std::vector<TruthObject>& truth,
                                               const ObjectEvaluationOptions& options = {});

/// Precision and recall of the estimates with confidence >= threshold
/// (what an operator's display shows at that threshold).
struct OperatingPoint {
  double threshold{0.0};
  std::size_t shown{0};
  std::size_t true_positives{0};
  double precision{0.0};
  double recall{0.0};
};
[[nodiscard]] OperatingPoint operatingPoint(const ObjectEvaluation& evaluation,
                                            const std::vector<ScoredEstimate>& estimates, double threshold);

}  // namespace usard::worldmodel
