#include "usard/daemon/world_model_journal.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <boost/crc.hpp>

#include "usard/daemon/little_endian.hpp"
#include "usard/daemon/persistence.hpp"

namespace usard::daemon {
namespace {

void putObject(std::string& out, const worldmodel::WorldObject& o) {
  putU32(out, o.id);
  putU8(out, static_cast<std::uint8_t>(o.object_class));
  putU8(out, static_cast<std::uint8_t>(o.state));
  for (int i = 0; i < 3; ++i) putF64(out, o.position[i]);
  for (int r = 0; r < 3; ++r) {
    for (int c = r; c < 3; ++c) putF64(out, o.covariance(r, c));
  }
  putF64(out, o.confidence);
  for (std::size_t s = 0; s < worldmodel::kSensors; ++s) {
    putU32(out, o.hits[s]);
    putU32(out, o.misses[s]);
    putF64(out, o.last_seen_s[s]);
  }
  putF64(out, o.first_seen_s);
  putF64(out, o.last_update_s);
  for (const float v : o.label_votes) putF32(out, v);
  putI64(out, o.anchor_node);
  for (int i = 0; i < 3; ++i) putF64(out, o.anchor_offset[i]);
  putF64(out, o.anchor_pose.x);
  putF64(out, o.anchor_pose.y);
  putF64(out, o.anchor_pose.yaw);
}

bool readObject(LittleEndianReader& in, worldmodel::WorldObject& o) {
  std::uint8_t cls = 0, state = 0;
  if (!in.u32(o.id) || !in.u8(cls) || !in.u8(state)) return false;
  if (cls >= worldmodel::kObjectClasses || state > static_cast<std::uint8_t>(worldmodel::ObjectState::kDiscarded)) {
    return false;
  }
  o.object_class = static_cast<worldmodel::ObjectClass>(cls);
  o.state = static_cast<worldmodel::ObjectState>(state);
  for (int i = 0; i < 3; ++i) in.f64(o.position[i]);
  for (int r = 0; r < 3; ++r) {
    for (int c = r; c < 3; ++c) {
      double v = 0;
      in.f64(v);
      o.covariance(r, c) = v;
      o.covariance(c, r) = v;
    }
  }
  in.f64(o.confidence);
  for (std::size_t s = 0; s < worldmodel::kSensors; ++s) {
    in.u32(o.hits[s]);
    in.u32(o.misses[s]);
    in.f64(o.last_seen_s[s]);
  }
  in.f64(o.first_seen_s);
  in.f64(o.last_update_s);
  for (float& v : o.label_votes) in.f32(v);
  in.i64(o.anchor_node);
  for (int i = 0; i < 3; ++i) in.f64(o.anchor_offset[i]);
  in.f64(o.anchor_pose.x);
  in.f64(o.anchor_pose.y);
  in.f64(o.anchor_pose.yaw);
  if (!in.ok()) return false;
  // A record whose CRC matched but whose numbers are not a state (a bug or
  // a hand-edited file) is refused, not restored.
  if (!o.position.allFinite() || !o.covariance.allFinite() || !std::isfinite(o.confidence) || o.confidence < 0.0 ||
      o.confidence > 1.0) {
    return false;
  }
  return true;
}

}  // namespace

std::uint32_t journalCrc(std::span<const std::uint8_t> bytes) noexcept {
  boost::crc_32_type crc;
  crc.process_bytes(bytes.data(), bytes.size());
  return crc.checksum();
}

void appendJournalRecord(const JournalRecord& record, std::string& out) {
  std::string payload;
  payload.reserve(256);
  putU8(payload, static_cast<std::uint8_t>(record.type));
  putU64(payload, record.model_version);
  if (record.type == JournalRecordType::kObject) {
    putObject(payload, record.object);
  } else if (record.type == JournalRecordType::kRemoved) {
    putU32(payload, record.object.id);
  }
  putU32(out, static_cast<std::uint32_t>(payload.size()));
  putU32(out, journalCrc({reinterpret_cast<const std::uint8_t*>(payload.data()), payload.size()}));
  out += payload;
}

JournalReadResult readJournal(std::span<const std::uint8_t> bytes, std::string_view magic) noexcept {
  JournalReadResult result;
  try {
    if (bytes.size() < magic.size() || std::memcmp(bytes.data(), magic.data(), magic.size()) != 0) {
      result.end = JournalReadResult::End::kBadMagic;
      result.message = fmt::format("does not start with {}", magic);
      return result;
    }
    std::size_t at = magic.size();
    result.good_bytes = at;
    while (at < bytes.size()) {
      LittleEndianReader frame(bytes.subspan(at));
      std::uint32_t length = 0, crc = 0;
      if (!frame.u32(length) || !frame.u32(crc) || (length <= kMaxJournalPayload && frame.left() < length)) {
        result.end = JournalReadResult::End::kTornTail;
        result.message =
            fmt::format("the last record, at byte {}, is torn ({} bytes left): dropped", at, bytes.size() - at);
        return result;
      }
      if (length > kMaxJournalPayload) {
        result.end = JournalReadResult::End::kBadCrc;
        result.message = fmt::format("the record at byte {} claims {} bytes: corrupt; read up to it", at, length);
        return result;
      }
      const auto payload = bytes.subspan(at + 8, length);
      if (journalCrc(payload) != crc) {
        result.end = JournalReadResult::End::kBadCrc;
        result.message = fmt::format("the record at byte {} fails its CRC: read up to it", at);
        return result;
      }
      LittleEndianReader in(payload);
      JournalRecord r;
      std::uint8_t type = 0;
      bool ok = in.u8(type) && in.u64(r.model_version);
      if (ok && type == static_cast<std::uint8_t>(JournalRecordType::kObject)) {
        r.type = JournalRecordType::kObject;
        ok = readObject(in, r.object);
      } else if (ok && type == static_cast<std::uint8_t>(JournalRecordType::kRemoved)) {
        r.type = JournalRecordType::kRemoved;
        ok = in.u32(r.object.id);
      } else if (ok && type == static_cast<std::uint8_t>(JournalRecordType::kClear)) {
        r.type = JournalRecordType::kClear;
      } else {
        ok = false;
      }
      if (!ok || in.left() != 0) {
        result.end = JournalReadResult::End::kBadRecord;
        result.message = fmt::format("the record at byte {} does not decode: read up to it", at);
        return result;
      }
      result.records.push_back(r);
      at += 8 + length;
      result.good_bytes = at;
    }
  } catch (const std::exception& e) {  // allocation failure
    result.end = JournalReadResult::End::kBadRecord;
    result.message = e.what();
  }
  return result;
}

namespace {

constexpr auto kWriterIdleWait = std::chrono::milliseconds(20);

std::optional<std::vector<std::uint8_t>> readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

/// Applies one record to a model kept by id.
void applyRecord(const JournalRecord& r, std::map<std::uint32_t, worldmodel::WorldObject>& model) {
  switch (r.type) {
    case JournalRecordType::kObject: model[r.object.id] = r.object; break;
    case JournalRecordType::kRemoved: model.erase(r.object.id); break;
    case JournalRecordType::kClear: model.clear(); break;
  }
}

}  // namespace

RestoredState readWorldModelState(const std::string& directory) {
  namespace fs = std::filesystem;
  RestoredState state;
  const fs::path dir(directory);
  std::error_code ec;
  state.clean_end = fs::exists(dir / "world-model.clean", ec);
  std::map<std::uint32_t, worldmodel::WorldObject> model;
  // The newest snapshot that reads whole, else the one before it.
  bool have_snapshot = false;
  for (const char* name : {"world-model.snapshot", "world-model.snapshot.prev"}) {
    const auto bytes = readBytes((dir / name).string());
    if (!bytes) continue;
    const JournalReadResult r = readJournal(*bytes, kSnapshotMagic);
    if (r.end != JournalReadResult::End::kClean) {
      state.warnings.push_back(fmt::format("{}: {}; not used", (dir / name).string(), r.message));
      continue;
    }
    for (const JournalRecord& rec : r.records) {
      applyRecord(rec, model);
      state.model_version = std::max(state.model_version, rec.model_version);
    }
    if (std::string(name) != "world-model.snapshot") {
      state.warnings.push_back(fmt::format("restored from the previous snapshot, {}", (dir / name).string()));
    }
    have_snapshot = true;
    break;
  }
  (void)have_snapshot;
  // Then what the journal holds beyond the snapshot.
  if (const auto bytes = readBytes((dir / "world-model.journal").string())) {
    const JournalReadResult r = readJournal(*bytes, kJournalMagic);
    if (r.end != JournalReadResult::End::kClean) {
      state.warnings.push_back(fmt::format("{}: {}", (dir / "world-model.journal").string(), r.message));
    }
    const std::uint64_t from = state.model_version;
    for (const JournalRecord& rec : r.records) {
      if (rec.model_version <= from) continue;  // in the snapshot already
      applyRecord(rec, model);
      state.model_version = std::max(state.model_version, rec.model_version);
      ++state.journal_records;
    }
  }
  for (auto& [id, o] : model) state.objects.push_back(o);
  return state;
}

Expected<std::unique_ptr<WorldModelJournal>> WorldModelJournal::create(const JournalOptions& options,
                                                                       const RestoredState& restored) {
  if (auto made = ensureDirectory(options.directory); !made) return fail(made.error());
  const std::string path = (std::filesystem::path(options.directory) / "world-model.journal").string();
  // A new journal: what it held is in `restored`, which the first snapshot records.
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0640);
  if (fd < 0) return fail(Error::io(fmt::format("cannot open the journal '{}': {}", path, std::strerror(errno))));
  auto journal = std::unique_ptr<WorldModelJournal>(new WorldModelJournal(options, fd, restored));
  // The restored state as a snapshot first, then an empty journal; the
  // clean mark goes: this mission is under way.
  if (!journal->writeSnapshot()) return fail(Error::io(journal->error_));
  std::error_code ec;
  std::filesystem::remove(journal->clean_path_, ec);
  return journal;
}

