#pragma once

// Objects from bearings alone. A hypothesis with no distance (no laser
// return inside its box, no size prior, as a thermal hot spot below the
// laser's plane) cannot create an object on its own, but the robot moves:
// rays at one victim from several places cross where it lies. Rays that
// found no object are kept a while; when a new one crosses enough of them,
// seen from places far enough apart, the weighted least-squares point of
// all of them (each ray weighted by its angular noise at its range and the
// robot's position noise) becomes an object with the inverse of their
// information as its covariance.
//
// A ghost (rays at two different things crossing) needs every ray to pass
// within its gate of one point from at least `min_views` separate places,
// which two things seen from a moving robot rarely do.
//
// No I/O, no threads; no allocation after construction.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include <Eigen/Core>

#include "usard/core/worldmodel/object_class.hpp"

namespace usard::worldmodel {

/// One bearing-only hypothesis, in the map frame.
struct BearingRay {
  ObjectClass object_class{ObjectClass::kVictim};
  Sensor sensor{Sensor::kVisual};
  double time_s{0.0};
  Eigen::Vector3d origin{Eigen::Vector3d::Zero()};      ///< the sensor
  Eigen::Vector3d direction{Eigen::Vector3d::UnitX()};  ///< unit
  double angular_variance{1e-3};                        ///< rad^2, the hypothesis's and the robot's yaw
  double position_variance{1e-4};                       ///< m^2, the robot's, per horizontal axis
  double lambda{0.0};                                   ///< its weight in the model (score, ...)
};

struct TriangulationOptions {
  /// Off by default (world_model.triangulation): among thermal clutter
  /// (many small lukewarm blobs a frame) chance crossings pass the test, and
  /// the objects they make then take up the clutter's later rays.
  bool enabled{false};
  std::size_t max_rays{128};  ///< kept at once (all classes); the oldest goes first
  double window_s{20.0};      ///< rays older than this are forgotten
  double min_parallax_rad{0.1};
  double min_baseline_m{0.25};  ///< between the places two views were taken from
  int min_views{3};             ///< places (min_baseline_m apart) whose rays support the point
  double gate{9.21};            ///< chi-square, 2 degrees of freedom, 99%: a ray's miss
  double min_range_m{0.3};
  double max_range_m{8.0};
  /// The point's largest horizontal standard deviation: poorer geometry
  /// waits for more rays (0.3 m keeps 3 sigma inside the 1 m that finds a victim).
  double max_sigma_m{0.3};
};

struct Triangulation {
  Eigen::Vector3d position{Eigen::Vector3d::Zero()};
  Eigen::Matrix3d covariance{Eigen::Matrix3d::Identity()};
  int views{0};
  std::span<const BearingRay> rays;  ///< the rays it used, the new one last; valid until the next call
};

class BearingTriangulator {
 public:
  explicit BearingTriangulator(const TriangulationOptions& options);

  /// The point where `ray` and kept rays of its class cross, if they are
  /// enough (the rays it used are no longer kept); otherwise keeps `ray`
  /// and returns nullopt. Rays older than the window are forgotten first.
  [[nodiscard]] std::optional<Triangulation> addOrTriangulate(const BearingRay& ray);

  [[nodiscard]] std::size_t kept() const noexcept { return rays_.size(); }
  /// Rays dropped unused because the store was full.
  [[nodiscard]] std::uint64_t displaced() const noexcept { return displaced_; }
  [[nodiscard]] const TriangulationOptions& options() const noexcept { return options_; }

  /// The normalised squared miss of `point` from `ray` (its perpendicular
  /// distance over its standard deviation at that range), or nullopt when
  /// the point is behind the sensor, nearer than min_range_m or beyond
  /// max_range_m along the ray.
  [[nodiscard]] std::optional<double> missSquared(const BearingRay& ray, const Eigen::Vector3d& point) const noexcept;

 private:
  /// Weighted least squares over `rays_[indices]` and `extra`; false when
  /// the geometry has no unique point.
  bool solve(std::span<const int> indices, const BearingRay& extra, Eigen::Vector3d& point,
             Eigen::Matrix3d& information) const noexcept;
  int countViews(std::span<const int> indices, const BearingRay& extra) const noexcept;

  TriangulationOptions options_;
  std::vector<BearingRay> rays_;
  std::uint64_t displaced_{0};
  // Scratch, reserved once.
  std::vector<int> support_, best_support_, pair_;
  std::vector<BearingRay> used_;
  mutable std::vector<Eigen::Vector3d> view_origins_;
};

}  // namespace usard::worldmodel
