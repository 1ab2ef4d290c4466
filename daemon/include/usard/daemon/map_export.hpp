#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>

#include <opencv2/core/mat.hpp>

#include "usard/core/error.hpp"
#include "usard/core/pose.hpp"
#include "usard/core/slam/log_odds_grid.hpp"
#include "usard/core/worldmodel/world_model.hpp"

namespace usard::daemon {

/// map_server's thresholds: p > 0.65 occupied (0), p < 0.196 free (254),
/// otherwise and never seen unknown (205).
inline constexpr double kOccupiedThreshold = 0.65;
inline constexpr double kFreeThreshold = 0.196;

/// Writes `<stem>.pgm` and `<stem>.yaml` for map_server (ROS 1 and 2): the
/// trinary image, the resolution, and the origin of the lower-left pixel's
/// corner in the map frame. Both are written atomically.
[[nodiscard]] Status writeMapServerPair(const slam::LogOddsGrid& grid, const std::string& stem);

/// A grid read back from a map_server pair: occupied, free and unknown cells
/// become the grid's clamp values and unknown.
[[nodiscard]] Expected<slam::LogOddsGrid> readMapServerPair(const std::string& yaml_path);

/// One world-model object as the map draws it.
struct MapObject {
  std::uint32_t id{0};
  worldmodel::ObjectClass object_class{worldmodel::ObjectClass::kVictim};
  worldmodel::ObjectState state{worldmodel::ObjectState::kPending};
  double x_m{0}, y_m{0};
  double var_x{0}, cov_xy{0}, var_y{0};  ///< the position's covariance in the floor plane [m^2]
  double confidence{0};
  std::string label;  ///< hazmat signs
};

/// The operator's picture, in the RoboCup rescue (hector_geotiff) look: a
/// 1 m checkerboard where the map is unknown, free space white, walls dark
/// blue, 1 m grid lines, the robot's path, the map's x and y axes and a 1 m
/// scale bar; numbered victims with their 95% ellipses coloured by state and
/// filled by confidence, hazmat signs as diamonds with their label, and a
/// legend. One pixel per cell. Empty when the grid is.
[[nodiscard]] cv::Mat renderOperatorMap(const slam::LogOddsGrid& grid, std::span<const Pose2D> path,
                                        std::span<const MapObject> objects);

/// The operator's picture as a PNG.
[[nodiscard]] Status writeMapPng(const slam::LogOddsGrid& grid, std::span<const Pose2D> path,
                                 std::span<const MapObject> objects, const std::string& file);

/// Where the map frame lies on the Earth, for incident command: its origin's
/// latitude and longitude (WGS 84) and the direction of its +x axis,
/// clockwise from true north.
struct GeoAnchor {
  double latitude_deg{0.0};
  double longitude_deg{0.0};
  double heading_deg{0.0};
};

/// The same picture as a GeoTIFF, georeferenced with libgeotiff: without an
/// anchor in the map frame (user-defined projected system, metres); with one
/// in the UTM zone of the anchor (WGS 84, EPSG 326xx north / 327xx south),
/// through a model transformation that rotates the map onto the grid (the
/// heading less the meridian convergence at the anchor, from PROJ).
[[nodiscard]] Status writeGeoTiff(const slam::LogOddsGrid& grid, std::span<const Pose2D> path,
                                  std::span<const MapObject> objects, const std::string& file,
                                  const std::optional<GeoAnchor>& anchor = std::nullopt);

/// A map-frame point's UTM easting and northing [m] and the zone's EPSG code
/// for `anchor`; an error for a latitude outside UTM's 80 S to 84 N or when
/// PROJ cannot transform.
struct UtmPoint {
  double easting_m{0.0};
  double northing_m{0.0};
  int epsg{0};
  double grid_heading_rad{0.0};  ///< the map's +x axis, clockwise from grid north
};
[[nodiscard]] Expected<UtmPoint> utmOfMapOrigin(const GeoAnchor& anchor);

/// What a GeoTIFF says about where it is: the world position of the upper
/// left corner and the pixel size, read back with libgeotiff.
struct GeoReference {
  double upper_left_x{0.0};
  double upper_left_y{0.0};
  double pixel_size_x{0.0};
  double pixel_size_y{0.0};
  int width{0};
  int height{0};
  bool projected_user_defined{false};
  bool metres{false};
  int epsg{0};  ///< the projected system's EPSG code, 0 for user-defined
  /// The pixel-to-model transformation (row-major 4x4), when the file has one
  /// instead of a tiepoint and pixel size (an Earth-referenced, rotated map).
  bool has_transformation{false};
  std::array<double, 16> transformation{};
};
[[nodiscard]] Expected<GeoReference> readGeoReference(const std::string& file);

}  // namespace usard::daemon
