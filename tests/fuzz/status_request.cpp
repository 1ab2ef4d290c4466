// Fuzz target: one status-socket request line.
#include <cstdint>
#include <string_view>

#include "usard/daemon/status_protocol.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view line(reinterpret_cast<const char*>(data), size);
  auto request = usard::daemon::parseStatusRequest(line);
  // Replies must always be producible, whatever the request held.
  if (request) {
    (void)usard::daemon::okReply(request->id, request->args);
  } else {
    (void)usard::daemon::errorReply(request.error());
  }
  return 0;
}
