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

}  // namespace usard::testing