WorldModelJournal::WorldModelJournal(const JournalOptions& options, int fd, const RestoredState& restored)
    : options_(options),
      journal_path_((std::filesystem::path(options.directory) / "world-model.journal").string()),
      snapshot_path_((std::filesystem::path(options.directory) / "world-model.snapshot").string()),
      clean_path_((std::filesystem::path(options.directory) / "world-model.clean").string()),
      fd_(fd),
      queue_(options.queue_capacity) {
  for (const auto& o : restored.objects) mirror_[o.id] = o;
  mirror_version_ = restored.model_version;
  written_version_.store(restored.model_version, std::memory_order_relaxed);
  synced_version_.store(restored.model_version, std::memory_order_relaxed);
  buffer_.reserve(1 << 16);
}

WorldModelJournal::~WorldModelJournal() {
  if (fd_ >= 0) ::close(fd_);
}

bool WorldModelJournal::push(const JournalRecord& record) noexcept {
  if (options_.free_running) {
    while (!queue_.tryPush(record)) {
      doorbell_.ring();
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
  } else if (!queue_.tryPush(record)) {
    overflows_.fetch_add(1, std::memory_order_relaxed);  // relaxed: a statistic
    return false;
  }
  pushed_.fetch_add(1, std::memory_order_relaxed);  // relaxed: room() is an estimate the writer only raises
  doorbell_.ring();
  return true;
}

std::size_t WorldModelJournal::room() const noexcept {
  const std::uint64_t in_queue = pushed_.load(std::memory_order_relaxed) - drained_.load(std::memory_order_relaxed);
  return in_queue >= options_.queue_capacity ? 0 : options_.queue_capacity - static_cast<std::size_t>(in_queue);
}

void WorldModelJournal::noteDegraded() noexcept {
  degraded_.store(true, std::memory_order_relaxed);
}

void WorldModelJournal::noteResynced() noexcept {
  resyncs_.fetch_add(1, std::memory_order_relaxed);
  degraded_.store(false, std::memory_order_relaxed);
}

void WorldModelJournal::noteError(std::string message) {
  write_failures_.fetch_add(1, std::memory_order_relaxed);
  spdlog::error("world-model journal: {}", message);
  std::lock_guard lock(error_mutex_);
  error_ = std::move(message);
}

std::size_t WorldModelJournal::drainOnce() {
  buffer_.clear();
  std::size_t n = 0;
  std::uint64_t version = mirror_version_;
  while (JournalRecord* r = queue_.front()) {
    appendJournalRecord(*r, buffer_);
    applyRecord(*r, mirror_);
    if (r->type == JournalRecordType::kClear) snapshot_due_ = true;  // a resync ends in a snapshot
    version = std::max(version, r->model_version);
    queue_.pop();
    ++n;
    if (buffer_.size() > (1 << 16)) break;
  }
  if (n == 0) return 0;
  if (const WriteResult w = writeAll(fd_, buffer_); w.error != 0) {
    // The records stay in the mirror: the next snapshot has them.
    noteError(fmt::format("cannot append to '{}': {}", journal_path_, writeErrorText(w.error)));
    snapshot_due_ = true;
  }
  mirror_version_ = version;
  unsynced_ = true;
  drained_.fetch_add(n, std::memory_order_relaxed);
  // release: whoever reads the version finds the records in the file.
  written_version_.store(version, std::memory_order_release);
  return n;
}

bool WorldModelJournal::writeSnapshot() {
  std::string file(kSnapshotMagic);
  for (const auto& [id, o] : mirror_) appendJournalRecord({JournalRecordType::kObject, mirror_version_, o}, file);
  // The current snapshot becomes the previous one (a fallback if the new
  // one is ever found corrupt), then the new one goes in atomically.
  std::error_code ec;
  if (std::filesystem::exists(snapshot_path_, ec)) {
    std::filesystem::rename(snapshot_path_, snapshot_path_ + ".prev", ec);
  }
  if (auto ok = writeFileAtomically(snapshot_path_, file); !ok) {
    noteError(ok.error().message);
    return false;
  }
  // Everything is in the snapshot: the journal starts again, empty.
  if (::ftruncate(fd_, 0) != 0 || ::lseek(fd_, 0, SEEK_SET) != 0 ||
      ::write(fd_, kJournalMagic.data(), kJournalMagic.size()) != static_cast<ssize_t>(kJournalMagic.size()) ||
      ::fdatasync(fd_) != 0) {
    noteError(fmt::format("cannot start '{}' again: {}", journal_path_, std::strerror(errno)));
    return false;
  }
  snapshot_version_ = mirror_version_;
  synced_version_.store(mirror_version_, std::memory_order_release);
  snapshots_.fetch_add(1, std::memory_order_relaxed);
  last_snapshot_ = last_sync_ = std::chrono::steady_clock::now();
  unsynced_ = false;
  snapshot_due_ = false;
  return true;
}

void WorldModelJournal::run(const std::stop_token& stop) noexcept {
  try {
    last_sync_ = last_snapshot_ = std::chrono::steady_clock::now();
    const auto fsync_period = std::chrono::duration<double>(options_.fsync_period_s);
    const auto snapshot_period = std::chrono::duration<double>(options_.snapshot_period_s);
    while (!stop.stop_requested()) {
      const std::uint32_t ticket = doorbell_.ticket();
      const std::size_t n = drainOnce();
      const auto now = std::chrono::steady_clock::now();
      if (snapshot_due_ || (mirror_version_ != snapshot_version_ && now - last_snapshot_ >= snapshot_period)) {
        (void)writeSnapshot();
      } else if (unsynced_ && now - last_sync_ >= fsync_period) {
        if (::fdatasync(fd_) == 0) {
          synced_version_.store(mirror_version_, std::memory_order_release);
        } else {
          noteError(fmt::format("fsync of '{}' failed: {}", journal_path_, std::strerror(errno)));
        }
        last_sync_ = now;
        unsynced_ = false;
      }
      if (n == 0) doorbell_.waitFor(ticket, kWriterIdleWait);
    }
    while (drainOnce() > 0) {
    }
    if (writeSnapshot() && clean_end_.load(std::memory_order_acquire)) {
      // The mission is over: the next start begins a new one.
      (void)writeFileAtomically(clean_path_, "the mission ended cleanly; a start begins a new one\n");
    }
  } catch (const std::exception& e) {  // allocation failure in the mirror or a buffer
    noteError(e.what());
  }
}

nlohmann::json WorldModelJournal::status() const {
  std::lock_guard lock(error_mutex_);
  return {{"directory", options_.directory},
          {"written_version", written_version_.load(std::memory_order_relaxed)},
          {"synced_version", synced_version_.load(std::memory_order_relaxed)},
          {"degraded", degraded_.load(std::memory_order_relaxed)},
          {"overflows", overflows_.load(std::memory_order_relaxed)},
          {"resyncs", resyncs_.load(std::memory_order_relaxed)},
          {"snapshots", snapshots_.load(std::memory_order_relaxed)},
          {"write_failures", write_failures_.load(std::memory_order_relaxed)},
          {"fsync_period_s", options_.fsync_period_s},
          {"last_error", error_}};
}

}  // namespace usard::daemon
