#include "usard/daemon/map_export.hpp"

#include <geotiff/geo_normalize.h>
#include <geotiff/geotiff.h>
#include <geotiff/geotiffio.h>
#include <geotiff/xtiffio.h>
#include <proj.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>
#include <sstream>
#include <vector>

#include <fmt/format.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "usard/daemon/persistence.hpp"

namespace usard::daemon {
namespace {

using slam::CellBox;
using slam::CellIndex;
using slam::LogOddsGrid;

unsigned char trinary(const LogOddsGrid& grid, CellIndex c) {
  if (!grid.isKnown(c)) return 205;
  const float p = grid.probability(c);
  if (p > kOccupiedThreshold) return 0;
  if (p < kFreeThreshold) return 254;
  return 205;
}

/// The map frame position of the lower-left corner of the lower-left cell.
Eigen::Vector2d lowerLeftCorner(const LogOddsGrid& grid) {
  const CellBox b = grid.bounds();
  return {(b.min.x - 0.5) * grid.resolution(), (b.min.y - 0.5) * grid.resolution()};
}

}  // namespace

Status writeMapServerPair(const LogOddsGrid& grid, const std::string& stem) {
  if (grid.empty()) return fail(Error::invalidArgument("the map is empty"));
  const CellBox b = grid.bounds();
  std::string pgm =
      fmt::format("P5\n# usard map, {} m per cell\n{} {}\n255\n", grid.resolution(), b.width(), b.height());
  pgm.reserve(pgm.size() + static_cast<std::size_t>(b.width()) * static_cast<std::size_t>(b.height()));
  for (int y = b.max.y; y >= b.min.y; --y) {  // the image's first row is the map's top
    for (int x = b.min.x; x <= b.max.x; ++x) pgm.push_back(static_cast<char>(trinary(grid, {x, y})));
  }
  if (auto s = writeFileAtomically(stem + ".pgm", pgm); !s) return s;
  const Eigen::Vector2d origin = lowerLeftCorner(grid);
  const std::string image = std::filesystem::path(stem + ".pgm").filename().string();
  const std::string yaml = fmt::format(
      "image: {}\nmode: trinary\nresolution: {}\norigin: [{:.6f}, {:.6f}, 0.0]\nnegate: 0\noccupied_thresh: {}\n"
      "free_thresh: {}\n",
      image, grid.resolution(), origin.x(), origin.y(), kOccupiedThreshold, kFreeThreshold);
  return writeFileAtomically(stem + ".yaml", yaml);
}

Expected<LogOddsGrid> readMapServerPair(const std::string& yaml_path) {
  if (std::error_code ec; !std::filesystem::is_regular_file(yaml_path, ec)) {
    return fail(Error::unavailable(fmt::format("{}: no such map file", yaml_path)));
  }
  YAML::Node doc;
  try {
    doc = YAML::LoadFile(yaml_path);
  } catch (const YAML::Exception& e) {
    return fail(Error::invalidArgument(fmt::format("{}: {}", yaml_path, e.what())));
  }
  double resolution = 0.0;
  std::string image;
  std::vector<double> origin;
  try {
    resolution = doc["resolution"].as<double>();
    image = doc["image"].as<std::string>();
    origin = doc["origin"].as<std::vector<double>>();
  } catch (const YAML::Exception& e) {
    return fail(Error::invalidArgument(fmt::format("{}: needs image, resolution and origin: {}", yaml_path, e.what())));
  }
  if (!(resolution > 0.0 && resolution < 10.0) || origin.size() != 3) {
    return fail(Error::invalidArgument(fmt::format("{}: bad resolution or origin", yaml_path)));
  }
  const std::filesystem::path pgm_path = std::filesystem::path(yaml_path).parent_path() / image;
  std::ifstream in(pgm_path, std::ios::binary);
  if (!in) return fail(Error::unavailable(fmt::format("{}: cannot open", pgm_path.string())));
  std::string magic;
  in >> magic;
  const auto skipComments = [&] {
    in >> std::ws;
    while (in.peek() == '#') {
      std::string line;
      std::getline(in, line);
      in >> std::ws;
    }
  };
  int width = 0, height = 0, maxval = 0;
  skipComments();
  in >> width;
  skipComments();
  in >> height;
  skipComments();
  in >> maxval;
  in.get();
  constexpr int kMaxSide = 1 << 15;
  if (magic != "P5" || !in || width <= 0 || height <= 0 || width > kMaxSide || height > kMaxSide || maxval != 255) {
    return fail(Error::invalidArgument(fmt::format("{}: not an 8-bit binary PGM", pgm_path.string())));
  }
  std::vector<unsigned char> pixels(static_cast<std::size_t>(width) * static_cast<std::size_t>(height));
  in.read(reinterpret_cast<char*>(pixels.data()), static_cast<std::streamsize>(pixels.size()));
  if (in.gcount() != static_cast<std::streamsize>(pixels.size())) {
    return fail(Error::invalidArgument(fmt::format("{}: truncated image", pgm_path.string())));
  }
  slam::LogOddsGridOptions options;
  options.resolution_m = resolution;
  LogOddsGrid grid(options);
  const CellIndex min{static_cast<int>(std::lround(origin[0] / resolution + 0.5)),
                      static_cast<int>(std::lround(origin[1] / resolution + 0.5))};
  grid.growToContain({min, {min.x + width - 1, min.y + height - 1}});
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const unsigned char v =
          pixels[static_cast<std::size_t>(row) * static_cast<std::size_t>(width) + static_cast<std::size_t>(col)];
      const double p = (255.0 - v) / 255.0;
      const CellIndex c{min.x + col, min.y + height - 1 - row};
      if (p > kOccupiedThreshold) {
        grid.setLogOdds(c, options.max_log_odds);
      } else if (p < kFreeThreshold) {
        grid.setLogOdds(c, options.min_log_odds);
      }
    }
  }
  return grid;
}

