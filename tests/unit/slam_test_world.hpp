#pragma once

// A small 2-D world of wall segments and an exact ray caster, for the SLAM
// tests: scans of known geometry from known poses.

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <numbers>
#include <vector>

#include "usard/core/pose.hpp"
#include "usard/core/slam/log_odds_grid.hpp"

namespace usard::slam::testing {

struct Segment {
  Eigen::Vector2d a;
  Eigen::Vector2d b;
};

/// A 12 m x 8 m room with a pillar, a cabinet and an alcove: enough structure
/// to fix all three degrees of freedom.
/// The four walls of the box from (x0, y0) to (x1, y1), added to `w`.
inline void addBox(std::vector<Segment>& w, double x0, double y0, double x1, double y1) {
  w.push_back({{x0, y0}, {x1, y0}});
  w.push_back({{x1, y0}, {x1, y1}});
  w.push_back({{x1, y1}, {x0, y1}});
  w.push_back({{x0, y1}, {x0, y0}});
}

inline std::vector<Segment> roomWorld() {
  std::vector<Segment> w;
  const auto box = [&](double x0, double y0, double x1, double y1) { addBox(w, x0, y0, x1, y1); };
  w.push_back({{-6, -4}, {6, -4}});
  w.push_back({{6, -4}, {6, 1}});
  w.push_back({{6, 1}, {7.5, 1}});  // alcove
  w.push_back({{7.5, 1}, {7.5, 2.5}});
  w.push_back({{7.5, 2.5}, {6, 2.5}});
  w.push_back({{6, 2.5}, {6, 4}});
  w.push_back({{6, 4}, {-6, 4}});
  w.push_back({{-6, 4}, {-6, -4}});
  box(1.0, 1.0, 1.6, 1.6);      // pillar
  box(-4.0, -3.5, -2.5, -3.0);  // cabinet
  box(-2.0, 2.0, -1.2, 3.2);    // shelf
  return w;
}

/// A corridor 40 m long and 2 m wide with no features along it.
inline std::vector<Segment> corridorWorld() {
  return {{{-20, -1}, {20, -1}}, {{-20, 1}, {20, 1}}};
}

inline double castRay(const std::vector<Segment>& world, const Eigen::Vector2d& origin, double angle,
                      double max_range) {
  const Eigen::Vector2d d{std::cos(angle), std::sin(angle)};
  double best = std::numeric_limits<double>::infinity();
  for (const auto& s : world) {
    const Eigen::Vector2d e = s.b - s.a;
    const double den = d.x() * e.y() - d.y() * e.x();
    if (std::fabs(den) < 1e-12) continue;
    const Eigen::Vector2d w = s.a - origin;
    const double t = (w.x() * e.y() - w.y() * e.x()) / den;
    const double u = (w.x() * d.y() - w.y() * d.x()) / den;
    if (t > 1e-9 && u >= 0.0 && u <= 1.0) best = std::min(best, t);
  }
  return best <= max_range ? best : std::numeric_limits<double>::infinity();
}

/// Endpoints in the robot frame of a 360-beam, 270-degree scan from `pose`.
inline std::vector<Eigen::Vector2d> scanFrom(const std::vector<Segment>& world, const Pose2D& pose, int beams = 360,
                                             double fov = 1.5 * std::numbers::pi, double max_range = 20.0) {
  std::vector<Eigen::Vector2d> points;
  for (int i = 0; i < beams; ++i) {
    const double a = -fov / 2 + fov * i / (beams - 1);
    const double r = castRay(world, {pose.x, pose.y}, pose.yaw + a, max_range);
    if (std::isfinite(r)) points.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  return points;
}

/// A grid built from exact scans of `world` taken at `poses`.
inline LogOddsGrid mapOf(const std::vector<Segment>& world, const std::vector<Pose2D>& poses, double res = 0.05) {
  LogOddsGridOptions o;
  o.resolution_m = res;
  LogOddsGrid g(o);
  for (const Pose2D& p : poses) {
    const auto pts = scanFrom(world, p);
    std::vector<Eigen::Vector2d> w;
    for (const auto& q : pts) {
      w.emplace_back(std::cos(p.yaw) * q.x() - std::sin(p.yaw) * q.y() + p.x,
                     std::sin(p.yaw) * q.x() + std::cos(p.yaw) * q.y() + p.y);
    }
    g.applyScan({p.x, p.y}, w);
  }
  return g;
}

}  // namespace usard::slam::testing
