#pragma once

// Little-endian field writers and a bounds-checked reader for the state
// files (the world model's journal and snapshots, the map state). A read
// past the end fails and leaves the reader failed: a caller checks ok()
// once after a run of reads.

#include <bit>
#include <cstdint>
#include <cstring>
#include <span>
#include <string>

namespace usard::daemon {

inline void putU8(std::string& out, std::uint8_t v) {
  out.push_back(static_cast<char>(v));
}
inline void putU32(std::string& out, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void putU64(std::string& out, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}
inline void putI32(std::string& out, std::int32_t v) {
  putU32(out, static_cast<std::uint32_t>(v));
}
inline void putI64(std::string& out, std::int64_t v) {
  putU64(out, static_cast<std::uint64_t>(v));
}
inline void putF64(std::string& out, double v) {
  putU64(out, std::bit_cast<std::uint64_t>(v));
}
inline void putF32(std::string& out, float v) {
  putU32(out, std::bit_cast<std::uint32_t>(v));
}

class LittleEndianReader {
 public:
  explicit LittleEndianReader(std::span<const std::uint8_t> bytes) : bytes_(bytes) {}
  bool u8(std::uint8_t& v) {
    if (left() < 1) return fail();
    v = bytes_[at_++];
    return true;
  }
  bool u32(std::uint32_t& v) {
    if (left() < 4) return fail();
    v = 0;
    for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(bytes_[at_++]) << (8 * i);
    return true;
  }
  bool u64(std::uint64_t& v) {
    if (left() < 8) return fail();
    v = 0;
    for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(bytes_[at_++]) << (8 * i);
    return true;
  }
  bool i32(std::int32_t& v) {
    std::uint32_t u = 0;
    if (!u32(u)) return false;
    v = static_cast<std::int32_t>(u);
    return true;
  }
  bool i64(std::int64_t& v) {
    std::uint64_t u = 0;
    if (!u64(u)) return false;
    v = static_cast<std::int64_t>(u);
    return true;
  }
  bool f64(double& v) {
    std::uint64_t u = 0;
    if (!u64(u)) return false;
    v = std::bit_cast<double>(u);
    return true;
  }
  bool f32(float& v) {
    std::uint32_t u = 0;
    if (!u32(u)) return false;
    v = std::bit_cast<float>(u);
    return true;
  }
  /// The next `n` bytes, in place; empty (and failed) when fewer are left.
  std::span<const std::uint8_t> take(std::size_t n) {
    if (left() < n) {
      (void)fail();
      return {};
    }
    const auto out = bytes_.subspan(at_, n);
    at_ += n;
    return out;
  }
  [[nodiscard]] std::size_t position() const { return at_; }
  [[nodiscard]] std::size_t left() const { return bytes_.size() - at_; }
  [[nodiscard]] bool ok() const { return ok_; }

 private:
  bool fail() {
    ok_ = false;
    return false;
  }
  std::span<const std::uint8_t> bytes_;
  std::size_t at_{0};
  bool ok_{true};
};

}  // namespace usard::daemon
