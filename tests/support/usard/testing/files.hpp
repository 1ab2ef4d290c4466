#pragma once

// Files the tests read: their own outputs and the shipped configs.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <string_view>

namespace usard::testing {

/// The file's bytes as they are; empty when it cannot be read, so that the
/// caller's assertions on the content fail.
inline std::string readWholeFile(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

/// A path in the source tree, e.g. sourcePath("config/sim.yaml").
inline std::filesystem::path sourcePath(std::string_view relative) {
  return std::filesystem::path(USARD_SOURCE_DIR) / relative;
}

/// A shipped config's text (e.g. "config/sim.yaml") with the robot
/// description it names beside itself made absolute, so that a copy
/// written elsewhere still finds it.
inline std::string shippedConfigText(std::string_view relative) {
  std::string text = readWholeFile(sourcePath(relative));
  const std::string key = "robot_description: ";
  const auto at = text.find("\n" + key);
  if (at != std::string::npos && text[at + 1 + key.size()] != '/') {
    text.insert(at + 1 + key.size(), sourcePath(relative).parent_path().string() + "/");
  }
  return text;
}

}  // namespace usard::testing
