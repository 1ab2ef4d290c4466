#pragma once

// Hokuyo SCIP 2.0, as pure functions between bytes and typed replies. No I/O.
//
// A sensor reply is an echo line, a status line (two characters and a sum
// character), data lines (each ending in its sum character) and an empty
// line, so every reply ends LF LF. ReplyAssembler cuts a byte stream, fed in
// chunks of any size, into such replies; a reply that carried bytes SCIP
// never sends, or ran too long, comes out marked corrupt, and the next LF LF
// puts the stream back in step.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace usard::drivers::hokuyo {

/// The sum character over `text`: (byte sum mod 256) & 0x3F, plus 0x30.
char scipSum(std::string_view text) noexcept;

/// Decodes `chars` (1 to 4 characters of 6 bits each, 0x30 offset, most
/// significant first). Empty if a character is outside '0'..'o'.
std::optional<std::uint32_t> decodeScip(std::string_view chars) noexcept;
/// Encodes the low 6*width bits of `value` in `width` characters.
std::string encodeScip(std::uint32_t value, int width);

/// A SCIP status as the sensor reports it ("00", "99", "0E", ...).
struct ScipStatus {
  std::array<char, 2> code{'0', '0'};

  std::string_view view() const noexcept { return {code.data(), 2}; }
  bool is(std::string_view s) const noexcept { return view() == s; }
  /// 2-digit decimal value, or -1 for the lettered generic codes.
  int number() const noexcept;
};

/// What a status means, in words an operator can act on.
std::string describeStatus(std::string_view command, ScipStatus status);

/// Streaming status codes of MD/MS/ME: 21-49 processing stopped to verify
/// an error, 50-97 hardware trouble, 98 resumed after an error.
bool isHardwareFault(ScipStatus status) noexcept;

/// One reply, its data lines stripped of their sum characters. The views
/// point into the assembler's block: valid only while it is being handled.
struct ScipReply {
  std::string_view echo;  ///< the command as the sensor echoed it, tag included
  ScipStatus status;
  bool has_status{false};  ///< a two-character status line with its sum
  /// A one-character status line without a sum: the "0" SCIP 1.1 firmware
  /// gives to "SCIP2.0", or its "E" for a command it does not know.
  char legacy_status{0};
  std::span<const std::string_view> lines;  ///< the whole block, sums included
  std::vector<std::string_view> data;       ///< reused: no allocation once grown
  std::size_t bad_data_sums{0};

  /// The command code: the echo's first two characters ("MD", "VV", "%S"...).
  std::string_view command() const noexcept { return echo.substr(0, echo.size() < 2 ? echo.size() : 2); }
};

/// Why a block of lines is not a reply.
enum class ReplyError : std::uint8_t {
  kCorrupt,          ///< bytes SCIP never sends, or a line too long
  kEmpty,            ///< no echo line
  kBadStatusSum,     ///< the status line's sum is wrong
  kMalformedStatus,  ///< a status line that is not two characters and a sum
};
std::string_view toString(ReplyError e) noexcept;

/// Cuts a byte stream into replies. Fixed buffers: no allocation after the
/// first replies of the largest size.
class ReplyAssembler {
 public:
  static constexpr std::size_t kMaxLineLength = 256;  // data lines are 65
  static constexpr std::size_t kMaxLines = 1024;      // a 1440-step ME scan with intensity is under 140

  /// Called for each complete block (lines without their LF); the block is
  /// valid only during the call.
  struct Block {
    std::span<const std::string_view> lines;
    bool corrupt{false};
  };

  /// Feeds bytes; calls `on_block(const Block&)` for each block completed.
  template <typename OnBlock>
  void feed(std::span<const std::uint8_t> bytes, OnBlock&& on_block);

  /// Drops a partial block (after a reconnect or a flush).
  void clear() noexcept;
  std::uint64_t garbageBytes() const noexcept { return garbage_bytes_; }
  std::uint64_t corruptBlocks() const noexcept { return corrupt_blocks_; }

 private:
  void endLine() noexcept;
  std::string text_;                     // the block's characters, lines back to back
  std::vector<std::size_t> line_ends_;   // end offset of each finished line in text_
  std::vector<std::string_view> views_;  // scratch for on_block
  std::size_t line_start_{0};
  bool corrupt_{false};
  std::uint64_t garbage_bytes_{0};
  std::uint64_t corrupt_blocks_{0};
};

/// Parses one block into a reply; checks the status line's and every data
/// line's sum (a bad data sum is counted, not fatal: the caller decides).
/// A status line without a sum is accepted only as the "0" that SCIP 1.1
/// firmware gives to "SCIP2.0". `reply` is reused to avoid allocation.
std::optional<ReplyError> parseReply(const ReplyAssembler::Block& block, ScipReply& reply);

/// VV, PP and II lines, "KEY:value;S". The sum is taken over "KEY:value",
/// and the form over "KEY:value;" is accepted too (URG firmware differs);
/// a line whose sum fits neither is still read, and counted.
struct KeyValue {
  std::string key;
  std::string value;
  bool sum_ok{true};
};
std::vector<KeyValue> parseKeyValues(const ScipReply& reply);

