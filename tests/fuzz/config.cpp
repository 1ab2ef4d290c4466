// Fuzz target: a whole config file.
#include <cstdint>
#include <string>

#include "usard/daemon/config.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  auto result = usard::daemon::loadConfigText(text, "fuzz.yaml");
  if (!result) {
    for (const auto& issue : result.error()) (void)issue.format();
  }
  return 0;
}
