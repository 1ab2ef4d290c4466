#pragma once

#include <cstdint>
#include <string>

namespace usard::hal::sim {

/// What a generated building holds, for the caller's summary and the tests.
struct GeneratedSummary {
  double width_m{0.0};
  double depth_m{0.0};
  int corridors{0};
  int rooms{0};
  int halls{0};
  int doors{0};
  int victims{0};
  int hidden_victims{0};  ///< placed against a piece of furniture
  int mannequins{0};
  int posters{0};
  int heat_sources{0};
  int hazmat_signs{0};
  double path_length_m{0.0};
};

struct GeneratedScenario {
  std::string yaml;  ///< a scenario file (version 1) that loadScenarioText accepts
  GeneratedSummary summary;
};

/// A random, valid building for `seed`: corridors (a grid of one or two
/// along the length and up to two across), rooms with doors and halls with
/// wide openings, partitions of every wall material, windows of glass,
/// furniture, victims in every posture, build, clothing and skin
/// temperature (some against furniture, partly hidden), heat sources that
/// are not people, posters and mannequins, hazmat signs of any of the 16
/// classes, dark and bright areas, and a robot path that drives every
/// corridor both ways and into some of the rooms. The same seed gives the
/// same text on every platform (its own integer-based sampling).
[[nodiscard]] GeneratedScenario generateScenario(std::uint64_t seed);

}  // namespace usard::hal::sim