namespace {

/// BGR colours of the objects' states.
cv::Scalar stateColour(worldmodel::ObjectState s) {
  switch (s) {
    case worldmodel::ObjectState::kConfirmed: return {0, 150, 0};
    case worldmodel::ObjectState::kActive: return {0, 0, 220};
    case worldmodel::ObjectState::kPending: return {0, 140, 255};
    case worldmodel::ObjectState::kInactive: return {150, 150, 150};
    case worldmodel::ObjectState::kDiscarded: return {90, 90, 90};
  }
  return {0, 0, 0};
}

/// The 95% ellipse (chi-square 2 dof, 5.991) of a 2x2 covariance: the
/// semi-axes in metres and the angle of the first one.
struct Ellipse95 {
  double a_m, b_m, angle_rad;
};
Ellipse95 ellipse95(double xx, double xy, double yy) {
  const double mean = 0.5 * (xx + yy);
  const double diff = std::sqrt(std::max(0.0, 0.25 * (xx - yy) * (xx - yy) + xy * xy));
  const double l1 = std::max(0.0, mean + diff), l2 = std::max(0.0, mean - diff);
  constexpr double kChi2_95 = 5.991;
  return {std::sqrt(kChi2_95 * l1), std::sqrt(kChi2_95 * l2), 0.5 * std::atan2(2.0 * xy, xx - yy)};
}

}  // namespace

