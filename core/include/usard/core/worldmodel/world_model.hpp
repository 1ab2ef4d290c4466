#pragma once

// The semantic world model (Meyer et al., the Hector paper's section 4):
// victims and hazmat signs as objects with a 3D position, its covariance
// and a label confidence, updated from every detection of every sensor.
//
// One frame's hypotheses, z = [distance, bearing, elevation] in the sensor's
// frame, are associated jointly with the objects of their class (global
// nearest neighbour, chi-square gate), each matched object gets a Kalman
// update whose gain is weighted by the hypothesis's confidence
// lambda = s * phi * psi (detector score, agreement with the laser's map,
// height prior), its label confidence pi <- pi + lambda (1 - pi), and every
// object the sensor should have seen and did not loses confidence
// (negative evidence, pi <- p_miss pi / (p_miss pi + 1 - pi)).
//
// No I/O, no threads. After reserve() an update allocates nothing until the
// object list outgrows its reservation.

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "usard/core/pose.hpp"
#include "usard/core/worldmodel/assignment.hpp"
#include "usard/core/worldmodel/bearing_triangulation.hpp"
#include "usard/core/worldmodel/measurement.hpp"
#include "usard/core/worldmodel/object_class.hpp"

namespace usard::worldmodel {

/// hector_worldmodel's object states. Confirmed and discarded objects are
/// the operator's verdict and are frozen: detections still associate with
/// them (so that they do not spawn duplicates) but change nothing.
enum class ObjectState : std::uint8_t { kPending, kActive, kInactive, kConfirmed, kDiscarded };
std::string_view objectStateName(ObjectState s) noexcept;
inline bool isFrozen(ObjectState s) noexcept {
  return s == ObjectState::kConfirmed || s == ObjectState::kDiscarded;
}

/// How far the hypothesis's distance is known.
enum class DistanceSource : std::uint8_t {
  kLaser,     ///< the laser's beams inside the box's bearing span
  kBoxPrior,  ///< the box's height through the class's size prior
  kNone,      ///< bearing only: updates an object, or creates one where rays from several places cross
};

/// One detection in one frame, in the sensor's frame.
struct Hypothesis {
  ObjectClass object_class{ObjectClass::kVictim};
  Measurement z{Measurement::Zero()};
  /// Covariance of z; for bearing-only hypotheses only its angular block counts.
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Identity()};
  DistanceSource distance_source{DistanceSource::kNone};
  double score{0.0};  ///< s: the detector's probability, in [0, 1]
  /// Hazmat signs: the classifier's label (index into the caller's label
  /// list) and its confidence; -1 for none.
  int label{-1};
  double label_confidence{0.0};
};

/// Why a hypothesis did not update or create an object.
enum class HypothesisOutcome : std::uint8_t {
  kUpdated,     ///< associated with an object, which it updated
  kCreated,     ///< started a new object
  kFrozen,      ///< associated with a confirmed or discarded object
  kNoDistance,  ///< bearing only, and no object to update
  kLowWeight,   ///< lambda below the minimum (low score, off the map, implausible height)
  kInvalid,     ///< NaN or out-of-range values
  /// Bearing only, no object to update, but it and earlier rays from other
  /// places cross: a new object there (BearingTriangulator).
  kTriangulated,
};
inline constexpr std::size_t kHypothesisOutcomes = 7;
std::string_view hypothesisOutcomeName(HypothesisOutcome o) noexcept;

/// What happened to one hypothesis, and the weights that decided it.
struct HypothesisResult {
  HypothesisOutcome outcome{HypothesisOutcome::kInvalid};
  std::uint32_t object_id{0};  ///< the object it updated or created or hit
  double phi{1.0}, psi{1.0}, lambda{0.0};
  double mahalanobis2{0.0};  ///< to its object, when associated
};

/// A camera's view for negative evidence: which objects it should have seen.
struct SensorFrustum {
  double half_horizontal_fov_rad{0.5};
  double half_vertical_fov_rad{0.4};
  double min_range_m{0.3};
  double max_range_m{6.0};
};

/// The map, as the world model asks it.
class MapQuery {
 public:
  virtual ~MapQuery() = default;
  /// The distance from `from` along the horizontal direction to `to` to the
  /// first occupied cell, looking at most `max_m` far; nullopt when the map
  /// shows none (free or unknown).
  [[nodiscard]] virtual std::optional<double> firstOccupied(const Eigen::Vector2d& from, const Eigen::Vector2d& to,
                                                            double max_m) const noexcept = 0;
};

/// One frame: its sensor, the robot's pose when it was taken, and its
/// hypotheses. `detects` says which classes the frame's detectors look for
/// (negative evidence only for those).
struct Frame {
  Sensor sensor{Sensor::kVisual};
  double time_s{0.0};
  PoseWithCovariance2D robot;
  SensorMount mount;
  SensorFrustum frustum;
  std::array<bool, kObjectClasses> detects{true, false};
  std::span<const Hypothesis> hypotheses;
  /// The SLAM node the robot was nearest to, and that node's pose: objects
  /// seen in this frame move with it when loop closure corrects the map.
  /// -1 for none.
  std::int64_t anchor_node{-1};
  Pose2D anchor_pose{};
};

