#include "usard/core/worldmodel/world_model.hpp"

#include <algorithm>
#include <cmath>
#include <utility>

#include <Eigen/Cholesky>
#include <Eigen/LU>

namespace usard::worldmodel {
namespace {

/// 2D pose composition on a 3D point (z unchanged).
Eigen::Vector3d transformPoint(const Pose2D& pose, const Eigen::Vector3d& p) {
  const double c = std::cos(pose.yaw);
  const double s = std::sin(pose.yaw);
  return {pose.x + c * p.x() - s * p.y(), pose.y + s * p.x() + c * p.y(), p.z()};
}

Eigen::Vector3d inverseTransformPoint(const Pose2D& pose, const Eigen::Vector3d& p) {
  const double c = std::cos(pose.yaw);
  const double s = std::sin(pose.yaw);
  const double dx = p.x() - pose.x;
  const double dy = p.y() - pose.y;
  return {c * dx + s * dy, -s * dx + c * dy, p.z()};
}

Eigen::Matrix3d symmetric(const Eigen::Matrix3d& m) {
  return 0.5 * (m + m.transpose());
}

/// The horizontal distance from the sensor to the point.
double horizontalDistance(const Eigen::Vector3d& from, const Eigen::Vector3d& to) {
  return std::hypot(to.x() - from.x(), to.y() - from.y());
}

}  // namespace

std::string_view objectStateName(ObjectState s) noexcept {
  switch (s) {
    case ObjectState::kPending: return "pending";
    case ObjectState::kActive: return "active";
    case ObjectState::kInactive: return "inactive";
    case ObjectState::kConfirmed: return "confirmed";
    case ObjectState::kDiscarded: return "discarded";
  }
  return "unknown";
}

std::string_view hypothesisOutcomeName(HypothesisOutcome o) noexcept {
  switch (o) {
    case HypothesisOutcome::kUpdated: return "updated";
    case HypothesisOutcome::kCreated: return "created";
    case HypothesisOutcome::kFrozen: return "frozen";
    case HypothesisOutcome::kNoDistance: return "no_distance";
    case HypothesisOutcome::kLowWeight: return "low_weight";
    case HypothesisOutcome::kInvalid: return "invalid";
    case HypothesisOutcome::kTriangulated: return "triangulated";
  }
  return "unknown";
}

int WorldObject::bestLabel() const noexcept {
  const auto best = std::max_element(label_votes.begin(), label_votes.end());
  return *best > 0.0F ? static_cast<int>(best - label_votes.begin()) : -1;
}

WorldModel::WorldModel(WorldModelOptions options) : options_(options), triangulator_(options.triangulation) {
  objects_.reserve(options_.reserve_objects);
  association_.reserve(options_.reserve_hypotheses, options_.reserve_objects);
  cost_.reserve(options_.reserve_hypotheses * options_.reserve_objects);
  assignment_.reserve(options_.reserve_hypotheses);
  rows_.reserve(options_.reserve_hypotheses);
  candidates_.reserve(options_.reserve_objects);
  seen_this_frame_.reserve(options_.reserve_objects);
}

double WorldModel::heightWeight(const ClassOptions& c, double height) const noexcept {
  double outside = 0.0;
  if (height < c.min_height_m) outside = c.min_height_m - height;
  if (height > c.max_height_m) outside = height - c.max_height_m;
  return std::exp(-0.5 * outside * outside / (c.height_sigma_m * c.height_sigma_m));
}

void WorldModel::update(const Frame& frame, const MapQuery* map, std::span<HypothesisResult> results) {
  const SensorView view(frame.robot.pose, frame.mount);
  const Eigen::Matrix3d& robot_covariance = frame.robot.covariance;
  const Eigen::Vector3d origin = view.origin();
  const std::size_t sensor = static_cast<std::size_t>(frame.sensor);
  const std::size_t n = frame.hypotheses.size();
  seen_this_frame_.assign(objects_.size(), 0);
  bool changed = false;

  for (std::size_t h = 0; h < n; ++h) {
    const Hypothesis& hyp = frame.hypotheses[h];
    HypothesisResult& r = results[h];
    r = {};
    const bool valid = hyp.z.allFinite() && hyp.covariance.allFinite() && std::isfinite(hyp.score) &&
                       (hyp.distance_source == DistanceSource::kNone || hyp.z[kDistance] > 0.0) &&
                       std::abs(hyp.z[kElevation]) < 1.5 && static_cast<std::size_t>(hyp.object_class) < kObjectClasses;
    if (!valid) {
      r.outcome = HypothesisOutcome::kInvalid;
      continue;
    }
    const ClassOptions& c = options_.classes[static_cast<std::size_t>(hyp.object_class)];
    if (hyp.distance_source != DistanceSource::kNone) {
      const Eigen::Vector3d p = view.unproject(hyp.z);
      r.psi = heightWeight(c, p.z());
      // phi: a hypothesis that the map puts behind a wall is implausible.
      // One-sided: free space up to the object says nothing against it
      // (a lying victim under the laser's plane is not in the map).
      if (map != nullptr && hyp.distance_source == DistanceSource::kBoxPrior) {
        const double along = horizontalDistance(origin, p);
        if (const auto wall = map->firstOccupied(origin.head<2>(), p.head<2>(), along + 1.0); wall && *wall < along) {
          const double gap = along - *wall;
          r.phi = std::exp(-0.5 * gap * gap / (c.laser_agreement_sigma_m * c.laser_agreement_sigma_m));
        }
      }
    }
    r.lambda = std::clamp(hyp.score, 0.0, 1.0) * r.phi * r.psi;
    r.outcome = r.lambda < c.min_lambda ? HypothesisOutcome::kLowWeight : HypothesisOutcome::kNoDistance;
  }

  for (std::size_t cls = 0; cls < kObjectClasses; ++cls) {
    const auto object_class = static_cast<ObjectClass>(cls);
    const ClassOptions& c = options_.classes[cls];
    // This class's usable hypotheses, and its objects.
    rows_.clear();
    for (std::size_t h = 0; h < n; ++h) {
      if (frame.hypotheses[h].object_class == object_class && results[h].outcome == HypothesisOutcome::kNoDistance) {
        rows_.push_back(static_cast<int>(h));
      }
    }
    const std::size_t row_count = rows_.size();
    if (row_count == 0) continue;
    candidates_.clear();
    for (std::size_t i = 0; i < objects_.size(); ++i) {
      if (objects_[i].object_class == object_class) candidates_.push_back(static_cast<int>(i));
    }
    const std::size_t m = candidates_.size();
    cost_.assign(row_count * m, AssignmentSolver::kForbidden);
    for (std::size_t i = 0; i < row_count; ++i) {
      const Hypothesis& hyp = frame.hypotheses[static_cast<std::size_t>(rows_[i])];
      const bool bearing_only = hyp.distance_source == DistanceSource::kNone;
      for (std::size_t j = 0; j < m; ++j) {
        const WorldObject& o = objects_[static_cast<std::size_t>(candidates_[j])];
        if (view.toSensor(o.position).x() <= 0.05) continue;  // behind the sensor
        const Eigen::Matrix3d hx = view.jacobianPosition(o.position);
        const Eigen::Matrix3d hy = view.jacobianRobot(o.position);
        const Eigen::Matrix3d s =
            hx * o.covariance * hx.transpose() + hy * robot_covariance * hy.transpose() + hyp.covariance;
        const Measurement v = innovation(hyp.z, view.project(o.position));
        double d2 = 0.0;
        double gate = c.gate_3d;
        if (bearing_only) {
          const Eigen::Matrix2d s2 = s.bottomRightCorner<2, 2>();
          const Eigen::Vector2d v2 = v.tail<2>();
          d2 = v2.dot(s2.ldlt().solve(v2));
          gate = c.gate_2d;
        } else {
          d2 = v.dot(s.ldlt().solve(v));
        }
        if (std::isfinite(d2) && d2 <= gate) cost_[i * m + j] = d2 / gate;
      }
    }
    assignment_.assign(row_count, -1);
    association_.associate(cost_, row_count, m, 1.0, assignment_);

    for (std::size_t i = 0; i < row_count; ++i) {
      const auto h = static_cast<std::size_t>(rows_[i]);
      const Hypothesis& hyp = frame.hypotheses[h];
      HypothesisResult& r = results[h];
      const int j = assignment_[i];
      if (j < 0 && hyp.distance_source == DistanceSource::kNone) {
        if (!triangulator_.options().enabled) continue;  // stays kNoDistance
        // A ray: kept, until it and others from elsewhere cross.
        BearingRay ray;
        ray.object_class = object_class;
        ray.sensor = frame.sensor;
        ray.time_s = frame.time_s;
        ray.origin = origin;
        Measurement unit = hyp.z;
        unit[kDistance] = 1.0;
        ray.direction = (view.unproject(unit) - origin).normalized();
        ray.angular_variance = std::max(hyp.covariance(kBearing, kBearing), hyp.covariance(kElevation, kElevation)) +
                               robot_covariance(2, 2);
        ray.position_variance = 0.5 * (robot_covariance(0, 0) + robot_covariance(1, 1));
        ray.lambda = r.lambda;
        const std::optional<Triangulation> t = triangulator_.addOrTriangulate(ray);
        if (!t) continue;  // stays kNoDistance
        WorldObject o = newObject(object_class, t->position, t->covariance, frame);
        // What the rays would have done to it one by one, its height prior
        // now that it has one.
        const double psi = heightWeight(c, t->position.z());
        double miss = 1.0;
        o.first_seen_s = frame.time_s;
        for (const BearingRay& used : t->rays) {
          miss *= 1.0 - std::clamp(used.lambda * psi, 0.0, 1.0);
          const auto k = static_cast<std::size_t>(used.sensor);
          ++o.hits[k];
          o.last_seen_s[k] = std::max(o.last_seen_s[k], used.time_s);
          o.first_seen_s = std::min(o.first_seen_s, used.time_s);
        }
        o.confidence = 1.0 - miss;
        addObject(o, HypothesisOutcome::kTriangulated, r);
        changed = true;
        continue;
      }
      if (j < 0) {
        // A new object where the hypothesis puts it.
        const Eigen::Matrix3d g = view.jacobianUnprojectMeasurement(hyp.z);
        const Eigen::Matrix3d gy = view.jacobianUnprojectRobot(hyp.z);
        WorldObject o =
            newObject(object_class, view.unproject(hyp.z),
                      symmetric(g * hyp.covariance * g.transpose() + gy * robot_covariance * gy.transpose()), frame);
        o.confidence = r.lambda;
        o.hits[sensor] = 1;
        o.last_seen_s[sensor] = frame.time_s;
        if (hyp.label >= 0 && static_cast<std::size_t>(hyp.label) < o.label_votes.size()) {
          o.label_votes[static_cast<std::size_t>(hyp.label)] += static_cast<float>(hyp.label_confidence * r.lambda);
        }
        addObject(o, HypothesisOutcome::kCreated, r);
        changed = true;
        continue;
      }
      const auto index = static_cast<std::size_t>(candidates_[static_cast<std::size_t>(j)]);
      WorldObject& o = objects_[index];
      seen_this_frame_[index] = 1;
      r.object_id = o.id;
      r.mahalanobis2 = cost_[i * m + static_cast<std::size_t>(j)] *
                       (hyp.distance_source == DistanceSource::kNone ? c.gate_2d : c.gate_3d);
      o.last_seen_s[sensor] = frame.time_s;
      ++o.hits[sensor];
      if (isFrozen(o.state)) {
        r.outcome = HypothesisOutcome::kFrozen;
        continue;
      }
      // The Kalman update, its gain weighted by lambda, in Joseph form (P
      // stays symmetric positive definite for any gain). The robot pose's
      // uncertainty enters as measurement noise.
      const Eigen::Matrix3d hx = view.jacobianPosition(o.position);
      const Eigen::Matrix3d hy = view.jacobianRobot(o.position);
      const Eigen::Matrix3d noise = hyp.covariance + hy * robot_covariance * hy.transpose();
      const Measurement v = innovation(hyp.z, view.project(o.position));
      if (hyp.distance_source == DistanceSource::kNone) {
        const Eigen::Matrix<double, 2, 3> h2 = hx.bottomRows<2>();
        const Eigen::Matrix2d r2 = noise.bottomRightCorner<2, 2>();
        const Eigen::Matrix2d s2 = h2 * o.covariance * h2.transpose() + r2;
        const Eigen::Matrix<double, 3, 2> k = r.lambda * o.covariance * h2.transpose() * s2.inverse();
        const Eigen::Matrix3d a = Eigen::Matrix3d::Identity() - k * h2;
        o.position += k * v.tail<2>();
        o.covariance = symmetric(a * o.covariance * a.transpose() + k * r2 * k.transpose());
      } else {
        const Eigen::Matrix3d s = hx * o.covariance * hx.transpose() + noise;
        const Eigen::Matrix3d k = r.lambda * o.covariance * hx.transpose() * s.inverse();
        const Eigen::Matrix3d a = Eigen::Matrix3d::Identity() - k * hx;
        o.position += k * v;
        o.covariance = symmetric(a * o.covariance * a.transpose() + k * noise * k.transpose());
      }
      o.confidence += r.lambda * (1.0 - o.confidence);
      o.last_update_s = frame.time_s;
      if (hyp.label >= 0 && static_cast<std::size_t>(hyp.label) < o.label_votes.size()) {
        o.label_votes[static_cast<std::size_t>(hyp.label)] += static_cast<float>(hyp.label_confidence * r.lambda);
      }
      if (frame.anchor_node >= 0) {
        o.anchor_node = frame.anchor_node;
        o.anchor_pose = frame.anchor_pose;
        o.anchor_offset = inverseTransformPoint(frame.anchor_pose, o.position);
      }
      updateState(o);
      r.outcome = HypothesisOutcome::kUpdated;
      changed = true;
    }
    if (changed) mergeConverged(object_class);
  }
  if (applyNegativeEvidence(frame, map, seen_this_frame_)) changed = true;
  if (changed) ++version_;
}

WorldObject WorldModel::newObject(ObjectClass object_class, const Eigen::Vector3d& position,
                                  const Eigen::Matrix3d& covariance, const Frame& frame) {
  WorldObject o;
  o.id = next_id_++;
  o.object_class = object_class;
  o.position = position;
  o.covariance = covariance;
  o.first_seen_s = frame.time_s;
  o.last_update_s = frame.time_s;
  o.anchor_node = frame.anchor_node;
  o.anchor_pose = frame.anchor_pose;
  o.anchor_offset = inverseTransformPoint(frame.anchor_pose, o.position);
  return o;
}

void WorldModel::addObject(WorldObject& o, HypothesisOutcome outcome, HypothesisResult& result) {
  updateState(o);
  result.outcome = outcome;
  result.object_id = o.id;
  objects_.push_back(o);
  seen_this_frame_.push_back(1);
}

bool WorldModel::applyNegativeEvidence(const Frame& frame, const MapQuery* map, std::span<const int> seen_this_frame) {
  const SensorView view(frame.robot.pose, frame.mount);
  const Eigen::Vector3d origin = view.origin();
  const std::size_t sensor = static_cast<std::size_t>(frame.sensor);
  const SensorOptions& so = options_.sensors[sensor];
  if (!so.negative_evidence) return false;
  bool changed = false;
  for (std::size_t i = 0; i < objects_.size(); ++i) {
    WorldObject& o = objects_[i];
    if (i < seen_this_frame.size() && seen_this_frame[i] != 0) continue;
    if (isFrozen(o.state) || !frame.detects[static_cast<std::size_t>(o.object_class)]) continue;
    if (frame.time_s - o.last_seen_s[sensor] < so.min_unseen_s) continue;
    const Eigen::Vector3d p = view.toSensor(o.position);
    if (p.x() <= 0.0) continue;
    const Measurement z = toSpherical(p);
    const SensorFrustum& f = frame.frustum;
    if (std::abs(z[kBearing]) > f.half_horizontal_fov_rad || std::abs(z[kElevation]) > f.half_vertical_fov_rad ||
        z[kDistance] < f.min_range_m || z[kDistance] > f.max_range_m) {
      continue;
    }
    if (map != nullptr) {
      // Hidden behind something the map shows between the sensor and the object.
      const double along = horizontalDistance(origin, o.position);
      const auto wall = map->firstOccupied(origin.head<2>(), o.position.head<2>(), along);
      if (wall && *wall < along - so.occlusion_margin_m) continue;
    }
    const double miss = so.miss_probability;
    o.confidence = miss * o.confidence / (miss * o.confidence + 1.0 - o.confidence);
    ++o.misses[sensor];
    updateState(o);
    changed = true;
  }
  return changed;
}

void WorldModel::updateState(WorldObject& o) const noexcept {
  if (isFrozen(o.state)) return;
  const ClassOptions& c = options_.classes[static_cast<std::size_t>(o.object_class)];
  if (o.confidence >= c.active_confidence) {
    o.state = ObjectState::kActive;
  } else if (o.confidence < c.inactive_confidence) {
    o.state = ObjectState::kInactive;
  } else if (o.state == ObjectState::kInactive) {
    o.state = ObjectState::kPending;
  }
}

void WorldModel::mergeConverged(ObjectClass object_class) {
  const ClassOptions& c = options_.classes[static_cast<std::size_t>(object_class)];
  for (std::size_t a = 0; a < objects_.size(); ++a) {
    for (std::size_t b = a + 1; b < objects_.size(); ++b) {
      WorldObject& oa = objects_[a];
      WorldObject& ob = objects_[b];
      if (oa.object_class != object_class || ob.object_class != object_class) continue;
      if (isFrozen(oa.state) && isFrozen(ob.state)) continue;
      if (oa.state == ObjectState::kDiscarded || ob.state == ObjectState::kDiscarded) continue;
      // Closeness alone, not a chi-square test: the gate lets about 1% of
      // true re-observations through as new objects, each one as far off as
      // the gate, and those must join their object again.
      if ((oa.position - ob.position).norm() > c.merge_distance_m) continue;
      // Keep the confirmed one, else the older; fuse the information of both.
      const bool keep_b = ob.state == ObjectState::kConfirmed;
      WorldObject& keep = keep_b ? ob : oa;
      const WorldObject& gone = keep_b ? oa : ob;
      if (!isFrozen(keep.state)) {
        const Eigen::Matrix3d ia = keep.covariance.inverse();
        const Eigen::Matrix3d ib = gone.covariance.inverse();
        const Eigen::Matrix3d p = (ia + ib).inverse();
        keep.position = p * (ia * keep.position + ib * gone.position);
        keep.covariance = symmetric(p);
        keep.confidence = 1.0 - (1.0 - keep.confidence) * (1.0 - gone.confidence);
      }
      for (std::size_t s = 0; s < kSensors; ++s) {
        keep.hits[s] += gone.hits[s];
        keep.misses[s] += gone.misses[s];
        keep.last_seen_s[s] = std::max(keep.last_seen_s[s], gone.last_seen_s[s]);
      }
      keep.first_seen_s = std::min(keep.first_seen_s, gone.first_seen_s);
      keep.last_update_s = std::max(keep.last_update_s, gone.last_update_s);
      for (std::size_t l = 0; l < keep.label_votes.size(); ++l) keep.label_votes[l] += gone.label_votes[l];
      updateState(keep);
      const std::size_t erase = keep_b ? a : b;
      objects_.erase(objects_.begin() + static_cast<std::ptrdiff_t>(erase));
      if (erase < seen_this_frame_.size()) {
        seen_this_frame_.erase(seen_this_frame_.begin() + static_cast<std::ptrdiff_t>(erase));
      }
      ++merges_;
      // Start over: indices moved.
      a = static_cast<std::size_t>(-1);
      break;
    }
  }
}

WorldModel::VerdictResult WorldModel::setVerdict(std::uint32_t id, ObjectState verdict) {
  if (verdict != ObjectState::kConfirmed && verdict != ObjectState::kDiscarded) return VerdictResult::kNotAVerdict;
  WorldObject* o = findMutable(id);
  if (o == nullptr) return VerdictResult::kUnknownId;
  if (isFrozen(o->state)) return VerdictResult::kFrozen;
  o->state = verdict;
  ++version_;
  return VerdictResult::kApplied;
}

void WorldModel::reanchor(const std::function<std::optional<Pose2D>(std::int64_t)>& node_pose) {
  bool moved = false;
  for (WorldObject& o : objects_) {
    if (o.anchor_node < 0) continue;
    const auto pose = node_pose(o.anchor_node);
    if (!pose) continue;
    const Eigen::Vector3d moved_to = transformPoint(*pose, o.anchor_offset);
    const double turn = normalizeAngle(pose->yaw - o.anchor_pose.yaw);
    Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
    rotation.topLeftCorner<2, 2>() << std::cos(turn), -std::sin(turn), std::sin(turn), std::cos(turn);
    o.covariance = symmetric(rotation * o.covariance * rotation.transpose());
    o.position = moved_to;
    o.anchor_pose = *pose;
    moved = true;
  }
  if (moved) ++version_;
}

const WorldObject* WorldModel::find(std::uint32_t id) const noexcept {
  const auto it = std::find_if(objects_.begin(), objects_.end(), [id](const WorldObject& o) { return o.id == id; });
  return it == objects_.end() ? nullptr : &*it;
}

WorldObject* WorldModel::findMutable(std::uint32_t id) noexcept {
  return const_cast<WorldObject*>(std::as_const(*this).find(id));  // NOLINT: the same object, non-const here
}

void WorldModel::restore(const WorldObject& object) {
  objects_.push_back(object);
  next_id_ = std::max(next_id_, object.id + 1);
  ++version_;
}

}  // namespace usard::worldmodel
