#pragma once

// Reads YAML documents against a schema written in code: typed values with
// ranges and units, allowed strings, required keys, and every key nobody
// asked for reported as unknown. Each problem is located by file, line,
// column and dotted key path, and all of them are collected, not only the
// first. Used for the daemon config and the simulator's scenario files.

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

namespace usard::schema {

/// One thing wrong with a document.
struct Issue {
  std::string file;
  int line{0};      ///< 1-based; 0 when unknown
  int column{0};    ///< 1-based; 0 when unknown
  std::string key;  ///< dotted path, e.g. devices.laser.rate_hz
  std::string message;

  /// "file:line:column: key: message", the form compilers use.
  std::string format() const {
    std::string where = file;
    if (line > 0) where += fmt::format(":{}", line);
    if (line > 0 && column > 0) where += fmt::format(":{}", column);
    return key.empty() ? fmt::format("{}: {}", where, message) : fmt::format("{}: {}: {}", where, key, message);
  }
};

struct Range {
  double min;
  double max;
  const char* unit;
};

inline std::string describe(const Range& r) {
  return fmt::format("[{}, {}]{}{}", r.min, r.max, r.unit[0] != '\0' ? " " : "", r.unit);
}

inline std::string join(const std::vector<std::string_view>& items) {
  std::string out;
  for (const auto& i : items) out += (out.empty() ? "" : ", ") + std::string(i);
  return out;
}

struct Context {
  std::string file;
  std::vector<Issue> issues;

  void report(const YAML::Node& where, const std::string& key, std::string message) {
    const YAML::Mark mark = where.Mark();
    const bool known = mark.line >= 0 && where.IsDefined();
    issues.push_back({file, known ? mark.line + 1 : 0, known ? mark.column + 1 : 0, key, std::move(message)});
  }
  void report(const YAML::Mark& mark, const std::string& key, std::string message) {
    issues.push_back(
        {file, mark.line >= 0 ? mark.line + 1 : 0, mark.column >= 0 ? mark.column + 1 : 0, key, std::move(message)});
  }
};

/// Reads one YAML mapping into typed values, checking types and ranges, and
/// at finish() reports every key that nobody asked for.
class Section {
 public:
  Section(Context& ctx, const YAML::Node& node, std::string path, YAML::Mark parent_mark)
      : ctx_(ctx), node_(node), path_(std::move(path)), mark_(parent_mark) {
    if (node_.IsDefined() && !node_.IsNull() && !node_.IsMap()) {
      ctx_.report(node_, path_, "expected a mapping of keys to values");
      valid_ = false;
    }
  }

  bool present() const { return node_.IsDefined() && !node_.IsNull(); }
  const std::string& path() const { return path_; }
  YAML::Mark mark() const { return present() ? node_.Mark() : mark_; }
  /// Where `key`'s value is, or this section's mark when it is absent.
  YAML::Mark markOf(const char* key) const {
    if (!present()) return mark_;
    const YAML::Node v = static_cast<const YAML::Node&>(node_)[key];
    return v.IsDefined() ? v.Mark() : mark();
  }

