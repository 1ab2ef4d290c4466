#include "usard/drivers/hokuyo/scip_codec.hpp"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

namespace usard::drivers::hokuyo {
namespace {

std::span<const std::uint8_t> bytesOf(const std::string& s) {
  return {reinterpret_cast<const std::uint8_t*>(s.data()), s.size()};
}

// Collects what the assembler makes of a byte stream, decoded while the
// block is alive.
struct Collected {
  std::vector<std::string> echoes;
  std::vector<std::string> statuses;
  std::vector<std::optional<ReplyError>> errors;
  std::vector<std::vector<std::string>> data;
};

void feedAll(ReplyAssembler& assembler, std::span<const std::uint8_t> bytes, Collected& out) {
  ScipReply reply;
  assembler.feed(bytes, [&](const ReplyAssembler::Block& block) {
    out.errors.push_back(parseReply(block, reply));
    out.echoes.emplace_back(reply.echo);
    out.statuses.emplace_back(reply.has_status ? std::string(reply.status.view()) : std::string());
    std::vector<std::string> lines;
    for (const auto d : reply.data) lines.emplace_back(d);
    out.data.push_back(lines);
  });
}

TEST(ScipCodec, SumCharactersMatchThePublishedVectors) {
  EXPECT_EQ(scipSum("00"), 'P');
  EXPECT_EQ(scipSum("99"), 'b');
  EXPECT_EQ(scipSum("01"), 'Q');
  EXPECT_EQ(scipSum("02"), 'R');
  EXPECT_EQ(scipSum("0E"), 'e');
  EXPECT_EQ(scipSum("0L"), 'l');
  EXPECT_EQ(scipSum("10"), 'Q');
}

TEST(ScipCodec, DecodesTheTwoThreeAndFourCharacterEncodings) {
  EXPECT_EQ(decodeScip("CB"), 1234U);
  EXPECT_EQ(decodeScip("1Dh"), 5432U);
  EXPECT_EQ(decodeScip("m2@0"), 16'000'000U);
  EXPECT_EQ(encodeScip(1234, 2), "CB");
  EXPECT_EQ(encodeScip(5432, 3), "1Dh");
  EXPECT_EQ(encodeScip(16'000'000, 4), "m2@0");
  EXPECT_FALSE(decodeScip("1 h").has_value());  // below '0'
  EXPECT_FALSE(decodeScip("p").has_value());    // above 'o'
  EXPECT_FALSE(decodeScip("").has_value());
  for (std::uint32_t v : {0U, 1U, 4095U, 262'143U, 16'777'215U}) EXPECT_EQ(decodeScip(encodeScip(v, 4)), v);
}

TEST(ScipCodec, KeyValueLinesAcceptTheSumWithAndWithoutTheSemicolon) {
  // Published PP/VV lines: the sum covers "KEY:value".
  const std::string pp = "PP\n00P\nDMIN:20;4\nAMAX:725;o\nSCAN:600;e\nVEND:Hokuyo Automatic Co.,Ltd.;[\n\n";
  ReplyAssembler assembler;
  std::vector<KeyValue> kv;
  assembler.feed(bytesOf(pp), [&](const ReplyAssembler::Block& block) {
    ScipReply reply;
    ASSERT_FALSE(parseReply(block, reply).has_value());
    kv = parseKeyValues(reply);
  });
  ASSERT_EQ(kv.size(), 4U);
  EXPECT_EQ(kv[0].key, "DMIN");
  EXPECT_EQ(kv[0].value, "20");
  EXPECT_EQ(kv[3].value, "Hokuyo Automatic Co.,Ltd.");
  for (const auto& e : kv) EXPECT_TRUE(e.sum_ok) << e.key;

  // Firmware that sums "KEY:value;" is accepted; a wrong sum is read but flagged.
  const std::string with_semicolon = "SERI:H1234567;";
  const std::string vv = "VV\n00P\n" + with_semicolon + scipSum(with_semicolon) + "\nPROT:SCIP 2.0;!\n\n";
  assembler.feed(bytesOf(vv), [&](const ReplyAssembler::Block& block) {
    ScipReply reply;
    ASSERT_FALSE(parseReply(block, reply).has_value());
    kv = parseKeyValues(reply);
  });
  ASSERT_EQ(kv.size(), 2U);
  EXPECT_TRUE(kv[0].sum_ok);
  EXPECT_EQ(kv[1].value, "SCIP 2.0");
  EXPECT_FALSE(kv[1].sum_ok);

  // A sum character that is itself ';' does not end the value early.
  ASSERT_EQ(scipSum("SERI:H0000042"), ';');
  assembler.feed(bytesOf("VV\n00P\nSERI:H0000042;;\n\n"), [&](const ReplyAssembler::Block& block) {
    ScipReply reply;
    ASSERT_FALSE(parseReply(block, reply).has_value());
    kv = parseKeyValues(reply);
  });
  ASSERT_EQ(kv.size(), 1U);
  EXPECT_EQ(kv[0].value, "H0000042");
  EXPECT_TRUE(kv[0].sum_ok);
}

TEST(ScipCodec, ParametersOfAnUrg04lxAndTheirFaults) {
  std::vector<KeyValue> kv{{"MODL", "URG-04LX(Hokuyo Automatic Co.,Ltd.)", true},
                           {"DMIN", "20", true},
                           {"DMAX", "5600", true},
                           {"ARES", "1024", true},
                           {"AMIN", "44", true},
                           {"AMAX", "725", true},
                           {"AFRT", "384", true},
                           {"SCAN", "600", true}};
  std::string why;
  const auto p = parseParameters(kv, &why);
  ASSERT_TRUE(p.has_value()) << why;
  EXPECT_EQ(p->last_step, 725U);
  EXPECT_DOUBLE_EQ(p->scanPeriodS(), 0.1);
  EXPECT_NEAR(p->stepAngleRad(), 2 * 3.14159265358979 / 1024, 1e-12);
  EXPECT_FALSE(isReturn(19, *p));  // URG in-data error code
  EXPECT_TRUE(isReturn(20, *p));
  EXPECT_FALSE(isReturn(5601, *p));

  kv[4].value = "x44";
  EXPECT_FALSE(parseParameters(kv, &why).has_value());
  EXPECT_NE(why.find("AMIN"), std::string::npos) << why;
  kv.erase(kv.begin() + 4);
  EXPECT_FALSE(parseParameters(kv, &why).has_value());
  EXPECT_NE(why.find("lacks AMIN"), std::string::npos) << why;
}

TEST(ScipCodec, IiTimeIsHexOnSomeFirmwareAndScipOnOthers) {
  EXPECT_EQ(parseIiTime("00FA3C"), 0xFA3CU);
  EXPECT_EQ(parseIiTime("m2@0"), 16'000'000U);
  EXPECT_FALSE(parseIiTime("12345").has_value());
  EXPECT_FALSE(parseIiTime("zzzzzz").has_value());
}

TEST(ScipCodec, StatusesAreDescribedPerCommand) {
  const auto status = [](const char* s) { return ScipStatus{{s[0], s[1]}}; };
  EXPECT_EQ(describeStatus("MD", status("10")), "the laser is off (send BM)");
  EXPECT_EQ(describeStatus("MD", status("04")), "end step is out of range");
  EXPECT_NE(describeStatus("MD", status("55")).find("hardware trouble"), std::string::npos);
  EXPECT_NE(describeStatus("MD", status("30")).find("verify an error"), std::string::npos);
  EXPECT_NE(describeStatus("MD", status("98")).find("resumed"), std::string::npos);
  EXPECT_TRUE(isHardwareFault(status("50")));
  EXPECT_FALSE(isHardwareFault(status("99")));
  EXPECT_FALSE(isHardwareFault(status("0E")));
  EXPECT_EQ(describeStatus("BM", status("01")), "the laser is malfunctioning");
  EXPECT_EQ(describeStatus("TM1", status("04")), "time requested outside time-adjust mode");
  EXPECT_NE(describeStatus("QT", status("0I")).find("firmware-update"), std::string::npos);
  EXPECT_EQ(describeStatus("XX", status("0E")), "the sensor does not know this command");
  EXPECT_EQ(status("0E").number(), -1);
  EXPECT_EQ(status("55").number(), 55);
}

std::vector<std::uint32_t> rampOfRanges(std::size_t n) {
  std::vector<std::uint32_t> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<std::uint32_t>((i * 37 + 20) % 30'000);
  return v;
}

std::string mdScanReply(const std::vector<std::uint32_t>& ranges, std::uint32_t stamp, const char* code = "MD",
                        int width = 3) {
  return encodeReply(std::string(code) + "0000108001000", "99", encodeScanData(stamp, ranges, width));
}

ScanData decodeOne(const std::string& bytes, const ScanEncoding& encoding) {
  ReplyAssembler assembler;
  ScanData scan;
  int blocks = 0;
  assembler.feed(bytesOf(bytes), [&](const ReplyAssembler::Block& block) {
    ++blocks;
    ScipReply reply;
    EXPECT_FALSE(parseReply(block, reply).has_value());
    EXPECT_FALSE(decodeScan(reply, encoding, 2000, scan).has_value());
  });
  EXPECT_EQ(blocks, 1);
  return scan;
}

TEST(ScipCodec, AScanOf1081StepsWithValuesAcrossLineBreaksDecodes) {
  const auto ranges = rampOfRanges(1081);
  const std::string bytes = mdScanReply(ranges, 16'777'200);
  // 1081 * 3 characters in 64-character lines: 51 lines, values straddle.
  EXPECT_EQ(std::count(bytes.begin(), bytes.end(), '\n'), 2 + 1 + 51 + 1);
  const ScanData scan = decodeOne(bytes, *encodingOf("MD"));
  EXPECT_EQ(scan.timestamp_ms, 16'777'200U);
  EXPECT_EQ(scan.ranges_mm, ranges);
}

TEST(ScipCodec, TwoCharacterIntensityAndMultiEchoEncodings) {
  const auto ranges = std::vector<std::uint32_t>{1234, 4095, 20, 7};
  EXPECT_EQ(decodeOne(mdScanReply(ranges, 5, "MS", 2), *encodingOf("MS")).ranges_mm, ranges);

  // ME: range then intensity per step.
  const std::vector<std::uint32_t> interleaved{1000, 300, 2000, 400, 3000, 500};
  const ScanData me = decodeOne(mdScanReply(interleaved, 9, "ME"), *encodingOf("ME"));
  EXPECT_EQ(me.ranges_mm, (std::vector<std::uint32_t>{1000, 2000, 3000}));
  EXPECT_EQ(me.intensities, (std::vector<std::uint32_t>{300, 400, 500}));

  // HD: a step's extra echoes follow it prefixed with '&'; the first is kept.
  const std::string data = encodeScip(1000, 3) + "&" + encodeScip(1500, 3) + encodeScip(2000, 3) + "&" +
                           encodeScip(2500, 3) + "&" + encodeScip(2600, 3) + encodeScip(3000, 3);
  const std::string hd = encodeReply("HD0000000201000", "99", {encodeScip(77, 4), data});
  EXPECT_EQ(decodeOne(hd, *encodingOf("HD")).ranges_mm, (std::vector<std::uint32_t>{1000, 2000, 3000}));

  EXPECT_FALSE(encodingOf("VV").has_value());
  EXPECT_FALSE(encodingOf("MX").has_value());
  EXPECT_EQ(encodingOf("GS")->chars_per_value, 2);
}

TEST(ScipCodec, MeasurementCommandLayout) {
  EXPECT_EQ(measurementCommand("MD", 44, 725, 1, 0, 0), "MD0044072501000\n");
  EXPECT_EQ(measurementCommand("ME", 0, 1080, 2, 1, 5, "u1"), "ME0000108002105;u1\n");
}

TEST(ScipCodec, RandomReadSplitsGiveTheSameReplies) {
  const auto ranges = rampOfRanges(1081);
  std::string stream = encodeReply("QT", "00") + encodeReply("MD0000108001000", "00");
  for (int k = 0; k < 5; ++k) stream += mdScanReply(ranges, 1000 + 25 * k);

  Collected whole;
  ReplyAssembler a;
  feedAll(a, bytesOf(stream), whole);
  ASSERT_EQ(whole.echoes.size(), 7U);

  std::mt19937 rng(3);
  for (int trial = 0; trial < 50; ++trial) {
    ReplyAssembler b;
    Collected split;
    std::size_t at = 0;
    while (at < stream.size()) {
      const std::size_t n = std::min<std::size_t>(stream.size() - at, 1 + rng() % (trial < 10 ? 2 : 200));
      feedAll(b, bytesOf(stream).subspan(at, n), split);
      at += n;
    }
    EXPECT_EQ(split.echoes, whole.echoes);
    EXPECT_EQ(split.data, whole.data);
  }
}

TEST(ScipCodec, GarbageBetweenAndInsideRepliesIsCountedAndTheStreamResynchronises) {
  const auto ranges = rampOfRanges(100);
  const std::string good = mdScanReply(ranges, 42);
  std::string corrupted = good;
  corrupted[40] = '\x07';                                   // a byte SCIP never sends
  std::string truncated = good.substr(0, good.size() / 2);  // unplugged mid-scan: no LF LF
  const std::string stream = std::string("\xff\x00\x13junk", 7) + "\n\n" + good + corrupted + truncated + "\n\n" + good;

  ReplyAssembler assembler;
  std::vector<std::string> outcomes;
  ScipReply reply;
  ScanData scan;
  assembler.feed(bytesOf(stream), [&](const ReplyAssembler::Block& block) {
    if (const auto e = parseReply(block, reply)) {
      outcomes.push_back(std::string(toString(*e)));
      return;
    }
    const auto error = decodeScan(reply, *encodingOf("MD"), 2000, scan);
    outcomes.push_back(error ? std::string(toString(*error)) : "scan of " + std::to_string(scan.ranges_mm.size()));
  });
  ASSERT_EQ(outcomes.size(), 5U);
  EXPECT_EQ(outcomes[0], std::string(toString(ReplyError::kCorrupt)));  // the junk
  EXPECT_EQ(outcomes[1], "scan of 100");
  EXPECT_EQ(outcomes[2], std::string(toString(ReplyError::kCorrupt)));
  EXPECT_EQ(outcomes[3], std::string(toString(ScanError::kBadDataSum)));  // the half scan
  EXPECT_EQ(outcomes[4], "scan of 100");
  EXPECT_EQ(assembler.garbageBytes(), 4U);
  EXPECT_EQ(assembler.corruptBlocks(), 2U);
}

TEST(ScipCodec, CrLfLineEndsAndBadStatusLines) {
  Collected out;
  ReplyAssembler assembler;
  feedAll(assembler, bytesOf("BM\r\n00P\r\n\r\n"), out);
  feedAll(assembler, bytesOf("BM\n00Q\n\n"), out);     // wrong sum
  feedAll(assembler, bytesOf("BM\n0000\n\n"), out);    // not status + sum
  feedAll(assembler, bytesOf("SCIP2.0\n0\n\n"), out);  // SCIP 1.1 firmware's answer
  ASSERT_EQ(out.errors.size(), 4U);
  EXPECT_FALSE(out.errors[0].has_value());
  EXPECT_EQ(out.statuses[0], "00");
  EXPECT_EQ(out.errors[1], ReplyError::kBadStatusSum);
  EXPECT_EQ(out.errors[2], ReplyError::kMalformedStatus);
  EXPECT_FALSE(out.errors[3].has_value());
  EXPECT_EQ(out.statuses[3], "");
}

TEST(ScipCodec, OverlongLinesAndTooManyStepsAreRejected) {
  ReplyAssembler assembler;
  Collected out;
  feedAll(assembler, bytesOf("MD" + std::string(1000, 'A') + "\n99b\n\n"), out);
  ASSERT_EQ(out.errors.size(), 1U);
  EXPECT_EQ(out.errors[0], ReplyError::kCorrupt);

  const std::string bytes = mdScanReply(rampOfRanges(51), 1);
  ScanData scan;
  assembler.feed(bytesOf(bytes), [&](const ReplyAssembler::Block& block) {
    ScipReply reply;
    ASSERT_FALSE(parseReply(block, reply).has_value());
    EXPECT_EQ(decodeScan(reply, *encodingOf("MD"), 49, scan), ScanError::kTooManySteps);
    EXPECT_EQ(decodeScan(reply, *encodingOf("MS"), 2000, scan), ScanError::kRaggedData);  // 153 characters
  });
}

}  // namespace
}  // namespace usard::drivers::hokuyo
