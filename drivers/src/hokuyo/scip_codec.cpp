#include "usard/drivers/hokuyo/scip_codec.hpp"

#include <charconv>
#include <cstdio>
#include <numbers>

namespace usard::drivers::hokuyo {

char scipSum(std::string_view text) noexcept {
  unsigned sum = 0;
  for (const char c : text) sum += static_cast<unsigned char>(c);
  return static_cast<char>((sum & 0x3FU) + 0x30U);
}

std::optional<std::uint32_t> decodeScip(std::string_view chars) noexcept {
  if (chars.empty() || chars.size() > 5) return std::nullopt;
  std::uint32_t value = 0;
  for (const char c : chars) {
    const int digit = static_cast<unsigned char>(c) - 0x30;
    if (digit < 0 || digit > 0x3F) return std::nullopt;
    value = (value << 6U) | static_cast<std::uint32_t>(digit);
  }
  return value;
}

std::string encodeScip(std::uint32_t value, int width) {
  std::string out(static_cast<std::size_t>(width), '0');
  for (int i = width - 1; i >= 0; --i) {
    out[static_cast<std::size_t>(i)] = static_cast<char>((value & 0x3FU) + 0x30U);
    value >>= 6U;
  }
  return out;
}

int ScipStatus::number() const noexcept {
  if (code[0] < '0' || code[0] > '9' || code[1] < '0' || code[1] > '9') return -1;
  return (code[0] - '0') * 10 + (code[1] - '0');
}

bool isHardwareFault(ScipStatus status) noexcept {
  const int n = status.number();
  return n >= 21 && n <= 98;
}

std::string describeStatus(std::string_view command, ScipStatus status) {
  const std::string_view s = status.view();
  const int n = status.number();
  // Generic codes first: any command may get them.
  if (s == "0A") return "the sensor could not create a reply";
  if (s == "0B") return "buffer shortage, or the command repeated too fast";
  if (s == "0C" || s == "0F") return "too few parameters";
  if (s == "0D" || s == "0E") return "the sensor does not know this command";
  if (s == "0G") return "the tag is longer than 16 characters";
  if (s == "0H") return "the tag has characters SCIP does not allow";
  if (s == "0I") return "the sensor is in firmware-update mode (RS and a power cycle needed)";
  if (s == "0L") return "the sensor is in an abnormal state";
  if (s == "00") return "ok";
  if (s == "99") return "scan data follows";
  const bool measuring =
      command.size() >= 2 && (command[0] == 'M' || command[0] == 'G' || command[0] == 'H' || command[0] == 'N');
  if (measuring) {
    switch (n) {
      case 1: return "start step is not a number";
      case 2: return "end step is not a number";
      case 3: return "cluster count is not a number";
      case 4: return "end step is out of range";
      case 5: return "end step is before the start step";
      case 6: return "scan interval is not a number";
      case 7: return "number of scans is not a number";
      case 10: return "the laser is off (send BM)";
      default: break;
    }
    if (n >= 21 && n <= 49) return "the sensor stopped measuring to verify an error (status " + std::string(s) + ")";
    if (n >= 50 && n <= 97) return "hardware trouble in the laser or motor (status " + std::string(s) + ")";
    if (n == 98) return "the sensor resumed after confirming normal operation";
  }
  if (command == "BM" && n == 1) return "the laser is malfunctioning";
  if (command == "BM" && n == 2) return "the laser is already on";
  if (command.substr(0, 2) == "TM") {
    switch (n) {
      case 1: return "invalid time-adjust code";
      case 2: return "time-adjust mode is already on";
      case 3: return "time-adjust mode is already off";
      case 4: return "time requested outside time-adjust mode";
      default: break;
    }
  }
  if (command == "SS") {
    switch (n) {
      case 1: return "the bit rate is not a number";
      case 2: return "the bit rate is not one the sensor supports";
      case 3: return "the sensor already runs at this bit rate";
      case 4: return "this sensor cannot change its bit rate";
      default: break;
    }
  }
  if (command == "RB" && n == 1) return "reboot armed: send RB again within 1 s";
  if (s == "10") return "the sensor denied the command in its current state";
  return "status " + std::string(s);
}

std::string_view toString(ReplyError e) noexcept {
  switch (e) {
    case ReplyError::kCorrupt: return "reply carried bytes SCIP never sends, or a line too long";
    case ReplyError::kEmpty: return "empty reply";
    case ReplyError::kBadStatusSum: return "status line sum is wrong";
    case ReplyError::kMalformedStatus: return "status line is malformed";
  }
  return "unknown reply error";
}

void ReplyAssembler::clear() noexcept {
  text_.clear();
  line_ends_.clear();
  line_start_ = 0;
  corrupt_ = false;
}

void ReplyAssembler::endLine() noexcept {
  if (line_ends_.size() >= kMaxLines) {
    corrupt_ = true;
    text_.resize(line_start_);
    return;
  }
  line_ends_.push_back(text_.size());
  line_start_ = text_.size();
}

std::optional<ReplyError> parseReply(const ReplyAssembler::Block& block, ScipReply& reply) {
  reply.echo = {};
  reply.status = {};
  reply.has_status = false;
  reply.legacy_status = 0;
  reply.data.clear();
  reply.bad_data_sums = 0;
  reply.lines = block.lines;
  if (block.corrupt) return ReplyError::kCorrupt;
  if (block.lines.empty()) return ReplyError::kEmpty;
  reply.echo = block.lines[0];
  if (block.lines.size() == 1) return std::nullopt;
  const std::string_view status = block.lines[1];
  if (status.size() == 1) {
    reply.legacy_status = status[0];
  } else if (status.size() == 3) {
    if (scipSum(status.substr(0, 2)) != status[2]) return ReplyError::kBadStatusSum;
    reply.status.code = {status[0], status[1]};
    reply.has_status = true;
  } else {
    return ReplyError::kMalformedStatus;
  }
  for (std::size_t i = 2; i < block.lines.size(); ++i) {
    const std::string_view line = block.lines[i];
    if (line.size() < 2) {
      ++reply.bad_data_sums;
      reply.data.push_back({});
      continue;
    }
    const std::string_view payload = line.substr(0, line.size() - 1);
    if (scipSum(payload) != line.back()) ++reply.bad_data_sums;
    reply.data.push_back(payload);
  }
  return std::nullopt;
}

std::vector<KeyValue> parseKeyValues(const ScipReply& reply) {
  std::vector<KeyValue> out;
  for (std::size_t i = 2; i < reply.lines.size(); ++i) {
    const std::string_view line = reply.lines[i];
    const auto colon = line.find(':');
    // "KEY:value;S": the sum character S may itself be ';'.
    const auto semicolon = line.size() >= 2 && line[line.size() - 2] == ';'
                               ? line.size() - 2
                               : line.substr(0, line.empty() ? 0 : line.size() - 1).rfind(';');
    if (colon == std::string_view::npos || semicolon == std::string_view::npos || semicolon < colon) continue;
    KeyValue kv;
    kv.key = std::string(line.substr(0, colon));
    kv.value = std::string(line.substr(colon + 1, semicolon - colon - 1));
    const char sum = semicolon + 1 < line.size() ? line[semicolon + 1] : '\0';
    kv.sum_ok = scipSum(line.substr(0, semicolon)) == sum || scipSum(line.substr(0, semicolon + 1)) == sum;
    out.push_back(std::move(kv));
  }
  return out;
}

double SensorParameters::stepAngleRad() const noexcept {
  return steps_per_turn > 0 ? 2 * std::numbers::pi / steps_per_turn : 0.0;
}

namespace {

bool parseUnsigned(std::string_view text, std::uint32_t& out) {
  // PP values may carry a unit after the number on some firmware ("SCAN:600").
  std::size_t end = 0;
  while (end < text.size() && text[end] >= '0' && text[end] <= '9') ++end;
  if (end == 0) return false;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + end, out);
  return ec == std::errc{} && ptr == text.data() + end;
}

}  // namespace