  void number(const char* key, double& out, Range range, bool required = false) {
    const YAML::Node v = take(key, required);
    if (!v.IsDefined()) return;
    double value = 0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, value) || !std::isfinite(value)) {
      ctx_.report(v, full(key), fmt::format("expected a number in {}, got '{}'", describe(range), text(v)));
      return;
    }
    if (value < range.min || value > range.max) {
      ctx_.report(v, full(key), fmt::format("{} is out of range {}", text(v), describe(range)));
      return;
    }
    out = value;
  }

  template <typename Int>
  void integer(const char* key, Int& out, Range range, bool required = false) {
    const YAML::Node v = take(key, required);
    if (!v.IsDefined()) return;
    long long value = 0;
    if (!v.IsScalar() || !YAML::convert<long long>::decode(v, value)) {
      ctx_.report(v, full(key), fmt::format("expected an integer in {}, got '{}'", describe(range), text(v)));
      return;
    }
    if (static_cast<double>(value) < range.min || static_cast<double>(value) > range.max) {
      ctx_.report(v, full(key), fmt::format("{} is out of range {}", value, describe(range)));
      return;
    }
    out = static_cast<Int>(value);
  }

  void string(const char* key, std::string& out, const std::vector<std::string_view>& allowed = {},
              bool required = false) {
    const YAML::Node v = take(key, required);
    if (!v.IsDefined()) return;
    if (!v.IsScalar()) {
      ctx_.report(v, full(key), "expected a string");
      return;
    }
    const std::string& value = v.Scalar();
    if (!allowed.empty()) {
      bool ok = false;
      for (const auto& a : allowed) ok = ok || value == a;
      if (!ok) {
        ctx_.report(v, full(key), fmt::format("'{}' is not one of: {}", value, join(allowed)));
        return;
      }
    }
    out = value;
  }

  void boolean(const char* key, bool& out, bool required = false) {
    const YAML::Node v = take(key, required);
    if (!v.IsDefined()) return;
    bool value = false;
    if (!v.IsScalar() || !YAML::convert<bool>::decode(v, value)) {
      ctx_.report(v, full(key), fmt::format("expected true or false, got '{}'", text(v)));
      return;
    }
    out = value;
  }

  Section child(const char* key, bool required = false) {
    const YAML::Node v = take(key, required);
    return Section(ctx_, v, full(key), mark());
  }

  bool has(const char* key) const { return valid_ && present() && node_[key].IsDefined(); }

  /// A list under `key`: its elements, or none (reported) when it is not a list.
  std::vector<YAML::Node> sequence(const char* key, bool required = false) {
    const YAML::Node v = take(key, required);
    std::vector<YAML::Node> out;
    if (!v.IsDefined()) return out;
    if (!v.IsSequence()) {
      ctx_.report(v, full(key), "expected a list");
      return out;
    }
    for (const auto& item : v) out.push_back(item);
    return out;
  }

  /// A 2-D point written as [x, y], each within `range`.
  bool point(const char* key, double& x, double& y, Range range, bool required = false) {
    const YAML::Node v = take(key, required);
    if (!v.IsDefined()) return false;
    return readPoint(ctx_, v, full(key), x, y, range);
  }

  /// A fixed-length list of numbers under `key`, e.g. [x, y, z] or [r, g, b].
  bool numbers(const char* key, double* out, std::size_t count, Range range, bool required = false) {
    const YAML::Node v = take(key, required);
    if (!v.IsDefined()) return false;
    std::vector<double> values;
    bool ok = v.IsSequence() && v.size() == count;
    for (std::size_t i = 0; ok && i < count; ++i) {
      double x = 0;
      ok = v[i].IsScalar() && YAML::convert<double>::decode(v[i], x) && std::isfinite(x);
      values.push_back(x);
    }
    if (!ok) {
      ctx_.report(v, full(key), fmt::format("expected a list of {} numbers", count));
      return false;
    }
    for (const double x : values) {
      if (x < range.min || x > range.max) {
        ctx_.report(v, full(key), fmt::format("{} is out of range {}", x, describe(range)));
        return false;
      }
    }
    for (std::size_t i = 0; i < count; ++i) out[i] = values[i];
    return true;
  }

  /// Reads [x, y] from `v` (for lists of points).
  static bool readPoint(Context& ctx, const YAML::Node& v, const std::string& key, double& x, double& y, Range range) {
    double px = 0, py = 0;
    if (!v.IsSequence() || v.size() != 2 || !v[0].IsScalar() || !v[1].IsScalar() ||
        !YAML::convert<double>::decode(v[0], px) || !YAML::convert<double>::decode(v[1], py) || !std::isfinite(px) ||
        !std::isfinite(py)) {
      ctx.report(v, key, "expected a point [x, y] in metres");
      return false;
    }
    if (px < range.min || px > range.max || py < range.min || py > range.max) {
      ctx.report(v, key, fmt::format("[{}, {}] is out of range {}", px, py, describe(range)));
      return false;
    }
    x = px;
    y = py;
    return true;
  }

  /// Reports keys that were never read: typos must not silently become defaults.
  void finish() {
    if (!valid_ || !present()) return;
    std::set<std::string> seen;
    for (auto it = node_.begin(); it != node_.end(); ++it) {
      const std::string key = it->first.IsScalar() ? it->first.Scalar() : "?";
      // YAML parsers keep one of two equal keys; the other's content would be lost unseen.
      if (!seen.insert(key).second) ctx_.report(it->first, full(key.c_str()), "duplicate key");
      if (consumed_.count(key) == 0) {
        std::string allowed;
        for (const auto& k : consumed_) allowed += (allowed.empty() ? "" : ", ") + k;
        ctx_.report(it->first, full(key.c_str()),
                    allowed.empty() ? "unknown key" : fmt::format("unknown key (allowed here: {})", allowed));
      }
    }
  }

 private:
  YAML::Node take(const char* key, bool required) {
    consumed_.insert(key);
    // A section that is missing or not a mapping was reported once already;
    // its keys are not reported again.
    if (!valid_ || !present()) return YAML::Node(YAML::NodeType::Undefined);
    const YAML::Node& map = node_;
    YAML::Node v = map[key];
    if (!v.IsDefined()) {
      if (required) ctx_.report(mark(), full(key), "missing required key");
      return YAML::Node(YAML::NodeType::Undefined);
    }
    if (v.IsNull()) {
      ctx_.report(v, full(key), "has no value");
      return YAML::Node(YAML::NodeType::Undefined);
    }
    return v;
  }
  static std::string text(const YAML::Node& v) { return v.IsScalar() ? v.Scalar() : std::string("<not a scalar>"); }
  std::string full(const char* key) const { return path_.empty() ? key : path_ + "." + key; }

  Context& ctx_;
  YAML::Node node_;
  std::string path_;
  YAML::Mark mark_;
  bool valid_{true};
  std::set<std::string> consumed_;
};

/// Parses `text` and hands the root to `read(root, ctx)`; YAML syntax errors
/// become issues too. Returns every issue found.
template <typename Read>
std::vector<Issue> parseDocument(const std::string& text, const std::string& file, Read&& read) {
  Context ctx{file, {}};
  try {
    const YAML::Node root = YAML::Load(text);
    read(root, ctx);
  } catch (const YAML::ParserException& e) {
    ctx.report(e.mark, "", "YAML syntax error: " + e.msg);
  } catch (const YAML::Exception& e) {
    ctx.report(e.mark, "", "cannot read YAML: " + e.msg);
  }
  return std::move(ctx.issues);
}

/// The whole file, or the issue saying why it could not be read; `what`
/// names it in the message ("config file", "scenario file").
inline bool readTextFile(const std::string& path, std::string_view what, std::string& text,
                         std::vector<Issue>& issues) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    issues.push_back({path, 0, 0, "", fmt::format("cannot open the {}", what)});
    return false;
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) {
    issues.push_back({path, 0, 0, "", fmt::format("cannot read the {}", what)});
    return false;
  }
  text = buffer.str();
  return true;
}

}  // namespace usard::schema
