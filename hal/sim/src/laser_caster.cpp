#include "usard/hal/sim/laser_caster.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace usard::hal::sim {

LaserCaster::LaserCaster(const Scene& scene, double height_m, int bins)
    : scene_(scene), height_m_(height_m), bins_(bins), bin_width_(2.0 * std::numbers::pi / bins) {
  const auto& segs = scene.laserSegments();
  for (std::uint32_t i = 0; i < segs.size(); ++i) {
    const auto& s = segs[i];
    if (height_m >= s.z_min && height_m <= s.z_max && !scene.materials()[s.material].laser_transparent) {
      segments_.push_back(i);
    }
  }
  const auto& ells = scene.ellipsoids();
  for (std::uint32_t i = 0; i < ells.size(); ++i) {
    if (std::fabs(height_m - ells[i].centre.z()) <= ells[i].bound_radius) ellipsoids_.push_back(i);
  }
  intervals_.reserve(segments_.size() + ellipsoids_.size());
  offsets_.resize(static_cast<std::size_t>(bins_) + 1);
  entries_.reserve(8 * (segments_.size() + ellipsoids_.size()) + 4 * static_cast<std::size_t>(bins_));
}

void LaserCaster::addInterval(double start, double width, std::uint32_t candidate) noexcept {
  const double a = (start + std::numbers::pi) / bin_width_;
  const auto first = static_cast<std::int32_t>(std::floor(a));
  const auto last = static_cast<std::int32_t>(std::floor(a + width / bin_width_));
  intervals_.push_back({first, std::min(last - first + 1, bins_), candidate});
}

void LaserCaster::prepare(const Eigen::Vector2d& origin, double max_range) noexcept {
  origin_ = origin;
  max_range_ = max_range;
  intervals_.clear();
  const auto& segs = scene_.laserSegments();
  for (std::uint32_t k = 0; k < segments_.size(); ++k) {
    const auto& s = segs[segments_[k]];
    const Eigen::Vector2d e = s.b - s.a;
    const double u = std::clamp((origin - s.a).dot(e) / std::max(e.squaredNorm(), 1e-12), 0.0, 1.0);
    if ((s.a + u * e - origin).norm() > max_range) continue;
    const Eigen::Vector2d da = s.a - origin, db = s.b - origin;
    const double aa = std::atan2(da.y(), da.x());
    double span = std::atan2(db.y(), db.x()) - aa;
    span = std::remainder(span, 2.0 * std::numbers::pi);
    // The origin on the segment's line: it may be seen in either direction.
    if (std::fabs(da.x() * db.y() - da.y() * db.x()) < 1e-12) {
      addInterval(-std::numbers::pi, 2.0 * std::numbers::pi, k);
    } else if (span >= 0) {
      addInterval(aa, span, k);
    } else {
      addInterval(aa + span, -span, k);
    }
  }
  const auto& ells = scene_.ellipsoids();
  for (std::uint32_t k = 0; k < ellipsoids_.size(); ++k) {
    const auto& e = ells[ellipsoids_[k]];
    const Eigen::Vector2d c = e.centre.head<2>().cast<double>() - origin;
    const double d = c.norm(), r = e.bound_radius;
    if (d - r > max_range) continue;
    const auto candidate = static_cast<std::uint32_t>(segments_.size() + k);
    if (d <= r) {
      addInterval(-std::numbers::pi, 2.0 * std::numbers::pi, candidate);
    } else {
      const double half = std::asin(r / d);
      addInterval(std::atan2(c.y(), c.x()) - half, 2 * half, candidate);
    }
  }
  // Counting sort of the candidates into their bins.
  std::fill(offsets_.begin(), offsets_.end(), 0U);
  auto wrap = [this](std::int32_t b) { return static_cast<std::size_t>(((b % bins_) + bins_) % bins_); };
  for (const auto& iv : intervals_) {
    for (std::int32_t b = 0; b < iv.bin_count; ++b) ++offsets_[wrap(iv.first_bin + b) + 1];
  }
  for (std::size_t b = 0; b < static_cast<std::size_t>(bins_); ++b) offsets_[b + 1] += offsets_[b];
  entries_.resize(offsets_.back());
  // offsets_ is reused as the fill cursor, then shifted back.
  for (const auto& iv : intervals_) {
    for (std::int32_t b = 0; b < iv.bin_count; ++b) entries_[offsets_[wrap(iv.first_bin + b)]++] = iv.candidate;
  }
  for (std::size_t b = static_cast<std::size_t>(bins_); b > 0; --b) offsets_[b] = offsets_[b - 1];
  offsets_[0] = 0;
}

LaserHit LaserCaster::cast(double angle_rad) const noexcept {
  const double a = std::remainder(angle_rad, 2.0 * std::numbers::pi);
  auto bin = static_cast<std::int32_t>(std::floor((a + std::numbers::pi) / bin_width_));
  bin = std::clamp(bin, 0, bins_ - 1);
  const Eigen::Vector2d dir(std::cos(a), std::sin(a));
  const auto& segs = scene_.laserSegments();
  const auto& ells = scene_.ellipsoids();
  LaserHit best;
  for (std::uint32_t i = offsets_[static_cast<std::size_t>(bin)]; i < offsets_[static_cast<std::size_t>(bin) + 1];
       ++i) {
    const std::uint32_t c = entries_[i];
    if (c < segments_.size()) {
      const auto& s = segs[segments_[c]];
      const Eigen::Vector2d e = s.b - s.a;
      const double denom = dir.x() * e.y() - dir.y() * e.x();
      if (std::fabs(denom) < 1e-12) continue;
      const Eigen::Vector2d d = s.a - origin_;
      const double t = (d.x() * e.y() - d.y() * e.x()) / denom;
      const double u = (d.x() * dir.y() - d.y() * dir.x()) / denom;
      if (t > 0.0 && u >= 0.0 && u <= 1.0 && t < best.range) best = {t, s.material, 0};
    } else {
      const auto& e = ells[ellipsoids_[c - segments_.size()]];
      const double t = Scene::intersect(e, {origin_.x(), origin_.y(), height_m_}, {dir.x(), dir.y(), 0});
      if (t < best.range) best = {t, e.material, e.object};
    }
  }
  if (best.range > max_range_) best = {};
  return best;
}

}  // namespace usard::hal::sim