/// Sensor geometry from PP.
struct SensorParameters {
  std::string model;
  std::uint32_t min_range_mm{0};
  std::uint32_t max_range_mm{0};
  std::uint32_t steps_per_turn{0};  ///< ARES
  std::uint32_t first_step{0};      ///< AMIN
  std::uint32_t last_step{0};       ///< AMAX
  std::uint32_t front_step{0};      ///< AFRT
  std::uint32_t rpm{0};             ///< SCAN
  double scanPeriodS() const noexcept { return rpm > 0 ? 60.0 / rpm : 0.0; }
  double stepAngleRad() const noexcept;
};
/// Empty with a reason if a key is missing or not a number.
std::optional<SensorParameters> parseParameters(const std::vector<KeyValue>& kv, std::string* why);

/// An II TIME value: 6 hex digits on some firmware, 4 SCIP characters on others.
std::optional<std::uint32_t> parseIiTime(std::string_view value) noexcept;

/// How a measurement command encodes its data.
struct ScanEncoding {
  int chars_per_value{3};  ///< 2 for MS/GS, 3 otherwise
  bool intensity{false};   ///< ME/GE/NE: a range then an intensity per step
  bool multi_echo{false};  ///< HD/ND/HE/NE: extra echoes prefixed with '&'
};
/// The encoding a command code implies ("MD", "GS", "ME", ...); empty if
/// it is not a measurement command.
std::optional<ScanEncoding> encodingOf(std::string_view command) noexcept;

/// A decoded scan. Values are the raw millimetres (codes below DMIN
/// included); the first echo only for multi-echo commands.
struct ScanData {
  std::uint32_t timestamp_ms{0};  ///< 24-bit sensor clock, time of step 0
  std::vector<std::uint32_t> ranges_mm;
  std::vector<std::uint32_t> intensities;
};

enum class ScanError : std::uint8_t {
  kNoTimestamp,   ///< the first data line is not a 4-character time
  kBadCharacter,  ///< a character outside '0'..'o'
  kRaggedData,    ///< the data does not divide into whole values
  kTooManySteps,  ///< more values than `max_steps`
  kBadDataSum,    ///< a data line's sum is wrong
};
std::string_view toString(ScanError e) noexcept;

/// Decodes a scan reply (status 99 for MD/ME, 00 for GD/GE). Values that
/// straddle a line break are joined; `scan` is reused.
std::optional<ScanError> decodeScan(const ScipReply& reply, const ScanEncoding& encoding, std::size_t max_steps,
                                    ScanData& scan);

/// Measurement request: "MD" or "ME"/"MS" (by `code`), steps, cluster count,
/// interval (skipped scans, 0-9) and number of scans (0: forever), with an
/// optional tag. Ends in LF.
std::string measurementCommand(std::string_view code, std::uint32_t first_step, std::uint32_t last_step,
                               std::uint32_t cluster, std::uint32_t interval, std::uint32_t scans,
                               std::string_view tag = {});

/// Encoder side, for emulators and tests: a whole reply (echo, status with
/// its sum, each data payload with its sum, the closing empty line).
std::string encodeReply(std::string_view echo, std::string_view status,
                        const std::vector<std::string>& data_payloads = {});
/// A scan's data payloads: the 4-character timestamp, then the values cut
/// into lines of 64 characters (a value may straddle two lines).
std::vector<std::string> encodeScanData(std::uint32_t timestamp_ms, const std::vector<std::uint32_t>& values,
                                        int chars_per_value);

/// Whether a range value is a real return for this sensor: values below
/// DMIN are the model's error codes (URG-04LX 0-19, UTM-30LX 1-5), values
/// above DMAX mean out of range.
inline bool isReturn(std::uint32_t range_mm, const SensorParameters& p) noexcept {
  return range_mm >= p.min_range_mm && range_mm <= p.max_range_mm;
}

// ---- template implementation ------------------------------------------------

template <typename OnBlock>
void ReplyAssembler::feed(std::span<const std::uint8_t> bytes, OnBlock&& on_block) {
  for (const std::uint8_t byte : bytes) {
    if (byte == '\r') continue;  // some units and TCP bridges send CR LF
    if (byte == '\n') {
      if (text_.size() == line_start_) {
        // An empty line ends the block (or is noise between blocks).
        if (!line_ends_.empty()) {
          views_.clear();
          std::size_t begin = 0;
          for (const std::size_t end : line_ends_) {
            views_.emplace_back(text_.data() + begin, end - begin);
            begin = end;
          }
          if (corrupt_) ++corrupt_blocks_;
          on_block(Block{views_, corrupt_});
        }
        clear();
        continue;
      }
      endLine();
      continue;
    }
    if (byte < 0x20 || byte > 0x7E) {
      ++garbage_bytes_;
      corrupt_ = true;
      continue;
    }
    if (text_.size() - line_start_ >= kMaxLineLength || line_ends_.size() >= kMaxLines) {
      ++garbage_bytes_;
      corrupt_ = true;
      continue;
    }
    text_.push_back(static_cast<char>(byte));
  }
}

}  // namespace usard::drivers::hokuyo
