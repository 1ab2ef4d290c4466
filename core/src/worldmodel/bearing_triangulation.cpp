#include "usard/core/worldmodel/bearing_triangulation.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>

namespace usard::worldmodel {

BearingTriangulator::BearingTriangulator(const TriangulationOptions& options) : options_(options) {
  rays_.reserve(options_.max_rays);
  support_.reserve(options_.max_rays);
  best_support_.reserve(options_.max_rays);
  pair_.reserve(1);
  used_.reserve(options_.max_rays + 1);
  view_origins_.reserve(options_.max_rays + 1);
}

std::optional<double> BearingTriangulator::missSquared(const BearingRay& ray,
                                                       const Eigen::Vector3d& point) const noexcept {
  const Eigen::Vector3d u = point - ray.origin;
  const double along = u.dot(ray.direction);
  if (!(along >= options_.min_range_m && along <= options_.max_range_m)) return std::nullopt;
  const Eigen::Vector3d miss = u - along * ray.direction;
  const double variance = ray.angular_variance * along * along + ray.position_variance;
  return miss.squaredNorm() / variance;
}

bool BearingTriangulator::solve(std::span<const int> indices, const BearingRay& extra, Eigen::Vector3d& point,
                                Eigen::Matrix3d& information) const noexcept {
  // Each ray's weight depends on the range, which depends on the point:
  // start at a typical range, then twice more from the point found.
  bool have_point = false;
  for (int round = 0; round < 3; ++round) {
    Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
    Eigen::Vector3d b = Eigen::Vector3d::Zero();
    const auto add = [&](const BearingRay& r) {
      const double along = have_point ? std::max((point - r.origin).dot(r.direction), options_.min_range_m) : 2.0;
      const double w = 1.0 / (r.angular_variance * along * along + r.position_variance);
      const Eigen::Matrix3d perpendicular = Eigen::Matrix3d::Identity() - r.direction * r.direction.transpose();
      a += w * perpendicular;
      b += w * perpendicular * r.origin;
    };
    for (const int i : indices) add(rays_[static_cast<std::size_t>(i)]);
    add(extra);
    const Eigen::LDLT<Eigen::Matrix3d> ldlt(a);
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || ldlt.vectorD().minCoeff() <= 1e-12 * a.trace()) {
      return false;
    }
    point = ldlt.solve(b);
    information = a;
    have_point = point.allFinite();
    if (!have_point) return false;
  }
  return true;
}

int BearingTriangulator::countViews(std::span<const int> indices, const BearingRay& extra) const noexcept {
  // Greedily: a ray is a new view when it was taken min_baseline_m from
  // every view counted so far.
  view_origins_.clear();
  const auto note = [&](const Eigen::Vector3d& o) {
    for (const auto& v : view_origins_) {
      if (std::hypot(o.x() - v.x(), o.y() - v.y()) < options_.min_baseline_m) return;
    }
    view_origins_.push_back(o);
  };
  note(extra.origin);
  for (const int i : indices) note(rays_[static_cast<std::size_t>(i)].origin);
  return static_cast<int>(view_origins_.size());
}

std::optional<Triangulation> BearingTriangulator::addOrTriangulate(const BearingRay& ray) {
  if (!options_.enabled) return std::nullopt;
  // Forget what is too old to belong with this ray.
  std::erase_if(rays_, [&](const BearingRay& r) { return ray.time_s - r.time_s > options_.window_s; });
  const double min_cos = std::cos(options_.min_parallax_rad);
  Eigen::Vector3d best_point = Eigen::Vector3d::Zero();
  double best_miss = 0.0;
  best_support_.clear();
  {
    for (std::size_t s = 0; s < rays_.size(); ++s) {
      const BearingRay& other = rays_[s];
      if (other.object_class != ray.object_class) continue;
      if (other.direction.dot(ray.direction) > min_cos) continue;  // too little parallax
      if (std::hypot(other.origin.x() - ray.origin.x(), other.origin.y() - ray.origin.y()) < options_.min_baseline_m) {
        continue;
      }
      pair_.assign(1, static_cast<int>(s));
      Eigen::Vector3d point;
      Eigen::Matrix3d information;
      if (!solve(pair_, ray, point, information)) continue;
      const auto miss_new = missSquared(ray, point);
      const auto miss_other = missSquared(other, point);
      if (!miss_new || !miss_other || *miss_new > options_.gate || *miss_other > options_.gate) continue;
      // Every kept ray of the class that passes within its gate of the point.
      support_.clear();
      double total = 0.0;
      for (std::size_t q = 0; q < rays_.size(); ++q) {
        if (rays_[q].object_class != ray.object_class) continue;
        const auto m = missSquared(rays_[q], point);
        if (m && *m <= options_.gate) {
          support_.push_back(static_cast<int>(q));
          total += *m;
        }
      }
      if (support_.size() > best_support_.size() || (support_.size() == best_support_.size() && total < best_miss)) {
        best_support_.assign(support_.begin(), support_.end());
        best_point = point;
        best_miss = total;
      }
    }
  }
  if (static_cast<int>(best_support_.size()) + 1 >= options_.min_views) {
    // All of them together; then once more without any the joint point puts
    // outside its gate.
    Eigen::Vector3d point = best_point;
    Eigen::Matrix3d information;
    bool ok = solve(best_support_, ray, point, information);
    if (ok) {
      std::erase_if(best_support_, [&](int q) {
        const auto m = missSquared(rays_[static_cast<std::size_t>(q)], point);
        return !m || *m > options_.gate;
      });
      ok = solve(best_support_, ray, point, information);
    }
    const auto miss_new = ok ? missSquared(ray, point) : std::nullopt;
    const int views = countViews(best_support_, ray);
    if (ok && miss_new && *miss_new <= options_.gate && views >= options_.min_views) {
      const Eigen::Matrix3d covariance = information.inverse();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> horizontal(covariance.topLeftCorner<2, 2>());
      if (covariance.allFinite() &&
          horizontal.eigenvalues().maxCoeff() <= options_.max_sigma_m * options_.max_sigma_m) {
        used_.clear();
        for (const int q : best_support_) used_.push_back(rays_[static_cast<std::size_t>(q)]);
        used_.push_back(ray);
        // Remove the used rays (indices ascending: from the back).
        std::sort(best_support_.begin(), best_support_.end());
        for (auto it = best_support_.rbegin(); it != best_support_.rend(); ++it) {
          rays_.erase(rays_.begin() + *it);
        }
        Triangulation t;
        t.position = point;
        t.covariance = 0.5 * (covariance + covariance.transpose());
        t.views = views;
        t.rays = used_;
        return t;
      }
    }
  }
  if (rays_.size() >= options_.max_rays) {
    rays_.erase(rays_.begin());  // the oldest
    ++displaced_;
  }
  if (options_.max_rays > 0) rays_.push_back(ray);
  return std::nullopt;
}

}  // namespace usard::worldmodel