cv::Mat renderOperatorMap(const LogOddsGrid& grid, std::span<const Pose2D> path, std::span<const MapObject> objects) {
  if (grid.empty()) return {};
  const CellBox b = grid.bounds();
  const double res = grid.resolution();
  const int width = b.width(), height = b.height();
  // Colours (BGR) as in the RoboCup rescue GeoTIFF maps.
  const cv::Vec3b kLight(226, 226, 226), kDark(190, 190, 190), kFree(255, 255, 255), kWall(112, 35, 0);
  const cv::Vec3b kGrid(160, 160, 160), kPath(0, 128, 255);
  cv::Mat image(height, width, CV_8UC3);
  const int cells_per_metre = std::max(1, static_cast<int>(std::lround(1.0 / res)));
  for (int y = b.max.y; y >= b.min.y; --y) {
    auto* row = image.ptr<cv::Vec3b>(b.max.y - y);
    for (int x = b.min.x; x <= b.max.x; ++x) {
      const CellIndex c{x, y};
      const unsigned char t = trinary(grid, c);
      const int mx = static_cast<int>(std::floor(x * res)), my = static_cast<int>(std::floor(y * res));
      cv::Vec3b colour = ((mx + my) & 1) != 0 ? kDark : kLight;
      if (t == 254) colour = kFree;
      if (t == 0) colour = kWall;
      if (t != 0 && (x % cells_per_metre == 0 || y % cells_per_metre == 0)) colour = kGrid;
      row[x - b.min.x] = colour;
    }
  }
  const auto toPixel = [&](double wx, double wy) {
    return cv::Point(static_cast<int>(std::lround(wx / res)) - b.min.x,
                     b.max.y - static_cast<int>(std::lround(wy / res)));
  };
  for (std::size_t i = 1; i < path.size(); ++i) {
    cv::line(image, toPixel(path[i - 1].x, path[i - 1].y), toPixel(path[i].x, path[i].y), kPath, 2, cv::LINE_AA);
  }
  // Axes at the map origin (x red, y green, 1 m) and a 1 m scale bar.
  const cv::Point origin = toPixel(0, 0);
  cv::arrowedLine(image, origin, toPixel(1, 0), {0, 0, 220}, 2);
  cv::arrowedLine(image, origin, toPixel(0, 1), {0, 160, 0}, 2);
  cv::putText(image, "x", toPixel(1.1, 0.05), cv::FONT_HERSHEY_PLAIN, 0.9, {0, 0, 220}, 1);
  const cv::Point bar{10, height - 12};
  cv::line(image, bar, bar + cv::Point(cells_per_metre, 0), {0, 0, 0}, 3);
  cv::putText(image, "1 m", bar + cv::Point(cells_per_metre + 4, 4), cv::FONT_HERSHEY_PLAIN, 1.0, {0, 0, 0}, 1);

  // The objects: 95% ellipses filled by confidence, outlined in their
  // state's colour; victims numbered circles, hazmat signs diamonds with
  // their label. Numbers are the objects' ids, as in pois.csv.
  for (const MapObject& obj : objects) {
    const Ellipse95 e = ellipse95(obj.var_x, obj.cov_xy, obj.var_y);
    const cv::Point c = toPixel(obj.x_m, obj.y_m);
    const cv::Size axes(std::max(2, static_cast<int>(std::lround(e.a_m / res))),
                        std::max(2, static_cast<int>(std::lround(e.b_m / res))));
    // The fill blended by the object's confidence, in the ellipse's box only.
    const int reach = std::max(axes.width, axes.height) + 1;
    const cv::Rect roi =
        cv::Rect(c.x - reach, c.y - reach, 2 * reach + 1, 2 * reach + 1) & cv::Rect(0, 0, width, height);
    if (roi.area() == 0) continue;
    cv::Mat patch = image(roi);
    cv::Mat filled = patch.clone();
    // Image rows grow downwards: the angle is mirrored.
    cv::ellipse(filled, c - roi.tl(), axes, -e.angle_rad * 180.0 / std::numbers::pi, 0, 360, stateColour(obj.state),
                cv::FILLED, cv::LINE_AA);
    const double alpha = 0.1 + 0.5 * std::clamp(obj.confidence, 0.0, 1.0);
    cv::addWeighted(filled, alpha, patch, 1.0 - alpha, 0.0, patch);
  }
  for (const MapObject& o : objects) {
    const Ellipse95 e = ellipse95(o.var_x, o.cov_xy, o.var_y);
    const cv::Point c = toPixel(o.x_m, o.y_m);
    const cv::Scalar colour = stateColour(o.state);
    const cv::Size axes(std::max(2, static_cast<int>(std::lround(e.a_m / res))),
                        std::max(2, static_cast<int>(std::lround(e.b_m / res))));
    cv::ellipse(image, c, axes, -e.angle_rad * 180.0 / std::numbers::pi, 0, 360, colour, 1, cv::LINE_AA);
    const int r = 5;
    std::string text = std::to_string(o.id);
    if (o.object_class == worldmodel::ObjectClass::kHazmat) {
      const std::vector<cv::Point> diamond{c + cv::Point(0, -r - 1), c + cv::Point(r + 1, 0), c + cv::Point(0, r + 1),
                                           c + cv::Point(-r - 1, 0)};
      cv::fillConvexPoly(image, diamond, {0, 128, 255}, cv::LINE_AA);
      cv::polylines(image, diamond, true, colour, 1, cv::LINE_AA);
      if (!o.label.empty()) text += " " + o.label;
    } else {
      cv::circle(image, c, r, colour, cv::FILLED, cv::LINE_AA);
      // Confidence as the white core: a large one, little confidence.
      cv::circle(image, c, std::max(1, static_cast<int>(std::lround(r * (1.0 - o.confidence)))), {255, 255, 255},
                 cv::FILLED, cv::LINE_AA);
    }
    if (o.state == worldmodel::ObjectState::kDiscarded) {
      cv::line(image, c + cv::Point(-r, -r), c + cv::Point(r, r), {0, 0, 0}, 1, cv::LINE_AA);
    }
    cv::putText(image, text, c + cv::Point(r + 2, -r), cv::FONT_HERSHEY_PLAIN, 0.9, {0, 0, 0}, 1, cv::LINE_AA);
  }
  // The legend, top left.
  struct Entry {
    std::string text;
    cv::Scalar colour;
    bool diamond;
  };
  const std::vector<Entry> legend{{"victim: confirmed", stateColour(worldmodel::ObjectState::kConfirmed), false},
                                  {"victim: active", stateColour(worldmodel::ObjectState::kActive), false},
                                  {"victim: pending", stateColour(worldmodel::ObjectState::kPending), false},
                                  {"victim: inactive", stateColour(worldmodel::ObjectState::kInactive), false},
                                  {"discarded (crossed)", stateColour(worldmodel::ObjectState::kDiscarded), false},
                                  {"hazmat sign", {0, 128, 255}, true},
                                  {"robot path", {0, 128, 255}, false}};
  const int line_h = 13;
  const cv::Rect box(4, 4, 190, line_h * static_cast<int>(legend.size() + 2) + 6);
  if (box.width < width && box.height < height) {
    cv::rectangle(image, box, {255, 255, 255}, cv::FILLED);
    cv::rectangle(image, box, {0, 0, 0}, 1);
    for (std::size_t i = 0; i < legend.size(); ++i) {
      const cv::Point at(12, 4 + line_h * static_cast<int>(i + 1));
      if (i + 1 == legend.size()) {
        cv::line(image, at + cv::Point(-4, -3), at + cv::Point(6, -3), legend[i].colour, 2);
      } else if (legend[i].diamond) {
        const std::vector<cv::Point> d{at + cv::Point(0, -8), at + cv::Point(4, -4), at + cv::Point(0, 0),
                                       at + cv::Point(-4, -4)};
        cv::fillConvexPoly(image, d, legend[i].colour);
      } else {
        cv::circle(image, at + cv::Point(0, -4), 4, legend[i].colour, cv::FILLED);
      }
      cv::putText(image, legend[i].text, at + cv::Point(12, 0), cv::FONT_HERSHEY_PLAIN, 0.9, {0, 0, 0}, 1);
    }
    cv::putText(image, "ellipses: 95% (chi2 5.99)", {12, 4 + line_h * static_cast<int>(legend.size() + 1)},
                cv::FONT_HERSHEY_PLAIN, 0.9, {0, 0, 0}, 1);
    cv::putText(image, "fill: confidence", {12, 4 + line_h * static_cast<int>(legend.size() + 2)},
                cv::FONT_HERSHEY_PLAIN, 0.9, {0, 0, 0}, 1);
  }
  return image;
}

