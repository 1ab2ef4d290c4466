#include "usard/core/worldmodel/hypothesis_builder.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace usard::worldmodel {
namespace {

/// The 2D point `p` (robot frame at the frame's time) in the robot frame at
/// the scan's time.
Eigen::Vector2d intoScanFrame(const Pose2D& scan_to_frame, const Eigen::Vector2d& p) {
  const double c = std::cos(scan_to_frame.yaw);
  const double s = std::sin(scan_to_frame.yaw);
  return {scan_to_frame.x + c * p.x() - s * p.y(), scan_to_frame.y + s * p.x() + c * p.y()};
}

Eigen::Vector2d fromScanFrame(const Pose2D& scan_to_frame, const Eigen::Vector2d& p) {
  const double c = std::cos(scan_to_frame.yaw);
  const double s = std::sin(scan_to_frame.yaw);
  const double dx = p.x() - scan_to_frame.x;
  const double dy = p.y() - scan_to_frame.y;
  return {c * dx + s * dy, -s * dx + c * dy};
}

}  // namespace

BuiltHypothesis buildHypothesis(const ImageBox& box, const CameraModel& camera, const SensorMount& camera_mount,
                                const LaserScanView* scan, const Pose2D& scan_to_frame,
                                const HypothesisOptions& options) noexcept {
  BuiltHypothesis out;
  Hypothesis& h = out.hypothesis;
  const Eigen::Matrix3d mount_r = camera_mount.rotation();
  const Eigen::Vector3d camera_origin = camera_mount.translation();
  // The centre's ray, in the camera's sensor frame: bearing and elevation.
  const Eigen::Vector3d centre_ray = camera.ray(box.center_x_px, box.center_y_px);
  const Measurement direction = toSpherical(centre_ray);
  h.z = {0.0, direction[kBearing], direction[kElevation]};
  // The box's angular width and height around its centre.
  const Measurement left = toSpherical(camera.ray(box.x_px, box.center_y_px));
  const Measurement right = toSpherical(camera.ray(box.x_px + box.width_px, box.center_y_px));
  const Measurement top_edge = toSpherical(camera.ray(box.center_x_px, box.y_px));
  const Measurement bottom_edge = toSpherical(camera.ray(box.center_x_px, box.y_px + box.height_px));
  const double width_rad = std::abs(normalizeAngle(left[kBearing] - right[kBearing]));
  const double height_rad = std::abs(top_edge[kElevation] - bottom_edge[kElevation]);
  const double base2 = options.angle_sigma_rad * options.angle_sigma_rad;
  const double fw = options.extent_sigma_fraction * width_rad;
  const double fh = options.extent_sigma_fraction * height_rad;
  h.covariance = Eigen::Vector3d(1.0, base2 + fw * fw, base2 + fh * fh).asDiagonal();
  h.distance_source = DistanceSource::kNone;

  // The box prior, which also gives the laser search its first guess.
  std::optional<double> prior;
  if (options.box_height_m > 0.0 && box.height_px > 1.0) {
    const double d = camera.fy * options.box_height_m / box.height_px;
    if (d > 0.0 && d <= options.max_distance_m) prior = d;
  }

  if (scan != nullptr && scan->angle_increment_rad != 0.0 && !scan->ranges.empty()) {
    // The box's left and right edges at the guessed distance, as bearings
    // from the laser, in the scan's robot frame.
    const double guess = prior.value_or(3.0);
    const auto edgeBearing = [&](double u) {
      const Eigen::Vector3d in_robot = camera_origin + mount_r * (guess * camera.ray(u, box.center_y_px));
      const Eigen::Vector2d in_scan = intoScanFrame(scan_to_frame, in_robot.head<2>());
      const Eigen::Vector2d from_laser = in_scan - Eigen::Vector2d(scan->mount.x_m, scan->mount.y_m);
      return normalizeAngle(std::atan2(from_laser.y(), from_laser.x()) - scan->mount.yaw_rad);
    };
    const double b1 = edgeBearing(box.x_px);
    const double b2 = edgeBearing(box.x_px + box.width_px);
    const double lo = std::min(b1, b2);
    const double hi = std::max(b1, b2);
    std::array<float, 256> in_span{};
    std::size_t count = 0;
    if (hi - lo < 1.5) {  // never a box across the scan's wrap
      // Beam indices of the span, in either scan direction.
      const double at_lo = (lo - scan->angle_min_rad) / scan->angle_increment_rad;
      const double at_hi = (hi - scan->angle_min_rad) / scan->angle_increment_rad;
      const auto first = std::max(0L, static_cast<long>(std::ceil(std::min(at_lo, at_hi))));
      const auto last =
          std::min(static_cast<long>(scan->ranges.size()) - 1, static_cast<long>(std::floor(std::max(at_lo, at_hi))));
      // A near, wide box spans more beams than the buffer holds: take every
      // stride-th one across the whole span, so that the median is the span's.
      const long stride = std::max(1L, (last - first) / static_cast<long>(in_span.size()) + 1);
      for (long i = first; i <= last && count < in_span.size(); i += stride) {
        const float r = scan->ranges[static_cast<std::size_t>(i)];
        if (!std::isfinite(r) || r < scan->range_min_m || r > scan->range_max_m) continue;
        in_span[count++] = r;
      }
    }
    // The object is the nearest surface in its span that enough beams hit:
    // beams beside a thin object (legs, a chair's frame) pass it and reach
    // the wall behind, so the span's median is often the wall's. The first
    // run of min_laser_beams returns within the object's depth, and its median.
    std::optional<double> first_return;
    if (static_cast<int>(count) >= options.min_laser_beams) {
      std::sort(in_span.begin(), in_span.begin() + static_cast<long>(count));
      const auto k = static_cast<std::size_t>(options.min_laser_beams);
      for (std::size_t i = 0; i + k <= count; ++i) {
        if (in_span[i + k - 1] - in_span[i] > options.object_depth_m) continue;
        std::size_t end = i + k;
        while (end < count && in_span[end] - in_span[i] <= options.object_depth_m) ++end;
        first_return = in_span[i + (end - i) / 2];
        break;
      }
    }
    // A box prior that disagrees by more than 3 sigma: the laser saw something else.
    if (first_return && prior &&
        std::abs(*first_return - *prior) > 3.0 * options.box_distance_relative_sigma * *prior) {
      first_return.reset();
    }
    if (first_return) {
      const double range = *first_return;
      // The point the laser hit along the box's centre bearing, back in the
      // frame's robot frame, then as a distance along the camera's ray.
      const double centre_bearing = 0.5 * (lo + hi) + scan->mount.yaw_rad;
      const Eigen::Vector2d hit_scan = Eigen::Vector2d(scan->mount.x_m, scan->mount.y_m) +
                                       range * Eigen::Vector2d(std::cos(centre_bearing), std::sin(centre_bearing));
      const Eigen::Vector2d hit = fromScanFrame(scan_to_frame, hit_scan);
      const Eigen::Vector3d ray_robot = mount_r * centre_ray;
      const double horizontal_ray = ray_robot.head<2>().norm();
      const double horizontal = (hit - camera_origin.head<2>()).norm();
      const double d = horizontal_ray > 1e-6 ? horizontal / horizontal_ray : 0.0;
      // The laser sees the object only where its plane crosses the box:
      // the box's top and bottom rays, at that distance, straddle its height.
      const auto heightAt = [&](double v) {
        const Eigen::Vector3d r = mount_r * camera.ray(box.center_x_px, v);
        return camera_origin.z() + r.z() * (horizontal / std::max(r.head<2>().norm(), 1e-6));
      };
      const double top = heightAt(box.y_px);
      const double bottom = heightAt(box.y_px + box.height_px);
      if (d > 0.0 && d <= options.max_distance_m && bottom <= scan->mount.z_m && scan->mount.z_m <= top) {
        h.z[kDistance] = d;
        h.covariance(0, 0) = options.laser_distance_sigma_m * options.laser_distance_sigma_m;
        h.distance_source = DistanceSource::kLaser;
        out.laser_range_m = range;
        out.laser_beams = static_cast<int>(count);
        return out;
      }
    }
  }
  if (prior) {
    h.z[kDistance] = *prior;
    const double sigma = options.box_distance_relative_sigma * *prior;
    h.covariance(0, 0) = sigma * sigma;
    h.distance_source = DistanceSource::kBoxPrior;
  }
  return out;
}

}  // namespace usard::worldmodel
