#pragma once

#include "usard/core/sanitizers.hpp"

namespace usard::testing {

/// Whether this test binary runs under ASan or TSan. Monte Carlo checks of
/// a filter's statistics run fewer trials there: the sanitizer looks for
/// memory and thread errors, which the first trials already exercise, and
/// the release build checks the statistics with every trial.
#if defined(USARD_SANITIZED)
inline constexpr bool kSanitizedBuild = true;
#else
inline constexpr bool kSanitizedBuild = false;
#endif

}  // namespace usard::testing