std::optional<SensorParameters> parseParameters(const std::vector<KeyValue>& kv, std::string* why) {
  SensorParameters p;
  struct Field {
    const char* key;
    std::uint32_t* target;
  };
  const Field fields[] = {{"DMIN", &p.min_range_mm}, {"DMAX", &p.max_range_mm}, {"ARES", &p.steps_per_turn},
                          {"AMIN", &p.first_step},   {"AMAX", &p.last_step},    {"AFRT", &p.front_step},
                          {"SCAN", &p.rpm}};
  for (const Field& f : fields) {
    const KeyValue* found = nullptr;
    for (const KeyValue& e : kv)
      if (e.key == f.key) found = &e;
    if (found == nullptr || !parseUnsigned(found->value, *f.target)) {
      if (why != nullptr)
        *why = std::string("PP reply ") + (found == nullptr ? "lacks " : "has a bad ") + f.key +
               (found == nullptr ? "" : " '" + found->value + "'");
      return std::nullopt;
    }
  }
  for (const KeyValue& e : kv)
    if (e.key == "MODL") p.model = e.value;
  if (p.steps_per_turn == 0 || p.last_step < p.first_step || p.last_step >= p.steps_per_turn * 2 ||
      p.max_range_mm <= p.min_range_mm) {
    if (why != nullptr) *why = "PP reply gives an impossible geometry";
    return std::nullopt;
  }
  return p;
}

std::optional<std::uint32_t> parseIiTime(std::string_view value) noexcept {
  if (value.size() == 6) {
    std::uint32_t v = 0;
    const auto [ptr, ec] = std::from_chars(value.data(), value.data() + 6, v, 16);
    if (ec == std::errc{} && ptr == value.data() + 6) return v;
  }
  if (value.size() == 4) return decodeScip(value);
  return std::nullopt;
}

