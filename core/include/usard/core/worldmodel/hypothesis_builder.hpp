#pragma once

// From a detector's box to a world-model hypothesis z = [d, alpha, beta]:
// the box's centre through the calibrated camera gives the bearing and the
// elevation; the distance comes from the laser when it sees the object (the
// nearest surface that enough beams inside the box's bearing span hit), else from the
// box's height through the class's size prior, else none (bearing only).

#include <optional>
#include <span>

#include "usard/core/worldmodel/camera_model.hpp"
#include "usard/core/worldmodel/measurement.hpp"
#include "usard/core/worldmodel/world_model.hpp"

namespace usard::worldmodel {

/// A detector's box in image pixels, and the point it is placed from.
struct ImageBox {
  double x_px{0}, y_px{0}, width_px{0}, height_px{0};
  double center_x_px{0}, center_y_px{0};
};

/// One laser scan as the builder needs it: ranges by beam, and where the
/// laser sits on the robot (its scan plane is horizontal at mount.z_m).
struct LaserScanView {
  std::span<const float> ranges;
  double angle_min_rad{0};
  double angle_increment_rad{0};
  double range_min_m{0};
  double range_max_m{0};
  SensorMount mount;
};

struct HypothesisOptions {
  /// Angular noise of a box's centre [rad] (bearing and elevation).
  double angle_sigma_rad{0.02};
  /// And a share of the box's own angular size: where on an extended object
  /// a box's centre falls varies with the view (a blob that covers part of
  /// a body, a box that fits loosely). 0.25: the box's half-width is 2 sigma.
  double extent_sigma_fraction{0.25};
  /// The laser's range noise along the object's surface [m].
  double laser_distance_sigma_m{0.1};
  /// At least this many finite beams inside the bearing span, within the
  /// object's depth of the nearest of them.
  int min_laser_beams{3};
  double object_depth_m{0.4};
  /// The object's size behind the box height: the box spans this many metres
  /// (a full-body person detector's box: about a person's height), or 0 for
  /// none (thermal blobs have no size prior).
  double box_height_m{0.0};
  /// The box prior's relative distance noise (people differ in height, and
  /// boxes fit loosely).
  double box_distance_relative_sigma{0.3};
  /// The farthest distance the builder gives; beyond it the box is bearing only.
  double max_distance_m{15.0};
};

/// What the builder found, and from which source.
struct BuiltHypothesis {
  Hypothesis hypothesis;
  /// The laser's median range and beam count, when the laser was used.
  double laser_range_m{0.0};
  int laser_beams{0};
};

/// `robot_motion` is the robot's motion from the scan's time to the frame's
/// (scan frame to frame time, in the robot frame): the scan's beams are
/// moved by it. Nullopt scan: no laser distance.
[[nodiscard]] BuiltHypothesis buildHypothesis(const ImageBox& box, const CameraModel& camera,
                                              const SensorMount& camera_mount, const LaserScanView* scan,
                                              const Pose2D& scan_to_frame, const HypothesisOptions& options) noexcept;

}  // namespace usard::worldmodel
