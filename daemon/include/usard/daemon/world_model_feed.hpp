#pragma once

// What the fusion thread feeds the world model: each detection batch,
// placed from the pose the robot had at its frame's time, turned into
// hypotheses z = [d, alpha, beta] through the robot description's camera,
// with the laser's distance from the scan nearest in time. The fusion
// thread alone owns it, as it owns the map.
//
// Real-time: everything is allocated at construction; a batch allocates
// nothing unless the object list outgrows its reservation.

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include "usard/core/pose.hpp"
#include "usard/core/state/pose_history.hpp"
#include "usard/core/worldmodel/camera_model.hpp"
#include "usard/core/worldmodel/hypothesis_builder.hpp"
#include "usard/core/worldmodel/world_model.hpp"
#include "usard/hal/messages.hpp"
#include "usard/hal/robot_description.hpp"

namespace usard::daemon {

/// How detections become hypotheses. The detectors' own calibration comes
/// with each detection (its probability); these cover the rest.
struct WorldModelFeedOptions {
  worldmodel::WorldModelOptions model;
  /// The people detector's box spans this many metres of the person (a
  /// full-body window: about a person's height).
  double person_box_height_m{1.7};
  /// An uncalibrated people detector (probability < 0): s = sigmoid(slope *
  /// (margin - midpoint)) of its SVM margin.
  double uncalibrated_margin_midpoint{0.5};
  double uncalibrated_margin_slope{2.0};
  /// A thermal hot spot's s: a Gaussian in its mean temperature around a
  /// person's skin and clothing surface.
  double body_surface_celsius{33.0};
  double body_surface_sigma_celsius{3.0};
  /// ... times 1 - share / max of its border hotter than body temperature
  /// (0 from `max` on: the rim of a hot object).
  double max_hotter_border_share{0.1};
  /// Negative evidence: how far each camera's detector finds what it looks for.
  double visual_detection_range_m{6.0};
  double thermal_detection_range_m{5.0};
  /// Which cameras' batches the model takes.
  bool use_visual{true};
  bool use_thermal{true};
  /// The laser scan used for a frame must be this close to it in time.
  double max_scan_age_s{0.1};
};

/// What happened to the detections of the batches fed so far.
struct WorldModelFeedCounters {
  std::uint64_t frames{0};
  std::uint64_t unanalysed_frames{0};  ///< the detector failed on them
  std::uint64_t ignored_frames{0};     ///< from a camera the model is set not to use
  std::uint64_t hypotheses{0};
  std::uint64_t with_laser_distance{0};
  std::uint64_t with_box_distance{0};
  std::uint64_t bearing_only{0};
  std::array<std::uint64_t, worldmodel::kHypothesisOutcomes> outcomes{};  ///< by worldmodel::HypothesisOutcome
};

/// One hypothesis and what became of it: a line of detections.jsonl.
/// Fixed-size, so that the fusion thread hands it over without allocating.
struct HypothesisRecord {
  double time_s{0.0};  ///< the frame's time
  worldmodel::Sensor sensor{worldmodel::Sensor::kVisual};
  hal::Detection::Kind kind{hal::Detection::Kind::kPerson};
  worldmodel::ObjectClass object_class{worldmodel::ObjectClass::kVictim};
  worldmodel::DistanceSource distance_source{worldmodel::DistanceSource::kNone};
  worldmodel::HypothesisOutcome outcome{worldmodel::HypothesisOutcome::kInvalid};
  std::uint16_t index{0};      ///< the detection's index in its batch
  std::array<float, 4> box{};  ///< x, y, width, height [px]
  float detector_score{0.0F};  ///< the SVM margin, or a hot spot's peak °C
  float probability{-1.0F};    ///< calibrated, or -1
  float mean_celsius{0.0F};    ///< hot spots
  float hotter_border_share{0.0F};
  double score{0.0};          ///< s
  std::array<double, 3> z{};  ///< distance [m], bearing, elevation [rad]
  std::array<double, 3> z_sigma{};
  double laser_range_m{0.0};  ///< the beams' median range, when the laser gave the distance
  std::uint32_t object_id{0};
  double phi{1.0}, psi{1.0}, lambda{0.0}, mahalanobis2{0.0};
  Pose2D robot{};  ///< the robot's pose at the frame's time, map frame
  /// Where z puts it in the map frame (only with a distance).
  bool placed{false};
  std::array<double, 3> map_position{};
};

/// Where the feed hands each hypothesis's record (the fusion thread calls it;
/// it must not block for long nor allocate).
class HypothesisSink {
 public:
  virtual ~HypothesisSink() = default;
  virtual void record(const HypothesisRecord& r) noexcept = 0;
};

/// The SLAM node a frame's objects move with when loop closure corrects the map.
struct FrameAnchor {
  std::int64_t node{-1};  ///< -1: none (no loop closure)
  Pose2D pose{};          ///< the node's pose in the map frame
};

class WorldModelFeed {
 public:
  WorldModelFeed(const hal::RobotDescription& robot, WorldModelFeedOptions options);

  /// Keeps the scan for the frames that follow (a short ring of the latest).
  void addScan(const hal::LaserScan& scan) noexcept;

  /// One batch: `poses` gives the robot's pose at any recent time (the
  /// frame's and the scan's), `map` (may be null) the laser map in the
  /// world model's frame, `anchor` the SLAM node what the frame sees moves
  /// with. False when the frame's pose is not known.
  bool addBatch(const hal::DetectionBatch& batch, const state::PoseHistory& poses, double max_extrapolation_s,
                const worldmodel::MapQuery* map, FrameAnchor anchor = {}) noexcept;

  [[nodiscard]] const worldmodel::WorldModel& model() const noexcept { return model_; }
  [[nodiscard]] worldmodel::WorldModel& model() noexcept { return model_; }
  [[nodiscard]] const WorldModelFeedCounters& counters() const noexcept { return counters_; }

  /// Each hypothesis's record goes here (null: nowhere). Before the first batch.
  void setSink(HypothesisSink* sink) noexcept { sink_ = sink; }

  /// s for one detection (see WorldModelFeedOptions).
  [[nodiscard]] double scoreOf(const hal::Detection& d) const noexcept;

 private:
  struct RecentScan {
    double time_s{-1e300};
    float angle_min_rad{0}, angle_increment_rad{0}, range_min_m{0}, range_max_m{0};
    std::uint32_t beams{0};
    std::array<float, hal::LaserScan::kMaxBeams> ranges{};
  };
  static constexpr std::size_t kRecentScans = 8;
  [[nodiscard]] const RecentScan* nearestScan(double time_s) const noexcept;

  WorldModelFeedOptions options_;
  worldmodel::WorldModel model_;
  worldmodel::CameraModel visual_model_, thermal_model_;
  worldmodel::SensorMount visual_mount_, thermal_mount_, laser_mount_;
  worldmodel::HypothesisOptions visual_hypothesis_, thermal_hypothesis_;
  std::array<RecentScan, kRecentScans> scans_{};
  std::size_t next_scan_{0};
  std::vector<worldmodel::Hypothesis> hypotheses_;
  std::vector<worldmodel::HypothesisResult> results_;
  std::vector<double> laser_ranges_;  ///< per hypothesis of the batch
  HypothesisSink* sink_{nullptr};
  WorldModelFeedCounters counters_;
};

}  // namespace usard::daemon
