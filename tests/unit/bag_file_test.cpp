// Recording and replay files: ROS1 bags written and read through
// rosbag_storage, bit-exact for usard's own recordings.

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "usard/hal/replay/bag_file.hpp"
#include "usard/testing/files.hpp"

namespace usard::hal::replay {
namespace {

namespace fs = std::filesystem;

class TempBag {
 public:
  explicit TempBag(const std::string& name)
      : path_((fs::temp_directory_path() / ("usard-bag-test-" + std::to_string(::getpid()) + "-" + name + ".bag"))
                  .string()) {}
  ~TempBag() { fs::remove(path_); }
  TempBag(const TempBag&) = delete;
  TempBag& operator=(const TempBag&) = delete;
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

SampleHeader headerAt(std::string_view device, std::int64_t t_ns, std::uint64_t sequence) {
  SampleHeader h;
  h.device = DeviceId::fromString(device);
  h.sample_time = timeFromNanos(t_ns);
  h.device_time_ns = 123'456'789'000LL + 3 * t_ns;
  h.sequence = sequence;
  h.error_count = sequence / 3;
  h.drop_count = sequence / 5;
  return h;
}

LaserScan makeScan(std::int64_t t_ns, std::uint64_t seq, std::mt19937_64& rng) {
  LaserScan s;
  s.header = headerAt("laser0", t_ns, seq);
  s.beam_count = 1081;
  s.angle_min_rad = -2.35619449F;
  s.angle_increment_rad = 0.004363323F;
  s.time_increment_s = 1.0F / 40.0F / 1440.0F;
  s.scan_time_s = 0.025F;
  s.range_min_m = 0.1F;
  s.range_max_m = 30.0F;
  std::uniform_real_distribution<float> r(0.1F, 30.0F);
  for (std::uint32_t i = 0; i < s.beam_count; ++i) {
    s.ranges[i] = i % 97 == 0 ? std::numeric_limits<float>::infinity() : r(rng);
    s.intensities[i] = seq % 2 == 0 ? 0.0F : r(rng) * 100.0F;
  }
  return s;
}

ImuSample makeImu(std::int64_t t_ns, std::uint64_t seq, std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  ImuSample s;
  s.header = headerAt("imu0", t_ns, seq);
  s.orientation_wxyz = {0.9, g(rng) * 0.1, g(rng) * 0.1, std::sqrt(0.19)};
  s.angular_velocity_rad_s = {g(rng), g(rng), g(rng)};
  s.linear_acceleration_m_s2 = {g(rng), g(rng), 9.81 + g(rng)};
  // Values whose tesla conversion does not round-trip: the recording must
  // keep the microtesla themselves.
  s.magnetic_field_ut = {21.3 + g(rng), -4.7 + g(rng), 43.1 + g(rng)};
  s.has_orientation = seq % 4 != 1;
  s.has_magnetic_field = seq % 3 != 2;
  if (!s.has_magnetic_field) s.magnetic_field_ut = {};
  return s;
}

WheelEncoderSample makeWheels(std::int64_t t_ns, std::uint64_t seq) {
  WheelEncoderSample s;
  s.header = headerAt("wheels0", t_ns, seq);
  s.left_ticks = 4'000'000'000LL + static_cast<std::int64_t>(seq) * 37;  // past 2^31
  s.right_ticks = -static_cast<std::int64_t>(seq) * 41;
  s.left_ticks_per_s = 1850.0 + 0.1 * static_cast<double>(seq);
  s.right_ticks_per_s = -2050.3;
  return s;
}

void expectSameHeader(const SampleHeader& a, const SampleHeader& b) {
  EXPECT_EQ(toNanos(a.sample_time), toNanos(b.sample_time));
  EXPECT_EQ(a.device_time_ns, b.device_time_ns);
  EXPECT_EQ(a.sequence, b.sequence);
  EXPECT_EQ(a.error_count, b.error_count);
  EXPECT_EQ(a.drop_count, b.drop_count);
  EXPECT_EQ(a.device.view(), b.device.view());
}

bool sameBits(const void* a, const void* b, std::size_t n) {
  return std::memcmp(a, b, n) == 0;
}

RecordingHeader simulatedHeader() {
  RecordingHeader h;
  h.clock_offset_ns = kSimulatedEpochNs;
  h.simulated = true;
  h.description = "unit test";
  return h;
}

TEST(BagFile, EverySensorClassRoundTripsBitExactly) {
  TempBag bag("roundtrip");
  std::mt19937_64 rng(7);
  std::vector<LaserScan> scans;
  std::vector<ImuSample> imus;
  std::vector<WheelEncoderSample> wheels;
  std::vector<std::vector<std::byte>> rgb, y16;
  FrameRef visual, thermal;
  visual.width = 64;
  visual.height = 48;
  visual.format = PixelFormat::kRgb8;
  visual.stride_bytes = 64 * 3;
  thermal.width = 16;
  thermal.height = 12;
  thermal.format = PixelFormat::kY16;
  thermal.stride_bytes = 16 * 2;
  {
    auto writer = BagWriter::create(bag.path(), simulatedHeader(), BagCompression::kLz4);
    ASSERT_TRUE(writer) << writer.error().message;
    for (std::uint64_t i = 0; i < 12; ++i) {
      const auto t = static_cast<std::int64_t>(i) * 25'000'000;  // from sim time 0
      scans.push_back(makeScan(t, i, rng));
      imus.push_back(makeImu(t + 1, i, rng));
      wheels.push_back(makeWheels(t + 2, i));
      ASSERT_TRUE((*writer)->write(scans.back()));
      ASSERT_TRUE((*writer)->write(imus.back()));
      ASSERT_TRUE((*writer)->write(wheels.back(), 4096));
      std::vector<std::byte> px(static_cast<std::size_t>(visual.stride_bytes * visual.height));
      for (auto& p : px) p = static_cast<std::byte>(rng());
      rgb.push_back(px);
      visual.header = headerAt("camera0", t + 3, i);
      visual.exposure_s = 0.004F + 0.001F * static_cast<float>(i);
      ASSERT_TRUE((*writer)->write(visual, px.data()));
      std::vector<std::byte> tx(static_cast<std::size_t>(thermal.stride_bytes * thermal.height));
      for (auto& p : tx) p = static_cast<std::byte>(rng());
      y16.push_back(tx);
      thermal.header = headerAt("thermal0", t + 4, i);
      thermal.telemetry_frame_counter = 4'000'000'000U + static_cast<std::uint32_t>(i);
      ASSERT_TRUE((*writer)->write(thermal, tx.data()));
    }
    EXPECT_EQ((*writer)->samplesWritten(), 60U);
    ASSERT_TRUE((*writer)->close());
  }

  auto summary = summarizeBag(bag.path());
  ASSERT_TRUE(summary) << summary.error().message;
  ASSERT_TRUE(summary->recording.has_value());
  EXPECT_TRUE(summary->recording->simulated);
  EXPECT_EQ(summary->recording->description, "unit test");
  EXPECT_EQ(summary->replay_offset_ns, kSimulatedEpochNs);

  auto open = [&](SensorClass c, const char* id) {
    BagReader::Selection s;
    s.sensor = c;
    s.device_id = id;
    auto r = BagReader::open(bag.path(), s);
    EXPECT_TRUE(r) << (r ? "" : r.error().message);
    return r ? std::move(*r) : nullptr;
  };
  auto laser = open(SensorClass::kLaser, "laser0");
  ASSERT_NE(laser, nullptr);
  EXPECT_EQ(laser->topic(), "/laser0/scan");
  for (const auto& want : scans) {
    LaserScan got;
    auto ok = laser->next(got);
    ASSERT_TRUE(ok && *ok);
    expectSameHeader(got.header, want.header);
    EXPECT_EQ(got.beam_count, want.beam_count);
    EXPECT_TRUE(sameBits(&got.angle_min_rad, &want.angle_min_rad, sizeof(float)));
    EXPECT_TRUE(sameBits(&got.angle_increment_rad, &want.angle_increment_rad, sizeof(float)));
    EXPECT_TRUE(sameBits(&got.time_increment_s, &want.time_increment_s, sizeof(float)));
    EXPECT_EQ(got.range_max_m, want.range_max_m);
    EXPECT_TRUE(sameBits(got.ranges.data(), want.ranges.data(), sizeof(got.ranges)));
    EXPECT_TRUE(sameBits(got.intensities.data(), want.intensities.data(), sizeof(got.intensities)));
  }
  LaserScan extra;
  auto end = laser->next(extra);
  ASSERT_TRUE(end);
  EXPECT_FALSE(*end) << "twelve scans were written";

  auto imu = open(SensorClass::kImu, "imu0");
  ASSERT_NE(imu, nullptr);
  for (const auto& want : imus) {
    ImuSample got;
    auto ok = imu->next(got);
    ASSERT_TRUE(ok && *ok);
    expectSameHeader(got.header, want.header);
    EXPECT_EQ(got.has_orientation, want.has_orientation);
    EXPECT_EQ(got.has_magnetic_field, want.has_magnetic_field);
    EXPECT_TRUE(sameBits(got.orientation_wxyz.data(), want.orientation_wxyz.data(), sizeof(got.orientation_wxyz)));
    EXPECT_TRUE(sameBits(got.angular_velocity_rad_s.data(), want.angular_velocity_rad_s.data(), 3 * sizeof(double)));
    EXPECT_TRUE(sameBits(got.linear_acceleration_m_s2.data(), want.linear_acceleration_m_s2.data(), 24));
    EXPECT_TRUE(sameBits(got.magnetic_field_ut.data(), want.magnetic_field_ut.data(), 3 * sizeof(double)))
        << "the field in uT must come back exactly, not through tesla";
  }

  auto wheel = open(SensorClass::kWheelEncoders, "wheels0");
  ASSERT_NE(wheel, nullptr);
  for (const auto& want : wheels) {
    WheelEncoderSample got;
    auto ok = wheel->next(got);
    ASSERT_TRUE(ok && *ok);
    expectSameHeader(got.header, want.header);
    EXPECT_EQ(got.left_ticks, want.left_ticks);
    EXPECT_EQ(got.right_ticks, want.right_ticks);
    EXPECT_EQ(got.left_ticks_per_s, want.left_ticks_per_s);
    EXPECT_EQ(got.right_ticks_per_s, want.right_ticks_per_s);
  }

  auto camera = open(SensorClass::kVisualCamera, "camera0");
  auto thermo = open(SensorClass::kThermalCamera, "thermal0");
  ASSERT_NE(camera, nullptr);
  ASSERT_NE(thermo, nullptr);
  std::vector<std::byte> px;
  for (std::size_t i = 0; i < rgb.size(); ++i) {
    FrameRef got;
    auto ok = camera->next(got, px);
    ASSERT_TRUE(ok && *ok);
    EXPECT_EQ(got.width, 64);
    EXPECT_EQ(got.format, PixelFormat::kRgb8);
    EXPECT_EQ(px, rgb[i]);
    EXPECT_EQ(got.exposure_s, 0.004F + 0.001F * static_cast<float>(i));
    ok = thermo->next(got, px);
    ASSERT_TRUE(ok && *ok);
    EXPECT_EQ(got.format, PixelFormat::kY16);
    EXPECT_EQ(px, y16[i]);
    EXPECT_EQ(got.telemetry_frame_counter, 4'000'000'000U + i);
  }
}

TEST(BagFile, ReadsThePublicHokuyoBag) {
  const std::string path = usard::testing::sourcePath("../shared/data/rosbag/laser_scan_matcher_demo.bag").string();
  BagReader::Selection s;
  s.sensor = SensorClass::kLaser;
  s.device_id = "laser0";
  auto reader = BagReader::open(path, s);
  ASSERT_TRUE(reader) << reader.error().message;
  EXPECT_EQ((*reader)->topic(), "/scan") << "the bag's only LaserScan topic, found without configuration";
  EXPECT_FALSE((*reader)->summary().recording.has_value());
  LaserScan scan;
  std::size_t n = 0, no_return = 0;
  TimePoint last{};
  TimePoint first{};
  while (true) {
    auto ok = (*reader)->next(scan);
    ASSERT_TRUE(ok) << ok.error().message;
    if (!*ok) break;
    if (n == 0) first = scan.header.sample_time;
    if (n > 0) {
      EXPECT_GT(scan.header.sample_time, last) << "scan " << n;
    }
    last = scan.header.sample_time;
    EXPECT_EQ(scan.beam_count, 681U);
    for (std::uint32_t i = 0; i < scan.beam_count; ++i) {
      const float r = scan.ranges[i];
      EXPECT_TRUE(std::isinf(r) || (r >= scan.range_min_m && r <= scan.range_max_m));
      no_return += std::isinf(r) ? 1 : 0;
    }
    ++n;
  }
  EXPECT_EQ(n, 360U);
  EXPECT_GT(no_return, 0U) << "the Hokuyo's out-of-range beams become +inf";
  EXPECT_GT(toSeconds(first), 0.0) << "replay time starts before the first stamp";
  EXPECT_NEAR(toSeconds(last - first), 35.7, 0.5);
  // Other sensor classes find nothing to replay, and say so.
  s.sensor = SensorClass::kImu;
  auto imu = BagReader::open(path, s);
  ASSERT_TRUE(imu);
  EXPECT_TRUE((*imu)->topic().empty());
  EXPECT_NE((*imu)->note().find("no sensor_msgs/Imu topic"), std::string::npos) << (*imu)->note();
  ImuSample sample;
  auto none = (*imu)->next(sample);
  ASSERT_TRUE(none);
  EXPECT_FALSE(*none);
}

void writeScans(const std::string& path, int count, BagCompression compression, std::vector<LaserScan>* out) {
  std::mt19937_64 rng(11);
  auto writer = BagWriter::create(path, simulatedHeader(), compression);
  ASSERT_TRUE(writer) << writer.error().message;
  for (int i = 0; i < count; ++i) {
    LaserScan s = makeScan(i * 25'000'000LL, static_cast<std::uint64_t>(i), rng);
    ASSERT_TRUE((*writer)->write(s));
    if (out != nullptr) out->push_back(s);
  }
  ASSERT_TRUE((*writer)->close());
}

TEST(BagFile, BadFilesGiveClearErrors) {
  BagReader::Selection s;
  s.sensor = SensorClass::kLaser;
  s.device_id = "laser0";
  auto missing = BagReader::open("/nonexistent/usard.bag", s);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, Error::Code::kUnavailable);
  EXPECT_NE(missing.error().message.find("/nonexistent/usard.bag"), std::string::npos);

  TempBag garbage("garbage");
  {
    std::ofstream f(garbage.path(), std::ios::binary);
    f << "this is not a bag\n";
  }
  auto not_bag = BagReader::open(garbage.path(), s);
  ASSERT_FALSE(not_bag);
  EXPECT_NE(not_bag.error().message.find("not a readable ROS1 bag"), std::string::npos) << not_bag.error().message;

  // A recording cut short (the daemon was killed): no index at the end.
  TempBag full("full"), cut("cut");
  writeScans(full.path(), 200, BagCompression::kLz4, nullptr);
  const auto size = fs::file_size(full.path());
  fs::copy_file(full.path(), cut.path(), fs::copy_options::overwrite_existing);
  fs::resize_file(cut.path(), size / 2);
  auto truncated = BagReader::open(cut.path(), s);
  ASSERT_FALSE(truncated);
  EXPECT_NE(truncated.error().message.find("rosbag reindex"), std::string::npos) << truncated.error().message;

  // A recorder that died without closing its bag (no destructor ran).
  TempBag crashed("crashed");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    std::mt19937_64 rng(5);
    auto writer = BagWriter::create(crashed.path(), simulatedHeader(), BagCompression::kNone);
    if (!writer) ::_exit(2);
    for (int i = 0; i < 200; ++i) {
      if (!(*writer)->write(makeScan(i * 25'000'000LL, static_cast<std::uint64_t>(i), rng))) ::_exit(3);
    }
    ::_exit(0);
  }
  int wstatus = 0;
  ASSERT_EQ(::waitpid(child, &wstatus, 0), child);
  ASSERT_TRUE(WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0);
  auto unindexed = BagReader::open(crashed.path(), s);
  ASSERT_FALSE(unindexed);
  EXPECT_NE(unindexed.error().message.find("rosbag reindex"), std::string::npos) << unindexed.error().message;

