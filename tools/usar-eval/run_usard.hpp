#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace usard::tools {

/// Runs `usard` with `args` to its end; stdout and stderr go to `log`.
/// Its exit code, or -1 when it could not be started or was killed.
int runUsard(const std::string& usard, const std::vector<std::string>& args, const std::filesystem::path& log);

}  // namespace usard::tools
