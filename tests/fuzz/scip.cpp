// Fuzz target: a byte stream from a Hokuyo into the SCIP reply assembler and
// every decoder a reply can reach (scan data of each encoding, VV/PP/II key
// values, the sensor geometry, II TIME). The first byte picks the read size,
// so replies are cut at every possible place.
#include <cstdint>
#include <span>

#include "usard/drivers/hokuyo/scip_codec.hpp"

using namespace usard::drivers::hokuyo;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  ReplyAssembler assembler;
  ScipReply reply;
  ScanData scan;
  const auto handle = [&](const ReplyAssembler::Block& block) {
    if (parseReply(block, reply)) return;
    if (const auto encoding = encodingOf(reply.command())) {
      (void)decodeScan(reply, *encoding, 1440, scan);
      return;
    }
    const auto kv = parseKeyValues(reply);
    std::string why;
    (void)parseParameters(kv, &why);
    for (const auto& e : kv)
      if (e.key == "TIME") (void)parseIiTime(e.value);
    (void)describeStatus(reply.command(), reply.status);
  };
  for (std::size_t at = 1; at < size; at += chunk) {
    const std::size_t n = std::min(chunk, size - at);
    assembler.feed(std::span<const std::uint8_t>(data + at, n), handle);
  }
  return 0;
}