Status writeMapPng(const LogOddsGrid& grid, std::span<const Pose2D> path, std::span<const MapObject> objects,
                   const std::string& file) {
  const cv::Mat image = renderOperatorMap(grid, path, objects);
  if (image.empty()) return fail(Error::invalidArgument("the map is empty"));
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png)) return fail(Error::internal("PNG encoding failed"));
  return writeFileAtomically(file, std::string(png.begin(), png.end()));
}

Expected<UtmPoint> utmOfMapOrigin(const GeoAnchor& anchor) {
  if (!std::isfinite(anchor.latitude_deg) || !std::isfinite(anchor.longitude_deg) ||
      !std::isfinite(anchor.heading_deg) || anchor.latitude_deg < -80.0 || anchor.latitude_deg > 84.0 ||
      anchor.longitude_deg < -180.0 || anchor.longitude_deg > 180.0) {
    return fail(Error::invalidArgument(
        fmt::format("the anchor ({}, {}) is not in UTM's 80 S to 84 N", anchor.latitude_deg, anchor.longitude_deg)));
  }
  const int zone = std::clamp(static_cast<int>(std::floor((anchor.longitude_deg + 180.0) / 6.0)) + 1, 1, 60);
  UtmPoint out;
  out.epsg = (anchor.latitude_deg >= 0.0 ? 32600 : 32700) + zone;
  PJ_CONTEXT* ctx = proj_context_create();
  PJ* raw = proj_create_crs_to_crs(ctx, "EPSG:4326", fmt::format("EPSG:{}", out.epsg).c_str(), nullptr);
  PJ* transform = raw != nullptr ? proj_normalize_for_visualization(ctx, raw) : nullptr;  // lon, lat order
  PJ* utm = proj_create(ctx, fmt::format("EPSG:{}", out.epsg).c_str());
  bool ok = transform != nullptr && utm != nullptr;
  if (ok) {
    const PJ_COORD en = proj_trans(transform, PJ_FWD, proj_coord(anchor.longitude_deg, anchor.latitude_deg, 0, 0));
    out.easting_m = en.xy.x;
    out.northing_m = en.xy.y;
    // Grid north differs from true north by the meridian convergence.
    const PJ_FACTORS f =
        proj_factors(utm, proj_coord(proj_torad(anchor.longitude_deg), proj_torad(anchor.latitude_deg), 0, 0));
    const double convergence = proj_errno(utm) == 0 ? f.meridian_convergence : 0.0;
    out.grid_heading_rad = proj_torad(anchor.heading_deg) - convergence;
    ok = std::isfinite(out.easting_m) && std::isfinite(out.northing_m);
  }
  if (utm != nullptr) proj_destroy(utm);
  if (transform != nullptr) proj_destroy(transform);
  if (raw != nullptr) proj_destroy(raw);
  proj_context_destroy(ctx);
  if (!ok) return fail(Error::internal(fmt::format("PROJ cannot project the anchor into EPSG:{}", out.epsg)));
  return out;
}

