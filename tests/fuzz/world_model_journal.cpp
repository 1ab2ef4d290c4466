// Fuzz target: the world model's journal and snapshot files
// (daemon/world_model_journal.hpp). Whatever the bytes, the reader returns;
// what it accepts re-encodes to the same bytes.
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <string>

#include "usard/daemon/world_model_journal.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace usard::daemon;
  const std::span<const std::uint8_t> bytes(data, size);
  for (const std::string_view magic : {kJournalMagic, kSnapshotMagic}) {
    const JournalReadResult r = readJournal(bytes, magic);
    if (r.good_bytes > size) std::abort();
    if (r.end == JournalReadResult::End::kBadMagic) continue;
    std::string again(magic);
    for (const JournalRecord& record : r.records) appendJournalRecord(record, again);
    if (again.size() != r.good_bytes || std::memcmp(again.data(), data, again.size()) != 0) std::abort();
  }
  return 0;
}
