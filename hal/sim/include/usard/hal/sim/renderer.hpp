#pragma once

// A software renderer for the simulated cameras: a z-buffered rasterizer of
// the scene's polygons and ellipsoids into depth and primitive buffers,
// then deferred shading into visual RGB (lighting, procedural textures,
// exposure, motion blur, noise) or thermal centi-kelvin (surface
// temperatures, emissivity, optics blur, noise). Buffers are sized once;
// rendering a frame does not allocate.

#include <cstdint>
#include <limits>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "usard/core/worldmodel/camera_model.hpp"
#include "usard/hal/sim/scene.hpp"

namespace usard::hal::sim {

/// A pinhole camera: focal lengths and principal point in pixels.
struct CameraIntrinsics {
  int width{640};
  int height{480};
  float fx{500};
  float fy{500};
  float cx{320};
  float cy{240};

  static CameraIntrinsics fromHorizontalFov(int width, int height, double hfov_rad);
  /// A calibrated camera's pinhole at `width` x `height` (scaled from the
  /// model's own size). The renderer draws no lens distortion.
  static CameraIntrinsics fromModel(const worldmodel::CameraModel& model, int width, int height);
  /// The pixel a camera-frame point (x right, y down, z forward) falls on.
  Eigen::Vector2d project(const Eigen::Vector3d& p) const noexcept {
    return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
  }
};

/// Where a camera is: its optical frame (x right, y down, z forward) in the world.
struct CameraPose {
  Eigen::Matrix3f world_from_camera{Eigen::Matrix3f::Identity()};
  Eigen::Vector3f position{0, 0, 0};

  /// From a sensor frame (x forward, y left, z up) in the world.
  static CameraPose fromSensorFrame(const Eigen::Isometry3d& world_from_sensor);
};

/// Per-frame settings of the visual image.
struct VisualFrameSettings {
  float gain{1.0F};          ///< exposure x sensitivity, relative to a well-exposed office
  float blur_px{0.0F};       ///< horizontal motion blur length
  float noise_sigma{0.01F};  ///< read noise, linear units at gain 1
  std::uint32_t noise_seed{1};
};

struct ThermalFrameSettings {
  float noise_celsius{0.05F};
  std::uint32_t noise_seed{1};
  const std::vector<float>* column_offsets_c{nullptr};  ///< fixed-pattern noise, one per column
};

class SceneRenderer {
 public:
  static constexpr std::uint32_t kNoPrimitive = std::numeric_limits<std::uint32_t>::max();

  /// `supersample` renders at that many times the resolution in each
  /// direction and averages down (the thermal camera uses 2).
  SceneRenderer(const CameraIntrinsics& intrinsics, int supersample = 1);

  /// Fills the depth and primitive buffers. `only_object` >= 0 draws just
  /// that truth object (to measure how much of it the others hide).
  void rasterize(const Scene& scene, const CameraPose& pose, int only_object = -1) noexcept;

  /// Shades the last rasterized frame into 8-bit sRGB, rows `stride` bytes apart.
  void shadeVisual(const Scene& scene, const VisualFrameSettings& settings, std::uint8_t* rgb,
                   std::size_t stride) noexcept;
  /// Shades the last rasterized frame into 16-bit centi-kelvin.
  void shadeThermal(const Scene& scene, const ThermalFrameSettings& settings, std::uint16_t* ck,
                    std::size_t stride_px) noexcept;

  /// The truth object visible at each pixel of the rasterized frame (at the
  /// render resolution: width x height times the supersampling), 0 for the building.
  void objectBuffer(const Scene& scene, std::vector<std::uint16_t>& out) const;
  /// Whether the upper body of a person shows at each pixel (render resolution).
  void upperBodyBuffer(const Scene& scene, std::vector<std::uint8_t>& out) const;

  const CameraIntrinsics& intrinsics() const noexcept { return output_; }
  const CameraIntrinsics& renderIntrinsics() const noexcept { return render_; }
  const std::vector<float>& depth() const noexcept { return depth_; }
  const std::vector<std::uint32_t>& primitives() const noexcept { return primitive_; }

 private:
  void rasterizePolygons(const Scene& scene, int only_object) noexcept;
  void rasterizeEllipsoids(const Scene& scene, int only_object) noexcept;

  CameraIntrinsics output_;
  CameraIntrinsics render_;
  int supersample_;
  CameraPose pose_;
  Eigen::Matrix3f camera_from_world_{Eigen::Matrix3f::Identity()};
  std::vector<float> depth_;  ///< camera z of the nearest surface per pixel
  std::vector<std::uint32_t> primitive_;
  std::vector<float> linear_;          ///< shading scratch: RGB or temperature per pixel
  std::vector<float> inv_ray_length_;  ///< 1 / |(xn, yn, 1)| per pixel
  std::vector<float> row_;             ///< blur scratch
};

}  // namespace usard::hal::sim