Status writeGeoTiff(const LogOddsGrid& grid, std::span<const Pose2D> path, std::span<const MapObject> objects,
                    const std::string& file, const std::optional<GeoAnchor>& anchor) {
  const cv::Mat image = renderOperatorMap(grid, path, objects);
  if (image.empty()) return fail(Error::invalidArgument("the map is empty"));
  std::optional<UtmPoint> utm;
  if (anchor) {
    auto projected = utmOfMapOrigin(*anchor);
    if (!projected) return fail(projected.error());
    utm = *projected;
  }
  const CellBox b = grid.bounds();
  const double res = grid.resolution();
  const int width = b.width(), height = b.height();
  // Like every output: a hidden temporary file, fsync, rename, fsync of the
  // folder, mode 0640 (publishTemporaryFile).
  const std::string tmp = temporaryPathFor(file);
  TIFF* tif = XTIFFOpen(tmp.c_str(), "w");
  if (tif == nullptr) return fail(Error::io(fmt::format("{}: cannot create", tmp)));
  GTIF* gtif = GTIFNew(tif);
  TIFFSetField(tif, TIFFTAG_IMAGEWIDTH, static_cast<std::uint32_t>(width));
  TIFFSetField(tif, TIFFTAG_IMAGELENGTH, static_cast<std::uint32_t>(height));
  TIFFSetField(tif, TIFFTAG_BITSPERSAMPLE, 8);
  TIFFSetField(tif, TIFFTAG_SAMPLESPERPIXEL, 3);
  TIFFSetField(tif, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_RGB);
  TIFFSetField(tif, TIFFTAG_PLANARCONFIG, PLANARCONFIG_CONTIG);
  TIFFSetField(tif, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE);
  TIFFSetField(tif, TIFFTAG_ROWSPERSTRIP, 16);
  // Pixel (0, 0)'s upper-left corner in the map frame, and the pixel size.
  const double upper_left_x = (b.min.x - 0.5) * res;
  const double upper_left_y = (b.max.y + 0.5) * res;
  GTIFKeySet(gtif, GTModelTypeGeoKey, TYPE_SHORT, 1, ModelTypeProjected);
  GTIFKeySet(gtif, GTRasterTypeGeoKey, TYPE_SHORT, 1, RasterPixelIsArea);
  GTIFKeySet(gtif, ProjLinearUnitsGeoKey, TYPE_SHORT, 1, Linear_Meter);
  if (utm) {
    // Pixel (col, row) to the map frame, (ulx + col res, uly - row res), then
    // rotated by the grid heading h and moved to the origin's E, N:
    //   E = E0 + x sin h - y cos h,  N = N0 + x cos h + y sin h.
    const double sh = std::sin(utm->grid_heading_rad), ch = std::cos(utm->grid_heading_rad);
    double m[16] = {res * sh, res * ch,  0, utm->easting_m + upper_left_x * sh - upper_left_y * ch,
                    res * ch, -res * sh, 0, utm->northing_m + upper_left_x * ch + upper_left_y * sh,
                    0,        0,         0, 0,
                    0,        0,         0, 1};
    TIFFSetField(tif, TIFFTAG_GEOTRANSMATRIX, 16, m);
    GTIFKeySet(gtif, ProjectedCSTypeGeoKey, TYPE_SHORT, 1, static_cast<geocode_t>(utm->epsg));
    const std::string citation = fmt::format("usard map, WGS 84 / UTM (EPSG:{})", utm->epsg);
    GTIFKeySet(gtif, GTCitationGeoKey, TYPE_ASCII, 0, citation.c_str());
  } else {
    double tiepoint[6] = {0.0, 0.0, 0.0, upper_left_x, upper_left_y, 0.0};
    double scale[3] = {res, res, 0.0};
    TIFFSetField(tif, TIFFTAG_GEOTIEPOINTS, 6, tiepoint);
    TIFFSetField(tif, TIFFTAG_GEOPIXELSCALE, 3, scale);
    GTIFKeySet(gtif, ProjectedCSTypeGeoKey, TYPE_SHORT, 1, KvUserDefined);
    GTIFKeySet(gtif, GTCitationGeoKey, TYPE_ASCII, 0, "usard map frame (local, metres)");
  }
  GTIFWriteKeys(gtif);
  bool ok = true;
  std::vector<unsigned char> rgb(static_cast<std::size_t>(width) * 3);
  for (int r = 0; r < height && ok; ++r) {
    const auto* src = image.ptr<cv::Vec3b>(r);
    for (int c = 0; c < width; ++c) {
      rgb[static_cast<std::size_t>(c) * 3 + 0] = src[c][2];
      rgb[static_cast<std::size_t>(c) * 3 + 1] = src[c][1];
      rgb[static_cast<std::size_t>(c) * 3 + 2] = src[c][0];
    }
    ok = TIFFWriteScanline(tif, rgb.data(), static_cast<std::uint32_t>(r), 0) == 1;
  }
  // The last strips and the directory go out here; a full disk shows as a
  // failed flush, not in XTIFFClose.
  if (ok) ok = TIFFFlush(tif) == 1;
  GTIFFree(gtif);
  XTIFFClose(tif);
  std::error_code ec;
  if (!ok) {
    std::filesystem::remove(tmp, ec);
    return fail(Error::io(fmt::format("{}: write failed", tmp)));
  }
  return publishTemporaryFile(tmp, file);
}

