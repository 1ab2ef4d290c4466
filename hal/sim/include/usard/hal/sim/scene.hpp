#pragma once

// The 3-D world every simulated sensor looks at: textured planar polygons
// (walls, floor, ceiling, furniture, heat sources, signs), ellipsoids (the
// body parts of people and mannequins), materials with colour, temperature
// and laser properties, and the truth objects they belong to. Built once from
// a scenario and read-only afterwards, so all device threads share it.

#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "usard/core/error.hpp"
#include "usard/hal/sim/scenario.hpp"

namespace usard::hal::sim {

struct LinearRgb {
  float r{0.5F};
  float g{0.5F};
  float b{0.5F};
};

enum class SurfaceTexture : std::uint8_t {
  kPlain,
  kPlaster,
  kWood,
  kTiles,
  kMetal,
  kGlass,
  kCarpet,
  kConcrete,
  kPlywood,
  kStripes,  ///< clothing, radiator fins: albedo/albedo2 bands
  kChecks,   ///< clothing
  kImage,    ///< a placard or poster image
};

struct SurfaceMaterial {
  LinearRgb albedo;
  LinearRgb albedo2{0.3F, 0.3F, 0.3F};
  SurfaceTexture texture{SurfaceTexture::kPlain};
  float texture_scale_m{0.3F};
  float temperature_c{20.0F};
  float temperature_gradient_c_per_m{0.0F};  ///< along world z, about z = 1.2 m
  float laser_reflectivity{0.8F};            ///< 0..1; dark surfaces return only at short range
  bool laser_transparent{false};             ///< glass: the beam goes through
  std::int32_t image{-1};                    ///< index into Scene::images() for kImage
};

enum class ObjectKind : std::uint8_t { kStructure, kVictim, kMannequin, kHeatSource, kHazmatSign, kPoster };

std::string_view objectKindName(ObjectKind kind) noexcept;

/// Something the ground truth lists. Index 0 of Scene::objects() is the
/// building itself (walls, floor, furniture).
struct SceneObject {
  ObjectKind kind{ObjectKind::kStructure};
  std::string id;
  std::string label;              ///< posture, hazmat class or heat source kind
  Eigen::Vector3d position;       ///< world frame: a person's torso centre, a sign's centre
  Eigen::Vector3d head{0, 0, 0};  ///< people: the head's centre
  double heading_rad{0};
  double height_m{0};
  double temperature_c{0};
};

/// A convex planar polygon, two-sided. Texture coordinates are
/// (p - origin) . u_axis and (p - origin) . v_axis: metres for procedural
/// textures, [0, 1] across an image.
struct ScenePolygon {
  std::array<Eigen::Vector3f, 4> vertices;
  std::uint8_t vertex_count{4};
  Eigen::Vector3f normal{0, 0, 1};
  float offset{0};  ///< normal . p for every point p of the plane
  Eigen::Vector3f origin{0, 0, 0};
  Eigen::Vector3f u_axis{1, 0, 0};
  Eigen::Vector3f v_axis{0, 1, 0};
  std::uint16_t material{0};
  std::uint16_t object{0};
};

/// A body part: centre, unit axes as columns, and radii along them.
struct SceneEllipsoid {
  Eigen::Vector3f centre{0, 0, 0};
  Eigen::Matrix3f axes{Eigen::Matrix3f::Identity()};
  Eigen::Vector3f radii{0.1F, 0.1F, 0.1F};
  float bound_radius{0.1F};
  std::uint16_t material{0};
  std::uint16_t object{0};
  bool upper_body{false};  ///< head, neck, chest, upper arms: the "upper body" box
};

struct SceneImage {
  int width{0};
  int height{0};
  std::vector<LinearRgb> pixels;  ///< row-major
};

/// A vertical obstacle for the laser: a segment between two heights.
struct LaserSegment {
  Eigen::Vector2d a;
  Eigen::Vector2d b;
  float z_min{0};
  float z_max{0};
  std::uint16_t material{0};
};

/// What a horizontal laser beam hit.
struct LaserHit {
  double range{std::numeric_limits<double>::infinity()};
  std::uint16_t material{0};
  std::uint16_t object{0};
};

class Scene {
 public:
  /// Builds the scene a scenario describes. Placard and poster images named
  /// by the scenario are loaded here; an unreadable image is an error.
  static Expected<Scene> build(const Scenario& scenario);

