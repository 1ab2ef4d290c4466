// A whole file as text, for the command-line tools.
#pragma once

#include <fstream>
#include <optional>
#include <sstream>
#include <string>

namespace usard::tools {

/// The file's bytes, or nothing if it cannot be opened or read.
inline std::optional<std::string> readWholeFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) return std::nullopt;
  return s.str();
}

}  // namespace usard::tools