Expected<GeoReference> readGeoReference(const std::string& file) {
  TIFF* tif = XTIFFOpen(file.c_str(), "r");
  if (tif == nullptr) return fail(Error::unavailable(fmt::format("{}: cannot open as TIFF", file)));
  GeoReference ref;
  std::uint32_t w = 0, h = 0;
  TIFFGetField(tif, TIFFTAG_IMAGEWIDTH, &w);
  TIFFGetField(tif, TIFFTAG_IMAGELENGTH, &h);
  ref.width = static_cast<int>(w);
  ref.height = static_cast<int>(h);
  std::uint16_t count = 0;
  double* values = nullptr;
  bool have_tie = false, have_scale = false;
  if (TIFFGetField(tif, TIFFTAG_GEOTIEPOINTS, &count, &values) == 1 && count >= 6) {
    ref.upper_left_x = values[3];
    ref.upper_left_y = values[4];
    have_tie = true;
  }
  if (TIFFGetField(tif, TIFFTAG_GEOPIXELSCALE, &count, &values) == 1 && count >= 2) {
    ref.pixel_size_x = values[0];
    ref.pixel_size_y = values[1];
    have_scale = true;
  }
  GTIF* gtif = GTIFNew(tif);
  if (gtif != nullptr) {
    geocode_t model = 0, pcs = 0, units = 0;
    GTIFKeyGet(gtif, GTModelTypeGeoKey, &model, 0, 1);
    GTIFKeyGet(gtif, ProjectedCSTypeGeoKey, &pcs, 0, 1);
    GTIFKeyGet(gtif, ProjLinearUnitsGeoKey, &units, 0, 1);
    ref.projected_user_defined = model == ModelTypeProjected && pcs == KvUserDefined;
    ref.metres = units == Linear_Meter;
    ref.epsg = model == ModelTypeProjected && pcs != KvUserDefined ? static_cast<int>(pcs) : 0;
    GTIFFree(gtif);
  }
  if (TIFFGetField(tif, TIFFTAG_GEOTRANSMATRIX, &count, &values) == 1 && count == 16) {
    std::copy(values, values + 16, ref.transformation.begin());
    ref.has_transformation = true;
    ref.pixel_size_x = std::hypot(values[0], values[4]);
    ref.pixel_size_y = std::hypot(values[1], values[5]);
    ref.upper_left_x = values[3];
    ref.upper_left_y = values[7];
  }
  XTIFFClose(tif);
  if (!ref.has_transformation && (!have_tie || !have_scale)) {
    return fail(Error::invalidArgument(fmt::format("{}: no georeference", file)));
  }
  return ref;
}

}  // namespace usard::daemon
