#pragma once

#include <set>
#include <string>

namespace usard::tools {

struct DetectArgs {
  std::string video;
  std::string ground_truth;
  std::string detector{"default"};  ///< default (64x128) or daimler (48x96)
  std::set<std::string> engines{"opencv", "usard"};
  std::string detections;  ///< MOTChallenge det.txt to score as well
  std::size_t frames{0};   ///< 0: all
  int threads{2};
  double hit_threshold{0.0};
  std::string plot;  ///< precision-recall PNG
};

/// usar-eval detect; returns the exit code.
int runDetect(const DetectArgs& args);

}  // namespace usard::tools