  // A configured topic must exist, with the class's type.
  s.topic = "/front_laser/scan";
  auto wrong = BagReader::open(full.path(), s);
  ASSERT_FALSE(wrong);
  EXPECT_EQ(wrong.error().code, Error::Code::kConfig);
  s.topic = "/laser0/sample_info";
  auto wrong_type = BagReader::open(full.path(), s);
  ASSERT_FALSE(wrong_type);
  EXPECT_NE(wrong_type.error().message.find("not sensor_msgs/LaserScan"), std::string::npos);
}

TEST(BagFile, ACorruptChunkStopsTheReplayAndKeepsWhatCameBefore) {
  TempBag bag("corrupt");
  std::vector<LaserScan> written;
  writeScans(bag.path(), 400, BagCompression::kLz4, &written);
  const auto size = fs::file_size(bag.path());
  {
    std::fstream f(bag.path(), std::ios::in | std::ios::out | std::ios::binary);
    f.seekp(static_cast<std::streamoff>(size / 2));
    const std::string junk(4096, '\xff');
    f.write(junk.data(), static_cast<std::streamsize>(junk.size()));
  }
  BagReader::Selection s;
  s.sensor = SensorClass::kLaser;
  s.device_id = "laser0";
  auto reader = BagReader::open(bag.path(), s);
  ASSERT_TRUE(reader) << "the index at the end is intact: " << reader.error().message;
  std::size_t good = 0;
  bool failed = false;
  LaserScan scan;
  while (true) {
    auto ok = (*reader)->next(scan);
    if (!ok) {
      failed = true;
      EXPECT_NE(ok.error().message.find("/laser0/scan"), std::string::npos) << ok.error().message;
      break;
    }
    if (!*ok) break;
    ASSERT_LT(good, written.size());
    EXPECT_TRUE(sameBits(scan.ranges.data(), written[good].ranges.data(), sizeof(scan.ranges)))
        << "scan " << good << " came back different instead of failing";
    ++good;
  }
  EXPECT_TRUE(failed) << "4 KiB of junk in the middle of the file went unnoticed";
  EXPECT_GT(good, 100U) << "the scans before the damage replay";
  EXPECT_LT(good, written.size());
}

/// Offsets of `needle` in the file's bytes.
std::vector<std::size_t> offsetsOf(const std::string& bytes, std::string_view needle) {
  std::vector<std::size_t> out;
  for (auto at = bytes.find(needle); at != std::string::npos; at = bytes.find(needle, at + 1)) out.push_back(at);
  return out;
}

std::string fileBytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void writeFileBytes(const std::string& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// roscpp sizes an array from its length field before it finds the data
// short: a corrupt length must be an error, not gigabytes allocated.
TEST(BagFile, AMessageWhoseArrayLengthOverrunsItIsAnErrorAndWhatCameBeforeReplays) {
  TempBag bag("overrun");
  {
    auto writer = BagWriter::create(bag.path(), simulatedHeader(), BagCompression::kNone);
    ASSERT_TRUE(writer) << writer.error().message;
    for (int i = 0; i < 20; ++i) {
      ASSERT_TRUE((*writer)->write(makeWheels(i * 10'000'000LL, static_cast<std::uint64_t>(i)), 4096));
    }
    ASSERT_TRUE((*writer)->close());
  }
  std::string bytes = fileBytes(bag.path());
  // Each message's name[] ends with "right_wheel"; position[]'s count follows.
  const auto names = offsetsOf(bytes, "right_wheel");
  ASSERT_EQ(names.size(), 20U);
  const std::size_t count_at = names[10] + std::strlen("right_wheel");
  ASSERT_EQ(bytes.substr(count_at, 4), std::string("\x02\x00\x00\x00", 4));
  bytes.replace(count_at, 4, std::string("\x00\x00\x00\x10", 4));  // 2^28 doubles: 2 GiB
  writeFileBytes(bag.path(), bytes);

  BagReader::Selection s;
  s.sensor = SensorClass::kWheelEncoders;
  s.device_id = "wheels0";
  auto reader = BagReader::open(bag.path(), s);
  ASSERT_TRUE(reader) << reader.error().message;
  WheelEncoderSample wheels;
  std::size_t good = 0;
  while (true) {
    auto ok = (*reader)->next(wheels);
    if (!ok) {
      EXPECT_EQ(ok.error().code, Error::Code::kProtocol);
      EXPECT_NE(ok.error().message.find("position needs 2147483648 bytes"), std::string::npos) << ok.error().message;
      EXPECT_NE(ok.error().message.find("/wheels0/joint_states message 10"), std::string::npos) << ok.error().message;
      break;
    }
    ASSERT_TRUE(*ok) << "the corrupt message was read as the end of the bag";
    EXPECT_EQ(wheels.left_ticks, makeWheels(0, good).left_ticks);
    ++good;
  }
  EXPECT_EQ(good, 10U);
}

// rosbag allocates a compressed chunk's stated size before inflating it.
TEST(BagFile, ACompressedChunkThatStatesGigabytesIsRefusedAtOpen) {
  TempBag bag("chunk-size");
  writeScans(bag.path(), 20, BagCompression::kLz4, nullptr);
  std::string bytes = fileBytes(bag.path());
  const auto chunks = offsetsOf(bytes, "compression=lz4");
  ASSERT_FALSE(chunks.empty());
  const auto size_field = bytes.find("size=", chunks[0]);
  ASSERT_NE(size_field, std::string::npos);
  bytes.replace(size_field + 5, 4, std::string("\xf0\xff\xff\xff", 4));
  writeFileBytes(bag.path(), bytes);
  BagReader::Selection s;
  s.sensor = SensorClass::kLaser;
  s.device_id = "laser0";
  auto reader = BagReader::open(bag.path(), s);
  ASSERT_FALSE(reader);
  EXPECT_EQ(reader.error().code, Error::Code::kProtocol);
  EXPECT_NE(reader.error().message.find("4294967280 bytes uncompressed"), std::string::npos) << reader.error().message;
  EXPECT_FALSE(summarizeBag(bag.path()));
}

TEST(BagFile, DiffFindsTheFirstDifferentSample) {
  TempBag a("diff-a"), b("diff-b"), c("diff-c");
  std::vector<LaserScan> scans;
  writeScans(a.path(), 20, BagCompression::kNone, &scans);
  writeScans(b.path(), 20, BagCompression::kLz4, nullptr);
  auto same = diffBags(a.path(), b.path());
  ASSERT_TRUE(same) << same.error().message;
  EXPECT_TRUE(same->empty()) << "compression is not content: " << (same->empty() ? "" : same->front());
  {
    auto writer = BagWriter::create(c.path(), simulatedHeader(), BagCompression::kNone);
    ASSERT_TRUE(writer);
    for (std::size_t i = 0; i < scans.size(); ++i) {
      LaserScan s = scans[i];
      if (i == 13) s.ranges[500] = std::nextafter(s.ranges[500], 100.0F);  // one ulp
      ASSERT_TRUE((*writer)->write(s));
    }
  }
  auto differ = diffBags(a.path(), c.path());
  ASSERT_TRUE(differ);
  ASSERT_EQ(differ->size(), 1U);
  EXPECT_EQ(differ->front(), "/laser0/scan: message 13 differs");
}

}  // namespace
}  // namespace usard::hal::replay