  const std::vector<ScenePolygon>& polygons() const noexcept { return polygons_; }
  const std::vector<SceneEllipsoid>& ellipsoids() const noexcept { return ellipsoids_; }
  const std::vector<SurfaceMaterial>& materials() const noexcept { return materials_; }
  const std::vector<SceneImage>& images() const noexcept { return images_; }
  const std::vector<SceneObject>& objects() const noexcept { return objects_; }
  const std::vector<LaserSegment>& laserSegments() const noexcept { return laser_segments_; }

  /// Ceiling light level at a floor position, smoothed between areas (a
  /// table lookup: the renderer calls it for every pixel).
  float lightLevel(float x, float y) const noexcept {
    const float fx = (x - light_origin_x_) * kLightLookupPerMetre;
    const float fy = (y - light_origin_y_) * kLightLookupPerMetre;
    const int c = fx <= 0 ? 0 : (fx >= static_cast<float>(lookup_cols_ - 1) ? lookup_cols_ - 1 : static_cast<int>(fx));
    const int r = fy <= 0 ? 0 : (fy >= static_cast<float>(lookup_rows_ - 1) ? lookup_rows_ - 1 : static_cast<int>(fy));
    return lookup_[static_cast<std::size_t>(r * lookup_cols_ + c)];
  }
  double ambientCelsius() const noexcept { return ambient_c_; }
  double ceilingHeight() const noexcept { return ceiling_m_; }
  Eigen::AlignedBox2d bounds() const noexcept { return bounds_; }

  /// The nearest opaque surface along a horizontal beam at height z, by brute
  /// force over every obstacle (the reference the laser's faster caster is
  /// tested against). Glass lets the beam through.
  LaserHit castLaserRay(const Eigen::Vector2d& origin, double z, double angle_rad, double max_range) const noexcept;

  /// Distance along a ray to the ellipsoid, or +inf (exposed for the casters).
  static double intersect(const SceneEllipsoid& e, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir) noexcept;

  /// The compass disturbance at a floor position: the horizontal field that
  /// metal walls and furniture add there [µT, world frame].
  Eigen::Vector2d magneticDisturbance(const Eigen::Vector2d& p) const noexcept;

 private:
  std::uint16_t addMaterial(const SurfaceMaterial& m);
  void addQuad(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1, const Eigen::Vector3d& p2,
               const Eigen::Vector3d& p3, std::uint16_t material, std::uint16_t object, const Eigen::Vector3d& origin,
               const Eigen::Vector3d& u_axis, const Eigen::Vector3d& v_axis);
  void addBox(const Eigen::Vector2d& centre, double heading, const Eigen::Vector3d& size, double z0,
              std::uint16_t material, std::uint16_t object, bool with_bottom);
  void addFigure(const Figure& figure, ObjectKind kind, double ambient_c);
  void addWallSign(const WallSign& sign, ObjectKind kind, const std::string& label, SceneImage image, bool diamond);
  void buildLightGrid(const Scenario& scenario);

  std::vector<ScenePolygon> polygons_;
  std::vector<SceneEllipsoid> ellipsoids_;
  std::vector<SurfaceMaterial> materials_;
  std::vector<SceneImage> images_;
  std::vector<SceneObject> objects_;
  std::vector<LaserSegment> laser_segments_;
  struct MetalSegment {
    Eigen::Vector2d a, b;
    double strength_ut;
  };
  std::vector<MetalSegment> metal_;
  float smoothLight(float x, float y) const noexcept;
  static constexpr float kLightLookupPerMetre = 10.0F;
  std::vector<float> light_;   ///< grid over bounds_, kLightCell metres
  std::vector<float> lookup_;  ///< light_ resampled every 10 cm
  int lookup_cols_{1};
  int lookup_rows_{1};
  float light_origin_x_{0};
  float light_origin_y_{0};
  int light_cols_{0};
  int light_rows_{0};
  double ambient_c_{20};
  double ceiling_m_{2.5};
  Eigen::AlignedBox2d bounds_;
};

/// The standard material of a scenario surface (colour, texture, temperature, laser).
SurfaceMaterial surfaceMaterial(Material m, double ambient_c);

}  // namespace usard::hal::sim
