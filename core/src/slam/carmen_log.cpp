#include "usard/core/slam/carmen_log.hpp"

#include <charconv>
#include <cmath>
#include <numbers>
#include <optional>

#include <fmt/format.h>

namespace usard::slam {
namespace {

/// Whitespace-separated tokens of one line.
class Tokens {
 public:
  explicit Tokens(std::string_view line) {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      const std::size_t start = i;
      while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
      if (i > start) tokens_.push_back(line.substr(start, i - start));
    }
  }
  [[nodiscard]] std::size_t size() const noexcept { return tokens_.size(); }
  [[nodiscard]] std::string_view operator[](std::size_t i) const noexcept { return tokens_[i]; }

 private:
  std::vector<std::string_view> tokens_;
};

std::optional<double> parseDouble(std::string_view s) {
  double v = 0.0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || end != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::optional<long> toCount(std::string_view s) {
  long v = 0;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc{} || end != s.data() + s.size()) return std::nullopt;
  return v;
}

/// Why a line failed, or nothing.
using LineError = std::optional<std::string>;

LineError readNumbers(const Tokens& t, std::size_t first, std::size_t count, std::vector<double>& out,
                      std::string_view what) {
  out.clear();
  for (std::size_t k = 0; k < count; ++k) {
    const auto v = parseDouble(t[first + k]);
    if (!v) return fmt::format("{}: field {} is '{}', not a number", what, first + k + 1, t[first + k]);
    out.push_back(*v);
  }
  return std::nullopt;
}

LineError parseLaser(const Tokens& t, bool rear, CarmenLog& log) {
  const std::string_view what = rear ? "RLASER" : "FLASER";
  if (t.size() < 2) return fmt::format("{}: no beam count", what);
  const auto n = toCount(t[1]);
  constexpr long kMaxBeams = 100'000;
  if (!n || *n <= 0 || *n > kMaxBeams) return fmt::format("{}: beam count '{}' is not 1..{}", what, t[1], kMaxBeams);
  const auto beams = static_cast<std::size_t>(*n);
  // n ranges, 6 pose values, then ipc_timestamp ipc_hostname logger_timestamp
  const std::size_t need = 2 + beams + 6 + 3;
  if (t.size() != need) {
    return fmt::format("{}: {} beams need {} fields, the line has {}", what, beams, need, t.size());
  }
  CarmenLaserScan scan;
  scan.rear = rear;
  std::vector<double> values;
  if (auto e = readNumbers(t, 2, beams, values, what)) return e;
  scan.ranges_m.reserve(beams);
  for (double r : values) {
    if (r < 0.0) return fmt::format("{}: negative range {}", what, r);
    scan.ranges_m.push_back(static_cast<float>(r));
  }
  if (auto e = readNumbers(t, 2 + beams, 6, values, what)) return e;
  scan.pose = {values[0], values[1], values[2]};
  scan.odometry = {values[3], values[4], values[5]};
  const auto time = parseDouble(t[2 + beams + 6]);
  if (!time) return fmt::format("{}: timestamp '{}' is not a number", what, t[2 + beams + 6]);
  scan.time_s = *time;
  log.scans.push_back(std::move(scan));
  return std::nullopt;
}

LineError parseOdometry(const Tokens& t, CarmenLog& log) {
  // ODOM x y theta tv rv accel ipc_timestamp ipc_hostname logger_timestamp
  if (t.size() != 10) return fmt::format("ODOM: needs 10 fields, the line has {}", t.size());
  std::vector<double> values;
  if (auto e = readNumbers(t, 1, 6, values, "ODOM")) return e;
  const auto time = parseDouble(t[7]);
  if (!time) return fmt::format("ODOM: timestamp '{}' is not a number", t[7]);
  log.odometry.push_back({*time, {values[0], values[1], values[2]}, values[3], values[4]});
  return std::nullopt;
}

}  // namespace

CarmenBeamGeometry carmenBeamGeometry(std::size_t beams) noexcept {
  // CARMEN's convention for SICK LMS logs: 181 or 361 beams sweep the full
  // 180 degrees (first at -90, last at +90); 180 or 360 beams are the same
  // 1 or 0.5 degree steps with the last beam dropped, centred on the
  // heading (-89.5 to +89.5 for 180). A step of 180/179 degrees instead
  // stretches every scan by 0.56 % and bends straight corridors.
  if (beams < 2) return {0.0, 0.0};
  const double n = static_cast<double>(beams);
  const double increment = beams % 2 == 1 ? std::numbers::pi / (n - 1.0) : std::numbers::pi / n;
  return {-0.5 * increment * (n - 1.0), increment};
}

Expected<CarmenLog> parseCarmenLog(std::string_view text, std::string_view source) {
  CarmenLog log;
  std::size_t line_number = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t eol = text.find('\n', pos);
    const bool last_without_newline = eol == std::string_view::npos;
    const std::string_view line = text.substr(pos, last_without_newline ? std::string_view::npos : eol - pos);
    pos = last_without_newline ? text.size() : eol + 1;
    ++line_number;
    const Tokens t(line);
    if (t.size() == 0 || t[0].front() == '#') continue;
    LineError error;
    const std::string_view type = t[0];
    if (type == "FLASER") {
      error = parseLaser(t, false, log);
    } else if (type == "RLASER") {
      error = parseLaser(t, true, log);
    } else if (type == "ODOM") {
      error = parseOdometry(t, log);
    } else if (type == "PARAM") {
      if (t.size() < 3) {
        error = "PARAM: needs a name and a value";
      } else {
        log.params[std::string(t[1])] = std::string(t[2]);
      }
    } else {
      ++log.skipped[std::string(type)];
    }
    if (error) {
      if (last_without_newline) {
        log.truncated_tail = true;
        break;
      }
      return fail(Error::protocol(fmt::format("{}:{}: {}", source, line_number, *error)));
    }
  }
  return log;
}

}  // namespace usard::slam
