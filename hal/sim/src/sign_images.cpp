#include "usard/hal/sim/sign_images.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <functional>
#include <numbers>

#include <opencv2/imgcodecs.hpp>

namespace usard::hal::sim {
namespace {

/// 5x7 glyphs for the placards' text: one string of 7 rows of 5 cells each.
struct Glyph {
  char c;
  const char* rows;
};
constexpr std::array<Glyph, 39> kFont{{
    {'A', ".###.#...##...#######...##...##...#"},  {'B', "####.#...#####.#...##...##...#####."},
    {'C', ".###.#...##....#....#....#...#.###."},  {'D', "####.#...##...##...##...##...#####."},
    {'E', "######....####.#....#....#....#####"},  {'F', "######....####.#....#....#....#...."},
    {'G', ".###.#...##....#.####...##...#.####"},  {'H', "#...##...#######...##...##...##...#"},
    {'I', ".###...#....#....#....#....#...###."},  {'J', "..###...#....#....#....##..#..##.."},
    {'K', "#...##..#.#.#..##...#.#..#..#.#...#"},  {'L', "#....#....#....#....#....#....#####"},
    {'M', "#...###.###.#.##...##...##...##...#"},  {'N', "#...###..##.#.##..###...##...##...#"},
    {'O', ".###.#...##...##...##...##...#.###."},  {'P', "####.#...##...#####.#....#....#...."},
    {'Q', ".###.#...##...##...##.#.##..#..##.#"},  {'R', "####.#...##...#####.#.#..#..#.#...#"},
    {'S', ".####.....#.....###.....#....#####."},  {'T', "#####..#....#....#....#....#....#.."},
    {'U', "#...##...##...##...##...##...#.###."},  {'V', "#...##...##...##...##...#.#.#...#.."},
    {'W', "#...##...##...##.#.##.#.##.#.#.#.#."},  {'X', "#...##...#.#.#...#...#.#.#...##...#"},
    {'Y', "#...##...#.#.#...#....#....#....#.."},  {'Z', "#####....#...#...#...#...#....#####"},
    {'0', ".###.#...##..###.#.###..##...#.###."},  {'1', "..#...##....#....#....#....#...###."},
    {'2', ".###.#...#....#...#...#...#....#####"}, {'3', "#####...#...#.....#....##...#.###."},
    {'4', "...#...##..#.#.#..#.#####...#....#."},  {'5', "#####....####.....#....##...#.###."},
    {'6', "..##..#...#....####.#...##...#.###."},  {'7', "#####....#...#...#...#....#....#..."},
    {'8', ".###.#...##...#.###.#...##...#.###."},  {'9', ".###.#...##...#.####....#...#..##.."},
    {'.', "..............................##.##"},  {'-', "...............###................."},
    {' ', "..................................."},
}};

const char* glyphRows(char c) {
  for (const auto& g : kFont) {
    if (g.c == c) return g.rows;
  }
  return kFont.back().rows;
}

/// Paints shapes given as predicates on [0,1]^2 (y down), 2x2 supersampled.
class Canvas {
 public:
  Canvas(int width, int height, LinearRgb fill)
      : width_(width), height_(height), hi_(static_cast<std::size_t>(4 * width * height), fill) {}

  void fill(const std::function<bool(double, double)>& inside, LinearRgb colour) {
    const int w = 2 * width_, h = 2 * height_;
    for (int j = 0; j < h; ++j) {
      for (int i = 0; i < w; ++i) {
        if (inside((i + 0.5) / w, (j + 0.5) / h)) hi_[static_cast<std::size_t>(j * w + i)] = colour;
      }
    }
  }

  /// Text centred on (cx, cy), `height` tall (fractions of the canvas height).
  void text(std::string_view s, double cx, double cy, double height, LinearRgb colour) {
    const double cell = height / 7.0;
    const double aspect = static_cast<double>(height_) / width_;
    const double cell_x = cell * aspect;
    const double total = (static_cast<double>(s.size()) * 6 - 1) * cell_x;
    const double x0 = cx - total / 2, y0 = cy - height / 2;
    fill(
        [&](double x, double y) {
          const int col = static_cast<int>(std::floor((x - x0) / cell_x));
          const int row = static_cast<int>(std::floor((y - y0) / cell));
          if (x < x0 || y < y0 || row >= 7 || col < 0) return false;
          const auto ch = static_cast<std::size_t>(col / 6);
          const int cc = col % 6;
          if (ch >= s.size() || cc == 5) return false;
          return glyphRows(s[ch])[row * 5 + cc] == '#';
        },
        colour);
  }