/// Per-class settings.
struct ClassOptions {
  double gate_3d{11.34};  ///< chi-square, 3 degrees of freedom, 99%
  double gate_2d{9.21};   ///< chi-square, 2 degrees of freedom, 99% (bearing only)
  /// psi: the object's height above the floor is plausible within
  /// [min, max], and falls off as a Gaussian of `height_sigma_m` outside.
  double min_height_m{-0.1};
  double max_height_m{1.8};
  double height_sigma_m{0.2};
  /// phi: the hypothesis distance against the map's along its ray.
  double laser_agreement_sigma_m{0.5};
  double min_lambda{0.02};
  /// State thresholds on pi.
  double active_confidence{0.8};
  double inactive_confidence{0.2};
  /// Same-class objects closer than this merge (hector_worldmodel keeps
  /// victims 0.3 m apart).
  double merge_distance_m{0.4};
};

/// Per-sensor settings.
struct SensorOptions {
  /// p_miss: the detector's miss rate on its validation data.
  double miss_probability{0.6};
  /// Off: objects in this sensor's view lose nothing when it misses them
  /// (the evaluation's ablation).
  bool negative_evidence{true};
  /// An object must have been unseen by this sensor this long before a
  /// frame counts against it.
  double min_unseen_s{0.5};
  /// How much closer than the object the map may show a wall before the
  /// object counts as hidden behind it.
  double occlusion_margin_m{0.3};
};

struct WorldModelOptions {
  std::array<ClassOptions, kObjectClasses> classes{};
  std::array<SensorOptions, kSensors> sensors{};
  TriangulationOptions triangulation{};
  std::size_t reserve_objects{256};
  std::size_t reserve_hypotheses{64};
};

/// One object of the model.
struct WorldObject {
  std::uint32_t id{0};
  ObjectClass object_class{ObjectClass::kVictim};
  ObjectState state{ObjectState::kPending};
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};  ///< map frame
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Identity()};
  double confidence{0.0};                        ///< pi
  std::array<std::uint32_t, kSensors> hits{};    ///< associated hypotheses, by sensor
  std::array<std::uint32_t, kSensors> misses{};  ///< negative-evidence updates, by sensor
  std::array<double, kSensors> last_seen_s{-1e300, -1e300};
  double first_seen_s{0.0};
  double last_update_s{0.0};
  /// Hazmat labels: summed confidence per label index (at most 16 labels).
  std::array<float, 16> label_votes{};
  std::int64_t anchor_node{-1};
  Eigen::Vector3d anchor_offset{Eigen::Vector3d::Zero()};  ///< position in the anchor node's frame
  Pose2D anchor_pose{};                                    ///< the node's pose when the offset was taken
  [[nodiscard]] int bestLabel() const noexcept;
};

class WorldModel {
 public:
  explicit WorldModel(WorldModelOptions options);

  /// Associates, updates, creates, applies negative evidence, moves states
  /// and merges. Writes one result per hypothesis into `results` (which
  /// must hold frame.hypotheses.size()). `map` may be null (no phi, no
  /// occlusion test: every object in the frustum counts as visible).
  void update(const Frame& frame, const MapQuery* map, std::span<HypothesisResult> results);

  enum class VerdictResult : std::uint8_t { kApplied, kUnknownId, kFrozen, kNotAVerdict };
  /// The operator's verdict: kConfirmed or kDiscarded. An object that has
  /// one already is frozen and keeps it.
  VerdictResult setVerdict(std::uint32_t id, ObjectState verdict);

  /// Loop closure moved the map: `node_pose(node)` gives each anchor node's
  /// new pose (nullopt: unchanged). Objects move with their node.
  void reanchor(const std::function<std::optional<Pose2D>(std::int64_t)>& node_pose);

  [[nodiscard]] const std::vector<WorldObject>& objects() const noexcept { return objects_; }
  [[nodiscard]] const WorldObject* find(std::uint32_t id) const noexcept;
  [[nodiscard]] std::uint64_t version() const noexcept { return version_; }
  [[nodiscard]] std::uint64_t merges() const noexcept { return merges_; }
  [[nodiscard]] const BearingTriangulator& triangulator() const noexcept { return triangulator_; }
  [[nodiscard]] const WorldModelOptions& options() const noexcept { return options_; }

  /// Restores an object as it was (journal replay, snapshots). Keeps ids unique.
  void restore(const WorldObject& object);

 private:
  double heightWeight(const ClassOptions& c, double height) const noexcept;
  /// True when it changed an object.
  bool applyNegativeEvidence(const Frame& frame, const MapQuery* map, std::span<const int> seen_this_frame);
  void updateState(WorldObject& o) const noexcept;
  void mergeConverged(ObjectClass c);
  WorldObject* findMutable(std::uint32_t id) noexcept;
  /// A new object of `frame`'s time and anchor, not yet in the list.
  WorldObject newObject(ObjectClass object_class, const Eigen::Vector3d& position, const Eigen::Matrix3d& covariance,
                        const Frame& frame);
  /// Puts a new object in the list, seen in this frame, and says so in `result`.
  void addObject(WorldObject& o, HypothesisOutcome outcome, HypothesisResult& result);

  WorldModelOptions options_;
  std::vector<WorldObject> objects_;
  std::uint32_t next_id_{1};
  std::uint64_t version_{0};
  std::uint64_t merges_{0};
  GlobalNearestNeighbour association_;
  BearingTriangulator triangulator_;
  // Scratch, reserved once.
  std::vector<double> cost_;
  std::vector<int> assignment_;
  std::vector<int> rows_;        ///< hypothesis indices of one class
  std::vector<int> candidates_;  ///< object indices of that class
  std::vector<int> seen_this_frame_;
};

}  // namespace usard::worldmodel
