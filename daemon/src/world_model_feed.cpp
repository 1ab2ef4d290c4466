#include "usard/daemon/world_model_feed.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <utility>

#include "usard/core/slam/front_end.hpp"

namespace usard::daemon {
namespace {

worldmodel::SensorFrustum frustumOf(const worldmodel::CameraModel& camera, double range_m) noexcept {
  worldmodel::SensorFrustum f;
  f.half_horizontal_fov_rad = camera.halfHorizontalFov();
  f.half_vertical_fov_rad = camera.halfVerticalFov();
  f.min_range_m = 0.3;
  f.max_range_m = range_m;
  return f;
}

}  // namespace

WorldModelFeed::WorldModelFeed(const hal::RobotDescription& robot, WorldModelFeedOptions options)
    : options_(std::move(options)),
      model_(options_.model),
      visual_model_(robot.visual_camera.model),
      thermal_model_(robot.thermal_camera.model),
      visual_mount_(robot.visual_camera.mount),
      thermal_mount_(robot.thermal_camera.mount),
      laser_mount_(robot.laser) {
  visual_hypothesis_.box_height_m = options_.person_box_height_m;
  thermal_hypothesis_.box_height_m = 0.0;  // a blob has no size prior
  // A thermal pixel spans about 6 mrad (a Lepton's 57 degrees over 160).
  thermal_hypothesis_.angle_sigma_rad = 0.03;
  hypotheses_.reserve(hal::DetectionBatch::kMaxDetections);
  results_.resize(hal::DetectionBatch::kMaxDetections);
  laser_ranges_.resize(hal::DetectionBatch::kMaxDetections);
}

void WorldModelFeed::addScan(const hal::LaserScan& scan) noexcept {
  RecentScan& r = scans_[next_scan_];
  next_scan_ = (next_scan_ + 1) % kRecentScans;
  r.time_s = toSeconds(scan.header.sample_time);
  r.angle_min_rad = scan.angle_min_rad;
  r.angle_increment_rad = scan.angle_increment_rad;
  r.range_min_m = scan.range_min_m;
  r.range_max_m = scan.range_max_m;
  r.beams = std::min<std::uint32_t>(scan.beam_count, hal::LaserScan::kMaxBeams);
  std::memcpy(r.ranges.data(), scan.ranges.data(), r.beams * sizeof(float));
}

const WorldModelFeed::RecentScan* WorldModelFeed::nearestScan(double time_s) const noexcept {
  const RecentScan* best = nullptr;
  for (const RecentScan& s : scans_) {
    if (s.beams == 0) continue;
    if (best == nullptr || std::abs(s.time_s - time_s) < std::abs(best->time_s - time_s)) best = &s;
  }
  if (best == nullptr || std::abs(best->time_s - time_s) > options_.max_scan_age_s) return nullptr;
  return best;
}

double WorldModelFeed::scoreOf(const hal::Detection& d) const noexcept {
  double s = 0.0;
  if (d.kind == hal::Detection::Kind::kHotspot) {
    const double z = (d.mean_celsius - options_.body_surface_celsius) / options_.body_surface_sigma_celsius;
    s = std::exp(-0.5 * z * z) * std::clamp(1.0 - d.hotter_border_share / options_.max_hotter_border_share, 0.0, 1.0);
  } else if (d.probability >= 0.0F) {
    s = d.probability;
  } else {
    s = 1.0 / (1.0 + std::exp(-options_.uncalibrated_margin_slope * (d.score - options_.uncalibrated_margin_midpoint)));
  }
  return std::isfinite(s) ? std::clamp(s, 0.0, 1.0) : 0.0;
}

bool WorldModelFeed::addBatch(const hal::DetectionBatch& batch, const state::PoseHistory& poses,
                              double max_extrapolation_s, const worldmodel::MapQuery* map,
                              FrameAnchor anchor) noexcept {
  const double frame_s = toSeconds(batch.header.sample_time);
  const auto robot = poses.at(frame_s, max_extrapolation_s);
  if (!robot) return false;
  if (!batch.analysed) {
    ++counters_.unanalysed_frames;  // the detector failed: no evidence either way
    return true;
  }
  const bool thermal = batch.source == hal::DetectionBatch::Source::kThermal;
  if ((thermal && !options_.use_thermal) || (!thermal && !options_.use_visual)) {
    ++counters_.ignored_frames;
    return true;
  }
  worldmodel::CameraModel& camera = thermal ? thermal_model_ : visual_model_;
  // A camera that streams another size than its description (a simulated
  // one with the built-in description): the same camera, scaled.
  if (batch.image_width > 0 && batch.image_height > 0 &&
      (batch.image_width != camera.width || batch.image_height != camera.height)) {
    camera = camera.scaledTo(batch.image_width, batch.image_height);
  }
  const worldmodel::SensorMount& mount = thermal ? thermal_mount_ : visual_mount_;
  const worldmodel::HypothesisOptions& build = thermal ? thermal_hypothesis_ : visual_hypothesis_;

  // The scan nearest the frame, and the robot's motion from it to the frame.
  worldmodel::LaserScanView view;
  const worldmodel::LaserScanView* scan_view = nullptr;
  Pose2D scan_to_frame{};
  if (const RecentScan* scan = nearestScan(frame_s)) {
    if (const auto at_scan = poses.at(scan->time_s, max_extrapolation_s)) {
      view.ranges = std::span<const float>(scan->ranges.data(), scan->beams);
      view.angle_min_rad = scan->angle_min_rad;
      view.angle_increment_rad = scan->angle_increment_rad;
      view.range_min_m = scan->range_min_m;
      view.range_max_m = scan->range_max_m;
      view.mount = laser_mount_;
      scan_view = &view;
      scan_to_frame = slam::between(at_scan->pose, robot->pose);
    }
  }

  hypotheses_.clear();
  const std::uint32_t count = std::min<std::uint32_t>(batch.count, hal::DetectionBatch::kMaxDetections);
  for (std::uint32_t i = 0; i < count; ++i) {
    const hal::Detection& d = batch.detections[i];
    const worldmodel::ImageBox box{d.x_px, d.y_px, d.width_px, d.height_px, d.center_x_px, d.center_y_px};
    worldmodel::BuiltHypothesis built =
        worldmodel::buildHypothesis(box, camera, mount, scan_view, scan_to_frame, build);
    built.hypothesis.object_class = d.object_class;
    built.hypothesis.score = scoreOf(d);
    // Beyond the range the detector was validated to, its score is worth
    // less: it falls by e for each further detection range.
    const double range = thermal ? options_.thermal_detection_range_m : options_.visual_detection_range_m;
    if (built.hypothesis.distance_source != worldmodel::DistanceSource::kNone &&
        built.hypothesis.z[worldmodel::kDistance] > range) {
      built.hypothesis.score *= std::exp(-(built.hypothesis.z[worldmodel::kDistance] - range) / range);
    }
    hypotheses_.push_back(built.hypothesis);
    laser_ranges_[hypotheses_.size() - 1] = built.laser_range_m;
    switch (built.hypothesis.distance_source) {
      case worldmodel::DistanceSource::kLaser: ++counters_.with_laser_distance; break;
      case worldmodel::DistanceSource::kBoxPrior: ++counters_.with_box_distance; break;
      case worldmodel::DistanceSource::kNone: ++counters_.bearing_only; break;
    }
  }
  worldmodel::Frame frame;
  frame.sensor = thermal ? worldmodel::Sensor::kThermal : worldmodel::Sensor::kVisual;
  frame.time_s = frame_s;
  frame.robot = *robot;
  frame.mount = mount;
  frame.frustum = frustumOf(camera, thermal ? options_.thermal_detection_range_m : options_.visual_detection_range_m);
  // Which classes this frame's detector looks for: negative evidence only for those.
  frame.detects = {true, false};
  frame.anchor_node = anchor.node;
  frame.anchor_pose = anchor.pose;
  frame.hypotheses = hypotheses_;
  model_.update(frame, map, std::span<worldmodel::HypothesisResult>(results_.data(), hypotheses_.size()));
  ++counters_.frames;
  counters_.hypotheses += hypotheses_.size();
  for (std::size_t i = 0; i < hypotheses_.size(); ++i)
    ++counters_.outcomes[static_cast<std::size_t>(results_[i].outcome)];
  if (sink_ != nullptr) {
    for (std::size_t i = 0; i < hypotheses_.size(); ++i) {
      const hal::Detection& d = batch.detections[i];
      const worldmodel::Hypothesis& h = hypotheses_[i];
      const worldmodel::HypothesisResult& r = results_[i];
      HypothesisRecord rec;
      rec.time_s = frame_s;
      rec.sensor = frame.sensor;
      rec.kind = d.kind;
      rec.object_class = h.object_class;
      rec.distance_source = h.distance_source;
      rec.outcome = r.outcome;
      rec.index = static_cast<std::uint16_t>(i);
      rec.box = {d.x_px, d.y_px, d.width_px, d.height_px};
      rec.detector_score = d.score;
      rec.probability = d.probability;
      rec.mean_celsius = d.mean_celsius;
      rec.hotter_border_share = d.hotter_border_share;
      rec.score = h.score;
      rec.z = {h.z[0], h.z[1], h.z[2]};
      for (int k = 0; k < 3; ++k)
        rec.z_sigma[static_cast<std::size_t>(k)] = std::sqrt(std::max(0.0, h.covariance(k, k)));
      rec.laser_range_m = laser_ranges_[i];
      rec.object_id = r.object_id;
      rec.phi = r.phi;
      rec.psi = r.psi;
      rec.lambda = r.lambda;
      rec.mahalanobis2 = r.mahalanobis2;
      rec.robot = robot->pose;
      if (h.distance_source != worldmodel::DistanceSource::kNone) {
        const Eigen::Vector3d at = worldmodel::SensorView(robot->pose, mount).unproject(h.z);
        rec.map_position = {at.x(), at.y(), at.z()};
        rec.placed = true;
      }
      sink_->record(rec);
    }
  }
  return true;
}

}  // namespace usard::daemon