std::optional<ScanEncoding> encodingOf(std::string_view command) noexcept {
  if (command.size() < 2) return std::nullopt;
  const char kind = command[0];
  const char data = command[1];
  if (kind != 'M' && kind != 'G' && kind != 'H' && kind != 'N') return std::nullopt;
  ScanEncoding e;
  if (kind == 'H' || kind == 'N') {
    e.multi_echo = true;
    if (data != 'D' && data != 'E') return std::nullopt;
    e.intensity = data == 'E';
    return e;
  }
  if (data == 'S') {
    e.chars_per_value = 2;
  } else if (data == 'E') {
    e.intensity = true;
  } else if (data != 'D') {
    return std::nullopt;
  }
  return e;
}

std::string_view toString(ScanError e) noexcept {
  switch (e) {
    case ScanError::kNoTimestamp: return "scan has no 4-character timestamp";
    case ScanError::kBadCharacter: return "scan data has a character outside the SCIP range";
    case ScanError::kRaggedData: return "scan data does not divide into whole values";
    case ScanError::kTooManySteps: return "scan has more steps than requested";
    case ScanError::kBadDataSum: return "scan data line sum is wrong";
  }
  return "unknown scan error";
}

std::optional<ScanError> decodeScan(const ScipReply& reply, const ScanEncoding& encoding, std::size_t max_steps,
                                    ScanData& scan) {
  scan.ranges_mm.clear();
  scan.intensities.clear();
  if (reply.bad_data_sums > 0) return ScanError::kBadDataSum;
  if (reply.data.empty() || reply.data[0].size() != 4) return ScanError::kNoTimestamp;
  const auto stamp = decodeScip(reply.data[0]);
  if (!stamp) return ScanError::kBadCharacter;
  scan.timestamp_ms = *stamp;

  const int width = encoding.chars_per_value;
  std::uint32_t value = 0;
  int chars = 0;
  bool next_is_extra_echo = false;
  bool expect_intensity = false;  // with intensity: range then intensity
  for (std::size_t i = 1; i < reply.data.size(); ++i) {
    for (const char c : reply.data[i]) {
      if (c == '&' && encoding.multi_echo && chars == 0 && !expect_intensity) {
        next_is_extra_echo = true;
        continue;
      }
      const int digit = static_cast<unsigned char>(c) - 0x30;
      if (digit < 0 || digit > 0x3F) return ScanError::kBadCharacter;
      value = (value << 6U) | static_cast<std::uint32_t>(digit);
      if (++chars < width) continue;
      chars = 0;
      if (encoding.intensity && expect_intensity) {
        if (!next_is_extra_echo) scan.intensities.push_back(value);
        expect_intensity = false;
        next_is_extra_echo = false;
      } else {
        if (!next_is_extra_echo) {
          if (scan.ranges_mm.size() >= max_steps) return ScanError::kTooManySteps;
          scan.ranges_mm.push_back(value);
        }
        if (encoding.intensity) {
          expect_intensity = true;
        } else {
          next_is_extra_echo = false;
        }
      }
      value = 0;
    }
  }
  if (chars != 0 || expect_intensity) return ScanError::kRaggedData;
  return std::nullopt;
}

std::string measurementCommand(std::string_view code, std::uint32_t first_step, std::uint32_t last_step,
                               std::uint32_t cluster, std::uint32_t interval, std::uint32_t scans,
                               std::string_view tag) {
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.2s%04u%04u%02u%01u%02u", std::string(code).c_str(), first_step % 10000U,
                last_step % 10000U, cluster % 100U, interval % 10U, scans % 100U);
  std::string out(buffer);
  if (!tag.empty()) {
    out += ';';
    out += tag;
  }
  out += '\n';
  return out;
}

std::string encodeReply(std::string_view echo, std::string_view status, const std::vector<std::string>& data_payloads) {
  std::string out(echo);
  out += '\n';
  out += status;
  out += scipSum(status);
  out += '\n';
  for (const std::string& payload : data_payloads) {
    out += payload;
    out += scipSum(payload);
    out += '\n';
  }
  out += '\n';
  return out;
}

std::vector<std::string> encodeScanData(std::uint32_t timestamp_ms, const std::vector<std::uint32_t>& values,
                                        int chars_per_value) {
  std::vector<std::string> lines{encodeScip(timestamp_ms & 0xFFFFFFU, 4)};
  std::string all;
  for (const std::uint32_t v : values) all += encodeScip(v, chars_per_value);
  for (std::size_t at = 0; at < all.size(); at += 64) lines.push_back(all.substr(at, 64));
  return lines;
}

}  // namespace usard::drivers::hokuyo
