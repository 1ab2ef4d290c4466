// Fuzz target: arbitrary text into the CARMEN log reader. Every result is
// either a log or an error naming a line; a parsed scan has its beam count.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "usard/core/slam/carmen_log.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const auto log = usard::slam::parseCarmenLog(text, "fuzz");
  if (log) {
    for (const auto& scan : log->scans) {
      if (scan.ranges_m.empty()) std::abort();
    }
  } else if (log.error().message.rfind("fuzz:", 0) != 0) {
    std::abort();
  }
  return 0;
}
