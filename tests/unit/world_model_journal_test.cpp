// The world model's journal format: records round-trip bit for bit; a torn
// last record is dropped, a bad CRC stops the replay there, and neither
// loses what came before.

#include <gtest/gtest.h>

#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "usard/daemon/world_model_journal.hpp"
#include "usard/testing/scratch_dir.hpp"

namespace usard::daemon {
namespace {

worldmodel::WorldObject sampleObject(std::uint32_t id) {
  worldmodel::WorldObject o;
  o.id = id;
  o.object_class = id % 2 == 0 ? worldmodel::ObjectClass::kHazmat : worldmodel::ObjectClass::kVictim;
  o.state = worldmodel::ObjectState::kConfirmed;
  o.position = {1.25 * id, -2.5, 0.75};
  o.covariance << 0.04, 0.01, 0.002, 0.01, 0.03, 0.001, 0.002, 0.001, 0.02;
  o.confidence = 0.875;
  o.hits = {3, 9};
  o.misses = {1, 0};
  o.last_seen_s = {12.5, -1e300};
  o.first_seen_s = 4.0;
  o.last_update_s = 12.5;
  o.label_votes[3] = 1.5F;
  o.anchor_node = 41;
  o.anchor_offset = {2.0, 0.5, 0.75};
  o.anchor_pose = {3.0, -1.0, 0.25};
  return o;
}

std::vector<std::uint8_t> bytesOf(const std::string& s) {
  return {s.begin(), s.end()};
}

std::string journalWith(int objects) {
  std::string file(kJournalMagic);
  for (int i = 1; i <= objects; ++i) {
    appendJournalRecord(
        {JournalRecordType::kObject, static_cast<std::uint64_t>(10 * i), sampleObject(static_cast<std::uint32_t>(i))},
        file);
  }
  return file;
}

TEST(WorldModelJournal, RecordsRoundTripBitForBit) {
  std::string file = journalWith(3);
  JournalRecord removed;
  removed.type = JournalRecordType::kRemoved;
  removed.model_version = 40;
  removed.object.id = 2;
  appendJournalRecord(removed, file);
  const auto bytes = bytesOf(file);
  const JournalReadResult r = readJournal(bytes);
  EXPECT_EQ(r.end, JournalReadResult::End::kClean) << r.message;
  ASSERT_EQ(r.records.size(), 4U);
  EXPECT_EQ(r.good_bytes, bytes.size());
  const worldmodel::WorldObject expected = sampleObject(3);
  const worldmodel::WorldObject& got = r.records[2].object;
  EXPECT_EQ(r.records[2].model_version, 30U);
  EXPECT_EQ(got.id, 3U);
  EXPECT_EQ(got.object_class, expected.object_class);
  EXPECT_EQ(got.state, expected.state);
  EXPECT_EQ(got.position, expected.position);
  EXPECT_EQ(got.covariance, expected.covariance);
  EXPECT_EQ(got.confidence, expected.confidence);
  EXPECT_EQ(got.hits, expected.hits);
  EXPECT_EQ(got.misses, expected.misses);
  EXPECT_EQ(got.last_seen_s, expected.last_seen_s);
  EXPECT_EQ(got.label_votes, expected.label_votes);
  EXPECT_EQ(got.anchor_node, 41);
  EXPECT_EQ(got.anchor_offset, expected.anchor_offset);
  EXPECT_EQ(got.anchor_pose.yaw, 0.25);
  EXPECT_EQ(r.records[3].type, JournalRecordType::kRemoved);
  EXPECT_EQ(r.records[3].object.id, 2U);
}

TEST(WorldModelJournal, ATornLastRecordIsDroppedAndTheRestKept) {
  const std::string whole = journalWith(3);
  const std::string two = journalWith(2);
  // Cut anywhere inside the third record: its header, or its payload.
  for (std::size_t cut = two.size() + 1; cut < whole.size(); cut += 7) {
    const auto bytes = bytesOf(whole.substr(0, cut));
    const JournalReadResult r = readJournal(bytes);
    EXPECT_EQ(r.end, JournalReadResult::End::kTornTail) << cut;
    EXPECT_EQ(r.records.size(), 2U) << cut;
    EXPECT_EQ(r.good_bytes, two.size()) << "a writer truncates to here before it appends again";
    EXPECT_NE(r.message.find("torn"), std::string::npos);
  }
}

TEST(WorldModelJournal, ABadCrcStopsTheReplayAtThatRecord) {
  std::string file = journalWith(4);
  const std::size_t second = std::string(journalWith(1)).size();
  file[second + 20] = static_cast<char>(file[second + 20] ^ 0x40);  // inside record 2's payload
  const JournalReadResult r = readJournal(bytesOf(file));
  EXPECT_EQ(r.end, JournalReadResult::End::kBadCrc);
  ASSERT_EQ(r.records.size(), 1U) << "records after a corrupt one are not trusted";
  EXPECT_EQ(r.records[0].object.id, 1U);
  EXPECT_NE(r.message.find("CRC"), std::string::npos);
}

TEST(WorldModelJournal, NotAJournalAnEmptyFileAndAnAbsurdLengthAreClearAndReadNothing) {
  EXPECT_EQ(readJournal({}).end, JournalReadResult::End::kBadMagic);
  const auto snapshot = bytesOf(journalWith(1));
  EXPECT_EQ(readJournal(snapshot, kSnapshotMagic).end, JournalReadResult::End::kBadMagic) << "a journal is no snapshot";
  const auto empty = bytesOf(std::string(kJournalMagic));
  EXPECT_EQ(readJournal(empty).end, JournalReadResult::End::kClean);
  EXPECT_TRUE(readJournal(empty).records.empty());
  std::string absurd(kJournalMagic);
  absurd += std::string("\xff\xff\xff\x7f\0\0\0\0", 8) + "xyz";
  const JournalReadResult r = readJournal(bytesOf(absurd));
  EXPECT_EQ(r.end, JournalReadResult::End::kBadCrc);
  EXPECT_TRUE(r.records.empty());
}

TEST(WorldModelJournal, ARecordWithAValidCrcButImpossibleValuesIsRefused) {
  worldmodel::WorldObject bad = sampleObject(1);
  bad.confidence = std::numeric_limits<double>::quiet_NaN();
  std::string file(kJournalMagic);
  appendJournalRecord({JournalRecordType::kObject, 1, sampleObject(5)}, file);
  appendJournalRecord({JournalRecordType::kObject, 2, bad}, file);
  const JournalReadResult r = readJournal(bytesOf(file));
  EXPECT_EQ(r.end, JournalReadResult::End::kBadRecord);
  EXPECT_EQ(r.records.size(), 1U);
}

TEST(WorldModelJournal, WhatTheWriterWroteIsWhatAStartReadsBackAndACleanEndStartsAfresh) {
  testing::ScratchDir dir("usard-journal");
  JournalOptions o;
  o.directory = dir.path();
  o.snapshot_period_s = 0.05;  // snapshots while it runs, too
  {
    auto journal = WorldModelJournal::create(o, {});
    ASSERT_TRUE(journal.has_value()) << journal.error().message;
    std::jthread writer([&](const std::stop_token& st) { (*journal)->run(st); });
    for (std::uint32_t i = 1; i <= 5; ++i)
      ASSERT_TRUE((*journal)->push({JournalRecordType::kObject, i, sampleObject(i)}));
    std::this_thread::sleep_for(std::chrono::milliseconds(100));  // past a snapshot
    worldmodel::WorldObject gone;
    gone.id = 2;
    ASSERT_TRUE((*journal)->push({JournalRecordType::kRemoved, 6, gone}));
    worldmodel::WorldObject changed = sampleObject(4);
    changed.confidence = 0.25;
    ASSERT_TRUE((*journal)->push({JournalRecordType::kObject, 7, changed}));
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while ((*journal)->writtenVersion() < 7 && std::chrono::steady_clock::now() < until) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    ASSERT_EQ((*journal)->writtenVersion(), 7U);
    // As a killed process leaves it: no orderly end (the thread is detached
    // from the files by reading them while it still runs).
    const RestoredState mid = readWorldModelState(dir.path());
    EXPECT_FALSE(mid.clean_end);
    ASSERT_EQ(mid.objects.size(), 4U);
    EXPECT_EQ(mid.objects[0].id, 1U);
    EXPECT_EQ(mid.objects[1].id, 3U) << "2 was merged away";
    EXPECT_EQ(mid.objects[2].confidence, 0.25) << "object 4's newest state";
    EXPECT_EQ(mid.model_version, 7U);
    EXPECT_GE((*journal)->status()["snapshots"].get<int>(), 2);
    (*journal)->markCleanEnd();
  }
  const RestoredState after = readWorldModelState(dir.path());
  EXPECT_TRUE(after.clean_end) << "the mission ended: a start begins a new one";
  EXPECT_EQ(after.objects.size(), 4U) << "and still holds what it had";
}

TEST(WorldModelJournal, ACorruptSnapshotFallsBackToThePreviousOneAndAnEmptyFolderIsNoState) {
  testing::ScratchDir dir("usard-journal");
  EXPECT_TRUE(readWorldModelState(dir.path()).objects.empty()) << "no folder at all";
  std::filesystem::create_directories(dir.path());
  EXPECT_TRUE(readWorldModelState(dir.path()).objects.empty()) << "an empty folder";
  std::string prev(kSnapshotMagic), current(kSnapshotMagic);
  appendJournalRecord({JournalRecordType::kObject, 3, sampleObject(1)}, prev);
  appendJournalRecord({JournalRecordType::kObject, 5, sampleObject(1)}, current);
  appendJournalRecord({JournalRecordType::kObject, 5, sampleObject(2)}, current);
  current[current.size() - 3] = static_cast<char>(current[current.size() - 3] ^ 0x11);
  std::ofstream(dir.path() + "/world-model.snapshot", std::ios::binary) << current;
  std::ofstream(dir.path() + "/world-model.snapshot.prev", std::ios::binary) << prev;
  // The journal after the previous snapshot: object 3 at version 4.
  std::string journal(kJournalMagic);
  appendJournalRecord({JournalRecordType::kObject, 4, sampleObject(3)}, journal);
  std::ofstream(dir.path() + "/world-model.journal", std::ios::binary) << journal;
  const RestoredState s = readWorldModelState(dir.path());
  ASSERT_EQ(s.objects.size(), 2U);
  EXPECT_EQ(s.objects[0].id, 1U);
  EXPECT_EQ(s.objects[1].id, 3U);
  EXPECT_EQ(s.model_version, 4U);
  ASSERT_GE(s.warnings.size(), 2U);
  EXPECT_NE(s.warnings[0].find("world-model.snapshot"), std::string::npos) << s.warnings[0];
}

}  // namespace
}  // namespace usard::daemon