  SceneImage image() const {
    SceneImage img;
    img.width = width_;
    img.height = height_;
    img.pixels.resize(static_cast<std::size_t>(width_ * height_));
    const int w = 2 * width_;
    for (int j = 0; j < height_; ++j) {
      for (int i = 0; i < width_; ++i) {
        LinearRgb sum{0, 0, 0};
        for (int dy = 0; dy < 2; ++dy) {
          for (int dx = 0; dx < 2; ++dx) {
            const LinearRgb& p = hi_[static_cast<std::size_t>((2 * j + dy) * w + 2 * i + dx)];
            sum = {sum.r + p.r / 4, sum.g + p.g / 4, sum.b + p.b / 4};
          }
        }
        img.pixels[static_cast<std::size_t>(j * width_ + i)] = sum;
      }
    }
    return img;
  }

 private:
  int width_;
  int height_;
  std::vector<LinearRgb> hi_;
};

constexpr LinearRgb kWhite{0.92F, 0.92F, 0.90F};
constexpr LinearRgb kBlack{0.01F, 0.01F, 0.01F};
constexpr LinearRgb kRed{0.70F, 0.02F, 0.02F};
constexpr LinearRgb kOrange{0.90F, 0.22F, 0.01F};
constexpr LinearRgb kGreen{0.0F, 0.28F, 0.06F};
constexpr LinearRgb kYellow{0.95F, 0.70F, 0.0F};
constexpr LinearRgb kBlue{0.01F, 0.08F, 0.50F};

enum class Symbol { kFlame, kFlameOverCircle, kSkull, kTrefoil, kCylinder, kBomb, kCorrosive };

struct PlacardSpec {
  LinearRgb top, bottom;
  bool red_white_stripes{false};
  bool black_top_stripes{false};
  Symbol symbol;
  LinearRgb ink;  ///< symbol, border and number
  const char* text;
  LinearRgb text_ink;
};

PlacardSpec specFor(HazmatClass c) {
  switch (c) {
    case HazmatClass::kExplosive: return {kOrange, kOrange, false, false, Symbol::kBomb, kBlack, "EXPLOSIVES", kBlack};
    case HazmatClass::kFlammableGas: return {kRed, kRed, false, false, Symbol::kFlame, kWhite, "FLAMMABLE GAS", kWhite};
    case HazmatClass::kNonFlammableGas:
      return {kGreen, kGreen, false, false, Symbol::kCylinder, kWhite, "NON-FLAMMABLE GAS", kWhite};
    case HazmatClass::kInhalationHazard:
      return {kWhite, kWhite, false, false, Symbol::kSkull, kBlack, "INHALATION HAZARD", kBlack};
    case HazmatClass::kFlammableLiquid: return {kRed, kRed, false, false, Symbol::kFlame, kWhite, "FLAMMABLE", kWhite};
    case HazmatClass::kCombustible: return {kRed, kRed, false, false, Symbol::kFlame, kWhite, "COMBUSTIBLE", kWhite};
    case HazmatClass::kFlammableSolid:
      return {kWhite, kWhite, true, false, Symbol::kFlame, kBlack, "FLAMMABLE SOLID", kBlack};
    case HazmatClass::kSpontaneouslyCombustible:
      return {kWhite, kRed, false, false, Symbol::kFlame, kBlack, "SPONTANEOUSLY", kBlack};
    case HazmatClass::kDangerousWhenWet:
      return {kBlue, kBlue, false, false, Symbol::kFlame, kWhite, "DANGEROUS WHEN WET", kWhite};
    case HazmatClass::kOxidizer:
      return {kYellow, kYellow, false, false, Symbol::kFlameOverCircle, kBlack, "OXIDIZER", kBlack};
    case HazmatClass::kOrganicPeroxide:
      return {kRed, kYellow, false, false, Symbol::kFlame, kBlack, "ORGANIC PEROXIDE", kBlack};
    case HazmatClass::kPoison: return {kWhite, kWhite, false, false, Symbol::kSkull, kBlack, "POISON", kBlack};
    case HazmatClass::kRadioactive:
      return {kYellow, kWhite, false, false, Symbol::kTrefoil, kBlack, "RADIOACTIVE", kBlack};
    case HazmatClass::kCorrosive:
      return {kWhite, kBlack, false, false, Symbol::kCorrosive, kBlack, "CORROSIVE", kWhite};
    case HazmatClass::kOxygen:
      return {kYellow, kYellow, false, false, Symbol::kFlameOverCircle, kBlack, "OXYGEN", kBlack};
    case HazmatClass::kMiscellaneous: return {kWhite, kWhite, false, true, Symbol::kFlame, kBlack, "", kBlack};
  }
  return {kWhite, kWhite, false, false, Symbol::kFlame, kBlack, "", kBlack};
}

double distanceToSegment(double px, double py, double ax, double ay, double bx, double by) {
  const double ex = bx - ax, ey = by - ay;
  const double t = std::clamp(((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey), 0.0, 1.0);
  return std::hypot(px - ax - t * ex, py - ay - t * ey);
}

bool inFlame(double u, double v) {
  if (std::hypot(u, v + 0.35) < 0.42) return true;
  if (v < -0.35 || v > 0.95) return false;
  const double k = (v + 0.35) / 1.3;
  const double centre = 0.14 * std::sin(3.2 * (v + 0.35)) * k;
  return std::fabs(u - centre) < 0.42 * std::pow(1.0 - k, 0.8);
}

/// Symbol shapes in coordinates (u right, v up) of about [-1, 1].
bool inSymbol(Symbol s, double u, double v) {
  switch (s) {
    case Symbol::kFlame: return inFlame(u, v);
    case Symbol::kFlameOverCircle: {
      const double r = std::hypot(u, v + 0.62);
      return inFlame(u / 0.8, (v - 0.25) / 0.8) || (r < 0.36 && r > 0.2);
    }
    case Symbol::kSkull: {
      const bool skull = std::hypot(u, v - 0.3) < 0.42 || (std::fabs(u) < 0.24 && v > -0.18 && v < 0.1);
      const bool hole = std::hypot(std::fabs(u) - 0.17, v - 0.3) < 0.11 ||
                        (v < 0.15 && v > 0.02 && std::fabs(u) < 0.06 * (v - 0.02) / 0.13 + 0.01);
      const bool bones = distanceToSegment(u, v, -0.72, -0.3, 0.72, -0.85) < 0.08 ||
                         distanceToSegment(u, v, 0.72, -0.3, -0.72, -0.85) < 0.08 ||
                         std::hypot(std::fabs(u) - 0.76, v + 0.26) < 0.09 ||
                         std::hypot(std::fabs(u) - 0.76, v + 0.89) < 0.09;
      return (skull && !hole) || (bones && v < -0.2);
    }
    case Symbol::kTrefoil: {
      const double r = std::hypot(u, v);
      if (r < 0.14) return true;
      if (r < 0.22 || r > 0.78) return false;
      double a = std::atan2(v, u) * 180.0 / std::numbers::pi;
      for (const double blade : {90.0, 210.0, 330.0}) {
        double d = std::fmod(std::fabs(a - blade), 360.0);
        if (d > 180) d = 360 - d;
        if (d < 30) return true;
      }
      (void)a;
      return false;
    }
    case Symbol::kCylinder: {
      const double c = std::cos(-0.5), sn = std::sin(-0.5);
      const double x = c * u - sn * v, y = sn * u + c * v;
      return (std::fabs(x) < 0.22 && y > -0.8 && y < 0.35) || std::hypot(x, y - 0.35) < 0.22 ||
             (std::fabs(x) < 0.07 && y > 0.5 && y < 0.72) || (std::fabs(x) < 0.16 && y > 0.66 && y < 0.74);
    }
    case Symbol::kBomb: {
      if (std::hypot(u, v + 0.05) < 0.24) return true;
      for (int k = 0; k < 12; ++k) {
        const double a = k * std::numbers::pi / 6.0;
        const double len = (k % 2 == 0) ? 0.85 : 0.62;
        if (distanceToSegment(u, v + 0.05, 0.34 * std::cos(a), 0.34 * std::sin(a), len * std::cos(a),
                              len * std::sin(a)) < 0.045)
          return true;
      }
      return false;
    }
    case Symbol::kCorrosive: {
      const bool tube1 = distanceToSegment(u, v, -0.55, 0.75, -0.2, 0.35) < 0.1;
      const bool tube2 = distanceToSegment(u, v, 0.55, 0.75, 0.2, 0.35) < 0.1;
      const bool drops = std::hypot(u + 0.3, v - 0.05) < 0.07 || std::hypot(u - 0.32, v - 0.0) < 0.07;
      const bool bar = u > -0.85 && u < -0.08 && v > -0.62 && v < -0.42;
      const bool hand = (u > 0.1 && u < 0.82 && v > -0.7 && v < -0.42) ||
                        (u > 0.1 && u < 0.7 && v > -0.42 && v < -0.3 && std::fmod(u + 1.0, 0.15) < 0.09);
      return tube1 || tube2 || drops || bar || hand;
    }
  }
  return false;
}

}  // namespace

std::string_view hazmatClassNumber(HazmatClass c) noexcept {
  switch (c) {
    case HazmatClass::kExplosive: return "1.1";
    case HazmatClass::kFlammableGas:
    case HazmatClass::kNonFlammableGas:
    case HazmatClass::kInhalationHazard:
    case HazmatClass::kOxygen: return "2";
    case HazmatClass::kFlammableLiquid:
    case HazmatClass::kCombustible: return "3";
    case HazmatClass::kFlammableSolid:
    case HazmatClass::kSpontaneouslyCombustible:
    case HazmatClass::kDangerousWhenWet: return "4";
    case HazmatClass::kOxidizer: return "5.1";
    case HazmatClass::kOrganicPeroxide: return "5.2";
    case HazmatClass::kPoison: return "6";
    case HazmatClass::kRadioactive: return "7";
    case HazmatClass::kCorrosive: return "8";
    case HazmatClass::kMiscellaneous: return "9";
  }
  return "";
}

SceneImage drawHazmatPlacard(HazmatClass hazmat, int size) {
  const PlacardSpec spec = specFor(hazmat);
  Canvas canvas(size, size, kWhite);
  auto diamond = [](double x, double y) { return std::fabs(x - 0.5) + std::fabs(y - 0.5); };
  canvas.fill([&](double x, double y) { return diamond(x, y) <= 0.5 && y < 0.5; }, spec.top);
  canvas.fill([&](double x, double y) { return diamond(x, y) <= 0.5 && y >= 0.5; }, spec.bottom);
  if (spec.red_white_stripes) {
    canvas.fill([&](double x, double y) { return diamond(x, y) <= 0.5 && static_cast<int>(x * 14) % 2 == 1; }, kRed);
  }
  if (spec.black_top_stripes) {
    canvas.fill(
        [&](double x, double y) { return diamond(x, y) <= 0.5 && y < 0.5 && static_cast<int>(x * 14) % 2 == 1; },
        kBlack);
  }
  // The line just inside the edge.
  const LinearRgb border = spec.top.r + spec.top.g + spec.top.b > 1.5F ? kBlack : kWhite;
  canvas.fill([&](double x, double y) { return diamond(x, y) > 0.445 && diamond(x, y) < 0.47; }, border);
  if (!spec.black_top_stripes) {
    canvas.fill([&](double x, double y) { return inSymbol(spec.symbol, (x - 0.5) / 0.17, (0.26 - y) / 0.17); },
                spec.ink);
  }
  if (*spec.text != '\0') {
    const double len = static_cast<double>(std::string_view(spec.text).size());
    const double h = std::min(0.055, 0.62 / (len * 6.0 / 7.0));
    canvas.text(spec.text, 0.5, 0.55, h, spec.text_ink);
  }
  const LinearRgb number_ink =
      spec.bottom.r + spec.bottom.g + spec.bottom.b > 1.5F || spec.bottom.r > 0.8F ? kBlack : kWhite;
  canvas.text(hazmatClassNumber(hazmat), 0.5, 0.84, 0.09, hazmat == HazmatClass::kCorrosive ? kWhite : number_ink);
  return canvas.image();
}

SceneImage drawPersonPoster(std::uint64_t seed, int width, int height) {
  auto pick = [&](int k) { return static_cast<float>(((seed * 2654435761ULL + k * 40503ULL) >> 7U) % 1000) / 1000.0F; };
  const LinearRgb background{0.35F + 0.5F * pick(1), 0.35F + 0.5F * pick(2), 0.35F + 0.5F * pick(3)};
  const LinearRgb shirt{0.6F * pick(4), 0.6F * pick(5), 0.6F * pick(6)};
  const LinearRgb trousers{0.25F * pick(7), 0.25F * pick(8), 0.3F * pick(9)};
  const LinearRgb skin{0.62F, 0.42F, 0.30F};
  Canvas canvas(width, height, background);
  const double aspect = static_cast<double>(height) / width;
  // A standing person filling most of the frame; x in [0,1], y in [0,1] down.
  auto ex = [&](double x, double y, double cx, double cy, double rx, double ry) {
    return std::pow((x - cx) / rx, 2) + std::pow((y - cy) * aspect / (ry * aspect), 2) < 1.0;
  };
  canvas.fill([&](double x, double y) { return ex(x, y, 0.5, 0.14, 0.09, 0.065); }, skin);
  canvas.fill([&](double x, double y) { return ex(x, y, 0.5, 0.11, 0.095, 0.045) && y < 0.12; }, {0.05F, 0.03F, 0.02F});
  canvas.fill([&](double x, double y) { return ex(x, y, 0.5, 0.36, 0.2, 0.17); }, shirt);
  canvas.fill(
      [&](double x, double y) {
        return distanceToSegment(x, y * aspect, 0.33, 0.25 * aspect, 0.27, 0.52 * aspect) < 0.05 ||
               distanceToSegment(x, y * aspect, 0.67, 0.25 * aspect, 0.73, 0.52 * aspect) < 0.05;
      },
      shirt);
  canvas.fill(
      [&](double x, double y) { return ex(x, y, 0.27, 0.55, 0.035, 0.03) || ex(x, y, 0.73, 0.55, 0.035, 0.03); }, skin);
  canvas.fill(
      [&](double x, double y) {
        return distanceToSegment(x, y * aspect, 0.43, 0.5 * aspect, 0.41, 0.93 * aspect) < 0.065 ||
               distanceToSegment(x, y * aspect, 0.57, 0.5 * aspect, 0.59, 0.93 * aspect) < 0.065;
      },
      trousers);
  canvas.fill([&](double x, double y) { return x < 0.03 || x > 0.97 || y < 0.02 || y > 0.98; }, {0.05F, 0.05F, 0.05F});
  return canvas.image();
}

Expected<SceneImage> loadSignImage(const std::string& path) {
  // Only plain files of sane size: a device node or a huge file would stall the start.
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) {
    return fail(Error::config("image '" + path + "' is missing or not a regular file"));
  }
  constexpr std::uintmax_t kMaxBytes = 32U << 20U;
  if (std::filesystem::file_size(path, ec) > kMaxBytes || ec) {
    return fail(Error::config("image '" + path + "' is larger than 32 MiB"));
  }
  const cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  if (bgr.empty()) return fail(Error::config("cannot read image '" + path + "' (not an image OpenCV can decode)"));
  if (bgr.cols > 4096 || bgr.rows > 4096)
    return fail(Error::config("image '" + path + "' is over 4096 px wide or high"));
  SceneImage img;
  img.width = bgr.cols;
  img.height = bgr.rows;
  img.pixels.resize(static_cast<std::size_t>(bgr.cols) * static_cast<std::size_t>(bgr.rows));
  for (int y = 0; y < bgr.rows; ++y) {
    for (int x = 0; x < bgr.cols; ++x) {
      const cv::Vec3b p = bgr.at<cv::Vec3b>(y, x);
      auto linear = [](unsigned char v) { return static_cast<float>(std::pow(v / 255.0, 2.2)); };
      img.pixels[static_cast<std::size_t>(y * bgr.cols + x)] = {linear(p[2]), linear(p[1]), linear(p[0])};
    }
  }
  return img;
}

}  // namespace usard::hal::sim
