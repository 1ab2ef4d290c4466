// Fuzz target: the map state file (daemon/map_state.hpp). Whatever the
// bytes, the decoder returns; a map it accepts re-encodes to a file that
// decodes again, and from then on the encoding is a fixed point.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "usard/daemon/map_state.hpp"

namespace {
std::span<const std::uint8_t> bytesOf(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace usard::daemon;
  const auto decoded = decodeMapState({data, size});
  if (!decoded) return 0;
  const std::string once = encodeMapState(decoded->grid, decoded->robot_pose, decoded->time_s);
  const auto again = decodeMapState(bytesOf(once));
  if (!again) std::abort();
  const std::string twice = encodeMapState(again->grid, again->robot_pose, again->time_s);
  if (twice != once) std::abort();
  return 0;
}
