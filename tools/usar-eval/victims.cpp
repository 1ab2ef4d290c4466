// usar-eval victims: AP, maximum recall and the operating point of a
// mission's objects, with each true object's fate and what each false
// positive was near (a poster, the mannequin, a heat source, a hazmat sign).

#include "victims.hpp"

#include "exit_codes.hpp"

#include <fmt/format.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <limits>
#include <sstream>

#include "plot.hpp"
#include "usard/core/worldmodel/evaluation.hpp"

namespace usard::tools {
namespace {

std::optional<nlohmann::json> readJson(const std::string& path, std::string* error) {
  std::ifstream in(path);
  if (!in) {
    *error = path + ": cannot be read";
    return std::nullopt;
  }
  nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) {
    *error = path + ": not a JSON object";
    return std::nullopt;
  }
  return j;
}

std::optional<Eigen::Vector3d> vec3(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != 3) return std::nullopt;
  for (const auto& v : j) {
    if (!v.is_number()) return std::nullopt;
  }
  return Eigen::Vector3d(j[0].get<double>(), j[1].get<double>(), j[2].get<double>());
}

/// Things in the world that are not what is scored but look like it.
struct Distractor {
  std::string kind, id;
  Eigen::Vector3d position;
};

}  // namespace

std::optional<VictimScore> scoreVictims(const VictimEvalArgs& args, std::string* error) {
  const auto estimate = readJson(args.estimate, error);
  if (!estimate) return std::nullopt;
  const auto truth = readJson(args.truth, error);
  if (!truth) return std::nullopt;
  const bool hazmats = estimate->contains("hazmats");
  const char* list_key = hazmats ? "hazmats" : "victims";
  if (!estimate->contains(list_key) || !(*estimate)[list_key].is_array()) {
    *error = args.estimate + ": no \"victims\" or \"hazmats\" list (a victims.json or hazmats.json of usard)";
    return std::nullopt;
  }
  if (truth->value("format", "") != "usard-truth") {
    *error = args.truth + ": not a usard truth file (\"format\": \"usard-truth\")";
    return std::nullopt;
  }
  const char* truth_key = hazmats ? "hazmat_signs" : "victims";
  std::vector<worldmodel::TruthObject> objects;
  std::vector<std::string> postures;
  for (const auto& t : truth->value(truth_key, nlohmann::json::array())) {
    const auto p = vec3(t.value("position_map", nlohmann::json()));
    if (!p) {
      *error = fmt::format("{}: {} entry without a position_map", args.truth, truth_key);
      return std::nullopt;
    }
    objects.push_back({t.value("id", std::string("?")), *p});
    postures.push_back(t.value("posture", t.value("class", std::string())));
  }
  std::vector<Distractor> distractors;
  for (const char* kind : {"posters", "mannequins", "heat_sources", hazmats ? "victims" : "hazmat_signs"}) {
    for (const auto& t : truth->value(kind, nlohmann::json::array())) {
      if (const auto p = vec3(t.value("position_map", nlohmann::json()))) {
        distractors.push_back({kind, t.value("id", std::string("?")), *p});
      }
    }
  }
  std::vector<worldmodel::ScoredEstimate> estimates;
  std::vector<std::string> states;
  std::size_t discarded = 0;
  for (const auto& o : (*estimate)[list_key]) {
    const std::string state = o.value("state", std::string());
    // The operator's verdict is final: a discarded object is not reported.
    if (state == "discarded") {
      ++discarded;
      continue;
    }
    const double x = o.value("x_m", std::numeric_limits<double>::quiet_NaN());
    const double y = o.value("y_m", std::numeric_limits<double>::quiet_NaN());
    const double z = o.value("z_m", 0.0);
    const double confidence = o.value("confidence", std::numeric_limits<double>::quiet_NaN());
    if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(confidence)) {
      *error = fmt::format("{}: object {} lacks x_m, y_m or confidence", args.estimate, o.value("id", 0));
      return std::nullopt;
    }
    estimates.push_back({o.value("id", 0U), {x, y, z}, confidence});
    states.push_back(state);
  }
  worldmodel::ObjectEvaluationOptions options;
  options.radius_m = args.radius_m;
  const worldmodel::ObjectEvaluation e = worldmodel::evaluateObjects(estimates, objects, options);
  const worldmodel::OperatingPoint op = worldmodel::operatingPoint(e, estimates, args.threshold);

  VictimScore score;
  score.average_precision = e.average_precision;
  score.max_recall = e.max_recall;
  score.positives = e.positives;
  score.estimates = e.estimates;
  score.precision_at_threshold = op.precision;
  score.recall_at_threshold = op.recall;
  score.false_positives_at_threshold = op.shown - op.true_positives;
  double error_sum = 0.0;
  std::size_t found = 0;
  nlohmann::json per_object = nlohmann::json::array();
  for (std::size_t t = 0; t < objects.size(); ++t) {
    nlohmann::json j = {{"id", objects[t].id}, {"posture", postures[t]}};
    if (e.found_by[t] >= 0) {
      const auto& est = estimates[static_cast<std::size_t>(e.found_by[t])];
      error_sum += e.error_m[t];
      ++found;
      j["found_by"] = est.id;
      j["confidence"] = est.confidence;
      j["error_m"] = e.error_m[t];
    } else {
      // The nearest estimate, to tell a near miss from nothing at all.
      double nearest = std::numeric_limits<double>::infinity();
      for (const auto& est : estimates) {
        nearest = std::min(nearest, (est.position.head<2>() - objects[t].position.head<2>()).norm());
      }
      j["found_by"] = nullptr;
      j["nearest_estimate_m"] = std::isfinite(nearest) ? nlohmann::json(nearest) : nlohmann::json(nullptr);
    }
    per_object.push_back(j);
  }
  score.mean_error_m = found > 0 ? error_sum / static_cast<double>(found) : std::numeric_limits<double>::quiet_NaN();
  // False positives by what they were near.
  nlohmann::json false_positives = nlohmann::json::array();
  nlohmann::json near_counts = nlohmann::json::object();
  for (std::size_t rank = 0; rank < e.rank_order.size(); ++rank) {
    if (e.found[rank] >= 0) continue;
    const auto& est = estimates[e.rank_order[rank]];
    std::string near = "nothing";
    double best = args.radius_m;
    for (const auto& d : distractors) {
      const double dist = (est.position.head<2>() - d.position.head<2>()).norm();
      if (dist <= best) {
        best = dist;
        near = d.kind;
      }
    }
    // A second estimate of a found object is a duplicate, not clutter.
    for (std::size_t t = 0; t < objects.size() && near == "nothing"; ++t) {
      if ((est.position.head<2>() - objects[t].position.head<2>()).norm() <= args.radius_m) near = "duplicate";
    }
    near_counts[near] = near_counts.value(near, 0) + 1;
    false_positives.push_back({{"id", est.id},
                               {"confidence", est.confidence},
                               {"rank", rank + 1},
                               {"near", near},
                               {"above_threshold", est.confidence >= args.threshold}});
  }
  std::vector<double> ranked_confidence;
  for (std::size_t i : e.rank_order) ranked_confidence.push_back(estimates[i].confidence);
  score.report = {
      {"estimate", args.estimate},
      {"truth", args.truth},
      {"class", list_key},
      {"radius_m", args.radius_m},
      {"average_precision", e.average_precision},
      {"max_recall", e.max_recall},
      {"positives", e.positives},
      {"estimates", e.estimates},
      {"discarded_by_operator", discarded},
      {"threshold", args.threshold},
      {"at_threshold",
       {{"shown", op.shown},
        {"true_positives", op.true_positives},
        {"precision", op.precision},
        {"recall", op.recall}}},
      {"mean_error_m", found > 0 ? nlohmann::json(score.mean_error_m) : nlohmann::json(nullptr)},
      {"objects", per_object},
      {"false_positives_near", near_counts},
      {"false_positives", false_positives},
      {"curve", {{"recall", e.recall}, {"precision", e.precision}, {"confidence", ranked_confidence}}},
  };
  if (!args.plot.empty()) {
    Curve c{fmt::format("{} ({} estimates)", list_key, e.estimates), {}, e.average_precision, e.max_recall};
    c.points.emplace_back(0.0, e.precision.empty() ? 0.0 : e.precision.front());
    for (std::size_t i = 0; i < e.recall.size(); ++i) c.points.emplace_back(e.recall[i], e.precision[i]);
    const std::string scenario = truth->value("scenario", std::string("?"));
    if (!drawPrecisionRecall({c}, args.plot,
                             fmt::format("{} seed {}: {} within {:.1f} m", scenario, truth->value("scenario_seed", 0),
                                         list_key, args.radius_m))) {
      *error = args.plot + ": cannot be written";
      return std::nullopt;
    }
  }
  return score;
}

