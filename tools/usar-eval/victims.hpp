#pragma once

#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace usard::tools {

/// usar-eval victims: a mission's objects (victims.json or hazmats.json)
/// against the simulator's truth.json, by the Hector paper's full-system
/// rule (core/worldmodel/evaluation.hpp).
struct VictimEvalArgs {
  std::string estimate;  ///< victims.json or hazmats.json
  std::string truth;     ///< truth.json
  std::string plot;      ///< precision-recall PNG (empty: none)
  double radius_m{1.0};
  /// The operator's display: objects at this confidence and above (the
  /// world model's world_model.active_confidence).
  double threshold{0.8};
  bool json{false};  ///< one JSON object on stdout instead of the report
};

/// What `usar-eval missions` reads back from each run.
struct VictimScore {
  double average_precision{0.0};
  double max_recall{0.0};
  std::size_t positives{0}, estimates{0};
  double precision_at_threshold{0.0}, recall_at_threshold{0.0};
  std::size_t false_positives_at_threshold{0};
  double mean_error_m{0.0};  ///< of the found objects; NaN when none
  nlohmann::json report;     ///< everything, as --json prints it
};

/// Scores the files; a message on failure (bad or missing files).
std::optional<VictimScore> scoreVictims(const VictimEvalArgs& args, std::string* error);

/// usar-eval victims; returns the exit code.
int runVictimEval(const VictimEvalArgs& args);

}  // namespace usard::tools
