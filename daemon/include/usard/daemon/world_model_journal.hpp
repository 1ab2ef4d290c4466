#pragma once

// The world model's journal and snapshot files: what crash safety writes
// and a restart reads back.
//
// A file is an 8-byte magic ("USDJRNL1" for a journal, "USDSNAP1" for a
// snapshot) and then records, each framed as
//   u32 payload length | u32 CRC-32 of the payload | payload
// (little endian). A record's payload starts with its type and the world
// model's version after the change. Reading stops at the first record that
// is not whole: a torn last record (the file ends inside it, as a crash
// mid-append leaves it) is dropped with a warning; a record whose CRC does
// not match stops the replay there (what follows cannot be trusted to
// follow on from what is known); either way, everything before it counts.

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "usard/core/worldmodel/world_model.hpp"

namespace usard::daemon {

inline constexpr std::string_view kJournalMagic = "USDJRNL1";
inline constexpr std::string_view kSnapshotMagic = "USDSNAP1";
/// The largest payload a reader accepts: a longer length is corruption.
inline constexpr std::uint32_t kMaxJournalPayload = 1 << 16;

enum class JournalRecordType : std::uint8_t {
  kObject = 1,   ///< an object's whole state after a change
  kRemoved = 2,  ///< an object merged into another
  kClear = 3,    ///< a resync starts: the whole model follows
};

struct JournalRecord {
  JournalRecordType type{JournalRecordType::kObject};
  std::uint64_t model_version{0};
  worldmodel::WorldObject object;  ///< kRemoved: only its id
};

/// One framed record, appended to `out`.
void appendJournalRecord(const JournalRecord& record, std::string& out);

/// CRC-32 (IEEE 802.3, as zlib's crc32) of `bytes`.
std::uint32_t journalCrc(std::span<const std::uint8_t> bytes) noexcept;

struct JournalReadResult {
  std::vector<JournalRecord> records;  ///< the whole, valid ones, in order
  enum class End : std::uint8_t {
    kClean,      ///< every byte was a whole record
    kTornTail,   ///< the file ends inside a record, which is dropped
    kBadCrc,     ///< a record's CRC does not match: read up to it
    kBadRecord,  ///< a record that frames right but does not decode
    kBadMagic,   ///< not a journal (or snapshot) at all: nothing read
  };
  End end{End::kClean};
  std::size_t good_bytes{0};  ///< the whole records' extent, magic included
  std::string message;        ///< what stopped it, for the log
};

/// Reads a journal (or snapshot, by `magic`) from its bytes. Never throws.
JournalReadResult readJournal(std::span<const std::uint8_t> bytes, std::string_view magic = kJournalMagic) noexcept;

}  // namespace usard::daemon

#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <mutex>
#include <stop_token>

#include <nlohmann/json.hpp>

#include "usard/core/error.hpp"
#include "usard/core/spsc_ring.hpp"
#include "usard/hal/doorbell.hpp"

namespace usard::daemon {

struct JournalOptions {
  std::string directory;  ///< the state folder: world-model.journal, world-model.snapshot
  /// fsync of the journal at most this long after a record was written: the
  /// most that a power cut loses (a killed process loses nothing written).
  double fsync_period_s{1.0};
  /// A snapshot (and an empty journal after it) this often while changes come.
  double snapshot_period_s{30.0};
  std::size_t queue_capacity{2048};
  /// A simulation's fusion thread waits for room; a real-time one does not.
  bool free_running{false};
};

/// What a start finds in the state folder.
struct RestoredState {
  std::vector<worldmodel::WorldObject> objects;  ///< by id
  std::uint64_t model_version{0};
  bool clean_end{false};              ///< the previous mission ended cleanly (nothing to resume)
  std::vector<std::string> warnings;  ///< torn records, bad CRCs, a fallback snapshot
  std::size_t journal_records{0};
};

/// Reads the state folder: the newest snapshot that reads (else the one
/// before it), then the journal's records that are newer. Missing files are
/// an empty state; bad ones give warnings, never an error.
RestoredState readWorldModelState(const std::string& directory);

/// The journal writer: the fusion thread hands over each change to an
/// object; this thread appends it to the journal, keeps a mirror of the
/// model from what it wrote, and writes the mirror as a snapshot
/// periodically (temporary file, fsync, rename, fsync of the folder), after
/// which the journal starts again empty.
///
/// Overflow policy: in a free-running simulation the fusion thread waits
/// for room. On a real-time clock a change that finds the queue full is
/// not queued: the journal is degraded (status), the fusion thread hands
/// over a full resync of every object as soon as there is room for it, and
/// the writer follows it with a snapshot. Nothing is lost silently.
class WorldModelJournal {
 public:
  /// Opens (creates) the folder's journal, starting from `restored` (which
  /// a first snapshot records at once).
  static Expected<std::unique_ptr<WorldModelJournal>> create(const JournalOptions& options,
                                                             const RestoredState& restored);
  ~WorldModelJournal();
  WorldModelJournal(const WorldModelJournal&) = delete;
  WorldModelJournal& operator=(const WorldModelJournal&) = delete;

  // Fusion thread.
  /// Hands one record over; false when the queue was full (real time).
  bool push(const JournalRecord& record) noexcept;
  /// Room in the queue now (the fusion thread asks before a resync).
  [[nodiscard]] std::size_t room() const noexcept;
  void noteDegraded() noexcept;
  void noteResynced() noexcept;

  /// Thread body: writes until stopped, then writes what is queued, a last
  /// snapshot, and marks the end clean when `clean_end` was set.
  void run(const std::stop_token& stop) noexcept;
  /// Before stopping the thread at a mission's orderly end: the state folder
  /// then says so, and the next start begins a new mission.
  void markCleanEnd() noexcept { clean_end_.store(true, std::memory_order_release); }

  /// Any thread.
  [[nodiscard]] std::uint64_t writtenVersion() const noexcept {
    return written_version_.load(std::memory_order_acquire);
  }
  [[nodiscard]] nlohmann::json status() const;

 private:
  WorldModelJournal(const JournalOptions& options, int fd, const RestoredState& restored);
  std::size_t drainOnce();
  bool writeSnapshot();
  void noteError(std::string message);

  JournalOptions options_;
  std::string journal_path_, snapshot_path_, clean_path_;
  int fd_{-1};
  SpscFifo<JournalRecord> queue_;
  hal::Doorbell doorbell_;
  std::atomic<std::uint64_t> pushed_{0}, drained_{0};
  std::atomic<std::uint64_t> written_version_{0}, synced_version_{0};
  std::atomic<std::uint64_t> overflows_{0}, resyncs_{0}, snapshots_{0}, write_failures_{0};
  std::atomic<bool> degraded_{false};
  std::atomic<bool> clean_end_{false};
  // Writer thread.
  std::map<std::uint32_t, worldmodel::WorldObject> mirror_;
  std::uint64_t mirror_version_{0};
  std::uint64_t snapshot_version_{0};
  std::chrono::steady_clock::time_point last_sync_{}, last_snapshot_{};
  bool unsynced_{false};
  bool snapshot_due_{false};
  std::string buffer_;
  mutable std::mutex error_mutex_;
  std::string error_;
};

}  // namespace usard::daemon