int runVictimEval(const VictimEvalArgs& args) {
  std::string error;
  const auto score = scoreVictims(args, &error);
  if (!score) {
    std::cerr << "usar-eval victims: " << error << '\n';
    if (error.find("cannot be read") != std::string::npos) return kExitNoInput;
    if (error.find("cannot be written") != std::string::npos) return kExitIo;
    return kExitDataError;
  }
  const nlohmann::json& r = score->report;
  if (args.json) {
    std::cout << r.dump(2) << '\n';
    return 0;
  }
  std::cout << fmt::format(
      "{}: {} estimates ({} discarded by the operator left out) of {} true {}; found = within "
      "{:.1f} m in the floor plane, ranked by confidence\n",
      args.estimate, r["estimates"].get<std::size_t>(), r["discarded_by_operator"].get<std::size_t>(),
      r["positives"].get<std::size_t>(), r["class"].get<std::string>(), args.radius_m);
  std::cout << fmt::format(
      "AP {:.3f}   max recall {:.3f}   at confidence >= {:.2f}: precision {:.3f}, recall {:.3f} "
      "({} shown, {} false)   mean error of the found {}\n",
      score->average_precision, score->max_recall, args.threshold, score->precision_at_threshold,
      score->recall_at_threshold, r["at_threshold"]["shown"].get<std::size_t>(), score->false_positives_at_threshold,
      std::isfinite(score->mean_error_m) ? fmt::format("{:.2f} m", score->mean_error_m) : "-");
  for (const auto& o : r["objects"]) {
    if (o["found_by"].is_null()) {
      std::cout << fmt::format(
          "  {:<12} {:<10} MISSED{}\n", o["id"].get<std::string>(), o["posture"].get<std::string>(),
          o["nearest_estimate_m"].is_null()
              ? std::string(" (no estimate at all)")
              : fmt::format(" (nearest estimate {:.2f} m away)", o["nearest_estimate_m"].get<double>()));
    } else {
      std::cout << fmt::format("  {:<12} {:<10} found by {} (confidence {:.2f}), {:.2f} m off\n",
                               o["id"].get<std::string>(), o["posture"].get<std::string>(),
                               o["found_by"].get<std::uint32_t>(), o["confidence"].get<double>(),
                               o["error_m"].get<double>());
    }
  }
  std::cout << "false positives near:";
  for (const auto& [kind, n] : r["false_positives_near"].items()) std::cout << ' ' << kind << ' ' << n.get<int>();
  std::cout << '\n';
  if (!args.plot.empty()) std::cout << "wrote " << args.plot << '\n';
  return 0;
}

}  // namespace usard::tools
