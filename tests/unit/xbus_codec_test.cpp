#include "usard/drivers/xsens/xbus_codec.hpp"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace usard::drivers::xsens {
namespace {

using Bytes = std::vector<std::uint8_t>;

struct Seen {
  std::uint8_t mid;
  Bytes payload;
};

std::vector<Seen> frame(XbusFramer& framer, const Bytes& bytes, std::size_t chunk = 0) {
  std::vector<Seen> out;
  const auto on = [&](const XbusFramer::Message& m) {
    out.push_back({m.mid, Bytes(m.payload.begin(), m.payload.end())});
  };
  if (chunk == 0) {
    framer.feed(bytes, on);
  } else {
    for (std::size_t at = 0; at < bytes.size(); at += chunk)
      framer.feed(std::span<const std::uint8_t>(bytes).subspan(at, std::min(chunk, bytes.size() - at)), on);
  }
  return out;
}

TEST(XbusCodec, EncodesThePublishedCommandVectors) {
  EXPECT_EQ(encodeMessage(mid::kGoToConfig), (Bytes{0xFA, 0xFF, 0x30, 0x00, 0xD1}));
  EXPECT_EQ(encodeMessage(mid::kGoToConfigAck), (Bytes{0xFA, 0xFF, 0x31, 0x00, 0xD0}));
  EXPECT_EQ(encodeMessage(mid::kGoToMeasurement), (Bytes{0xFA, 0xFF, 0x10, 0x00, 0xF1}));
  EXPECT_EQ(encodeMessage(mid::kReqDid), (Bytes{0xFA, 0xFF, 0x00, 0x00, 0x01}));
  EXPECT_EQ(encodeMessage(mid::kError, Bytes{0x04}), (Bytes{0xFA, 0xFF, 0x42, 0x01, 0x04, 0xBA}));
  const std::pair<std::uint16_t, std::uint16_t> outputs[] = {
      {0x1020, 0xFFFF}, {0x1060, 0xFFFF}, {0x2030, 100}, {0x4020, 100}, {0x8020, 100}, {0xC020, 100}, {0xE020, 0xFFFF}};
  EXPECT_EQ(encodeMessage(mid::kSetOutputConfiguration, outputConfiguration(outputs)),
            (Bytes{0xFA, 0xFF, 0xC0, 0x1C, 0x10, 0x20, 0xFF, 0xFF, 0x10, 0x60, 0xFF, 0xFF, 0x20, 0x30, 0x00, 0x64, 0x40,
                   0x20, 0x00, 0x64, 0x80, 0x20, 0x00, 0x64, 0xC0, 0x20, 0x00, 0x64, 0xE0, 0x20, 0xFF, 0xFF, 0xCB}));
  EXPECT_EQ(describeError(0x29).substr(0, 9), "more data");
}

const Bytes kEulerCapture{0xFA, 0xFF, 0x36, 0x16, 0x10, 0x60, 0x04, 0x09, 0x3A, 0x7C, 0xB7, 0x20, 0x30, 0x0C,
                          0xBF, 0x49, 0x1A, 0x52, 0xBE, 0xC3, 0x6A, 0x10, 0xC3, 0x2E, 0xE2, 0xEF, 0x3E};
const Bytes kImuCapture{0xFA, 0xFF, 0x36, 0x31, 0x10, 0x20, 0x02, 0xDF, 0xC5, 0x10, 0x60, 0x04, 0x00, 0x45,
                        0x9D, 0xA0, 0x40, 0x20, 0x0C, 0xBE, 0xDC, 0x9A, 0xFA, 0x3F, 0x54, 0x9F, 0x37, 0x41,
                        0x1C, 0xBB, 0x70, 0x80, 0x20, 0x0C, 0xBB, 0xAA, 0x5C, 0x80, 0x3B, 0x8C, 0x55, 0x01,
                        0xBB, 0x81, 0x33, 0x00, 0xE0, 0x20, 0x04, 0x00, 0x00, 0x00, 0x81, 0x45};

TEST(XbusCodec, DecodesRealMtData2Captures) {
  XbusFramer framer;
  auto seen = frame(framer, kEulerCapture);
  ASSERT_EQ(seen.size(), 1U);
  EXPECT_EQ(seen[0].mid, mid::kMtData2);
  MtData2 data;
  ASSERT_FALSE(parseMtData2(seen[0].payload, data).has_value());
  EXPECT_EQ(data.sample_time_fine, 154'827'959U);
  ASSERT_TRUE(data.euler_deg.has_value());
  EXPECT_NEAR((*data.euler_deg)[0], -0.786, 1e-3);
  EXPECT_NEAR((*data.euler_deg)[1], -0.382, 1e-3);
  EXPECT_NEAR((*data.euler_deg)[2], -174.886, 1e-3);

  seen = frame(framer, kImuCapture);
  ASSERT_EQ(seen.size(), 1U);
  ASSERT_FALSE(parseMtData2(seen[0].payload, data).has_value());
  EXPECT_EQ(data.packet_counter, 57285U);
  EXPECT_EQ(data.sample_time_fine, 4'562'336U);
  ASSERT_TRUE(data.acceleration_m_s2.has_value());
  EXPECT_NEAR((*data.acceleration_m_s2)[0], -0.431, 1e-3);
  EXPECT_NEAR((*data.acceleration_m_s2)[1], 0.831, 1e-3);
  EXPECT_NEAR((*data.acceleration_m_s2)[2], 9.796, 1e-3);
  ASSERT_TRUE(data.rate_of_turn_rad_s.has_value());
  EXPECT_LT(std::abs((*data.rate_of_turn_rad_s)[0]), 0.01);
  EXPECT_EQ(data.status_word, 0x81U);
  EXPECT_EQ(data.frame, CoordinateFrame::kEnu);
  EXPECT_EQ(data.unknown_items, 0U);
}

TEST(XbusCodec, AllFourPrecisionsAndTheFrameBitsRoundTrip) {
  const double v[3] = {-1.25, 0.000123, 1234.5};
  for (std::uint16_t precision = 0; precision < 4; ++precision) {
    for (const std::uint16_t frame_bits : {std::uint16_t{0x0}, std::uint16_t{0x4}, std::uint16_t{0x8}}) {
      Bytes payload;
      appendItem(payload, static_cast<std::uint16_t>(xdi::kAcceleration | frame_bits | precision), v);
      MtData2 data;
      ASSERT_FALSE(parseMtData2(payload, data).has_value()) << precision;
      ASSERT_TRUE(data.acceleration_m_s2.has_value());
      const double tolerance = precision == 0 ? 1e-4 : precision == 1 ? 2e-6 : 1e-9;
      for (int i = 0; i < 3; ++i) EXPECT_NEAR((*data.acceleration_m_s2)[i], v[i], tolerance) << precision;
      EXPECT_EQ(static_cast<int>(data.frame), frame_bits >> 2);
    }
  }
}

TEST(XbusCodec, UnknownItemsAreSkippedAndBadSizesRejected) {
  Bytes payload;
  appendItemU16(payload, xdi::kPacketCounter, 7);
  const double nine[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  appendItem(payload, 0x2020, nine);                           // rotation matrix: not used, skipped
  payload.insert(payload.end(), {0x70, 0x10, 0x03, 1, 2, 3});  // a group newer firmware might add
  appendItemU32(payload, xdi::kSampleTimeFine, 99);
  MtData2 data;
  ASSERT_FALSE(parseMtData2(payload, data).has_value());
  EXPECT_EQ(data.packet_counter, 7U);
  EXPECT_EQ(data.sample_time_fine, 99U);
  EXPECT_EQ(data.unknown_items, 2U);

  const Bytes truncated{0x10, 0x60, 0x04, 0x00, 0x01};
  EXPECT_EQ(parseMtData2(truncated, data), MtData2Error::kTruncatedItem);
  const Bytes wrong{0x40, 0x20, 0x05, 0, 0, 0, 0, 0};
  EXPECT_EQ(parseMtData2(wrong, data), MtData2Error::kBadItemSize);
}

TEST(XbusCodec, ExtendedLengthFalsePreamblesGarbageAndSplitsResynchronise) {
  Bytes big(300);
  for (std::size_t i = 0; i < big.size(); ++i) big[i] = static_cast<std::uint8_t>(i == 10 ? 0xFA : i);
  const Bytes extended = encodeMessage(mid::kMtData2, big);
  EXPECT_EQ(extended[3], 0xFF);
  EXPECT_EQ(extended[4], 0x01);
  EXPECT_EQ(extended[5], 0x2C);

  Bytes damaged = kEulerCapture;
  damaged[10] ^= 0x01;
  Bytes stream{0x00, 0xFA, 0x13, 0xFA, 0xFF};  // garbage and a false preamble
  for (const Bytes* b : std::initializer_list<const Bytes*>{&kImuCapture, &damaged, &extended, &kEulerCapture})
    stream.insert(stream.end(), b->begin(), b->end());

  XbusFramer whole;
  const auto all = frame(whole, stream);
  ASSERT_EQ(all.size(), 3U);
  EXPECT_EQ(all[0].payload.size(), 0x31U);
  EXPECT_EQ(all[1].payload, big);
  EXPECT_EQ(all[2].payload.size(), 0x16U);
  EXPECT_GE(whole.badChecksums(), 1U);
  EXPECT_GT(whole.garbageBytes(), 0U);
  for (std::size_t chunk : {1U, 2U, 3U, 7U, 64U}) {
    XbusFramer split;
    const auto parts = frame(split, stream, chunk);
    ASSERT_EQ(parts.size(), 3U) << chunk;
    EXPECT_EQ(parts[1].payload, big) << chunk;
  }
}

}  // namespace
}  // namespace usard::drivers::xsens
