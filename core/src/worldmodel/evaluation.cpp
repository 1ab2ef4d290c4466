#include "usard/core/worldmodel/evaluation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace usard::worldmodel {

ObjectEvaluation evaluateObjects(const std::vector<ScoredEstimate>& estimates, const std::vector<TruthObject>& truth,
                                 const ObjectEvaluationOptions& options) {
  ObjectEvaluation out;
  out.positives = truth.size();
  out.estimates = estimates.size();
  out.found_by.assign(truth.size(), -1);
  out.error_m.assign(truth.size(), std::numeric_limits<double>::quiet_NaN());
  out.rank_order.resize(estimates.size());
  std::iota(out.rank_order.begin(), out.rank_order.end(), std::size_t{0});
  std::stable_sort(out.rank_order.begin(), out.rank_order.end(),
                   [&](std::size_t a, std::size_t b) { return estimates[a].confidence > estimates[b].confidence; });
  const auto distance = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
    return options.horizontal ? (a.head<2>() - b.head<2>()).norm() : (a - b).norm();
  };
  std::size_t hits = 0;
  for (std::size_t rank = 0; rank < out.rank_order.size(); ++rank) {
    const std::size_t e = out.rank_order[rank];
    // The nearest true object not found yet, within the radius.
    int best = -1;
    double best_d = options.radius_m;
    for (std::size_t t = 0; t < truth.size(); ++t) {
      if (out.found_by[t] >= 0) continue;
      const double d = distance(estimates[e].position, truth[t].position);
      if (d <= best_d) {
        best_d = d;
        best = static_cast<int>(t);
      }
    }
    out.found.push_back(best);
    if (best >= 0) {
      out.found_by[static_cast<std::size_t>(best)] = static_cast<int>(e);
      out.error_m[static_cast<std::size_t>(best)] = best_d;
      ++hits;
    }
    out.recall.push_back(truth.empty() ? 0.0 : static_cast<double>(hits) / static_cast<double>(truth.size()));
    out.precision.push_back(static_cast<double>(hits) / static_cast<double>(rank + 1));
  }
  out.max_recall = out.recall.empty() ? 0.0 : out.recall.back();
  // PASCAL VOC all-point AP: the area under the precision envelope.
  std::vector<double> r{0.0};
  std::vector<double> p{0.0};
  r.insert(r.end(), out.recall.begin(), out.recall.end());
  p.insert(p.end(), out.precision.begin(), out.precision.end());
  r.push_back(out.max_recall);
  p.push_back(0.0);
  for (std::size_t i = p.size() - 1; i > 0; --i) p[i - 1] = std::max(p[i - 1], p[i]);
  for (std::size_t i = 1; i < r.size(); ++i) out.average_precision += (r[i] - r[i - 1]) * p[i];
  return out;
}

OperatingPoint operatingPoint(const ObjectEvaluation& evaluation, const std::vector<ScoredEstimate>& estimates,
                              double threshold) {
  OperatingPoint op;
  op.threshold = threshold;
  for (std::size_t rank = 0; rank < evaluation.rank_order.size(); ++rank) {
    if (estimates[evaluation.rank_order[rank]].confidence < threshold) break;
    ++op.shown;
    if (evaluation.found[rank] >= 0) ++op.true_positives;
  }
  op.precision = op.shown > 0 ? static_cast<double>(op.true_positives) / static_cast<double>(op.shown) : 0.0;
  op.recall = evaluation.positives > 0
                  ? static_cast<double>(op.true_positives) / static_cast<double>(evaluation.positives)
                  : 0.0;
  return op;
}

}  // namespace usard::worldmodel
