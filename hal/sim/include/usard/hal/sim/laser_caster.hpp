#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "usard/hal/sim/scene.hpp"

namespace usard::hal::sim {

/// Casts a sweep's horizontal beams from one origin. prepare() sorts the
/// scene's obstacles into angular bins once per sweep, so each beam tests
/// only the few obstacles in its direction. Gives the same hits as
/// Scene::castLaserRay; its buffers stop growing after the first sweeps.
class LaserCaster {
 public:
  LaserCaster(const Scene& scene, double height_m, int bins = 2048);

  void prepare(const Eigen::Vector2d& origin, double max_range) noexcept;
  LaserHit cast(double angle_rad) const noexcept;

 private:
  void addInterval(double start, double width, std::uint32_t candidate) noexcept;

  const Scene& scene_;
  double height_m_;
  int bins_;
  double bin_width_;
  Eigen::Vector2d origin_{0, 0};
  double max_range_{0};
  std::vector<std::uint32_t> segments_;    ///< opaque segments spanning the height
  std::vector<std::uint32_t> ellipsoids_;  ///< body parts crossing the height
  struct Interval {
    std::int32_t first_bin, bin_count;
    std::uint32_t candidate;
  };
  std::vector<Interval> intervals_;
  std::vector<std::uint32_t> offsets_;  ///< per bin, into entries_ (CSR)
  std::vector<std::uint32_t> entries_;  ///< candidate: < segments_.size() a segment, else an ellipsoid
};

}  // namespace usard::hal::sim
