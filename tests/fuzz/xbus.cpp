// Fuzz target: a byte stream from an Xsens MTi into the Xbus framer and the
// MTData2 parser. The first byte picks the read size.
#include <cstdint>
#include <span>

#include "usard/drivers/xsens/xbus_codec.hpp"

using namespace usard::drivers::xsens;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  XbusFramer framer;
  MtData2 parsed;
  const auto handle = [&](const XbusFramer::Message& m) {
    if (m.mid == mid::kMtData2) (void)parseMtData2(m.payload, parsed);
    if (m.mid == mid::kError && !m.payload.empty()) (void)describeError(m.payload[0]);
  };
  for (std::size_t at = 1; at < size; at += chunk)
    framer.feed(std::span<const std::uint8_t>(data + at, std::min(chunk, size - at)), handle);
  return 0;
}
