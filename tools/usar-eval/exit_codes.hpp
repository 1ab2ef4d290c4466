#pragma once

namespace usard::tools {

/// usar-eval's exit codes, after sysexits.h.
inline constexpr int kExitUsage = 64;
inline constexpr int kExitDataError = 65;
inline constexpr int kExitNoInput = 66;
inline constexpr int kExitIo = 74;

}  // namespace usard::tools
