#include "usard/daemon/map_state.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <fmt/format.h>

#include "usard/daemon/little_endian.hpp"
#include "usard/daemon/persistence.hpp"
#include "usard/daemon/world_model_journal.hpp"

namespace usard::daemon {
namespace {

static_assert(std::endian::native == std::endian::little || std::endian::native == std::endian::big,
              "the codec writes bytes one by one and does not depend on the host order");

constexpr std::int8_t kUnknownCell = -128;

std::int8_t quantize(float log_odds, float min_l, float max_l) noexcept {
  const float bound = std::max(std::fabs(min_l), std::fabs(max_l));
  const float scaled = std::clamp(log_odds / bound, -1.0F, 1.0F) * 127.0F;
  return static_cast<std::int8_t>(std::lround(scaled));
}

float dequantize(std::int8_t cell, float min_l, float max_l) noexcept {
  const float bound = std::max(std::fabs(min_l), std::fabs(max_l));
  return std::clamp(static_cast<float>(cell) / 127.0F * bound, min_l, max_l);
}

}  // namespace

std::string encodeMapState(const slam::LogOddsGrid& grid, const Pose2D& robot_pose, double time_s) {
  // The box of observed cells: a grown grid carries margins never seen.
  slam::CellBox known{{0, 0}, {-1, -1}};
  bool any = false;
  if (!grid.empty()) {
    const slam::CellBox b = grid.bounds();
    for (int y = b.min.y; y <= b.max.y; ++y) {
      for (int x = b.min.x; x <= b.max.x; ++x) {
        if (!grid.isKnown({x, y})) continue;
        if (!any) {
          known = {{x, y}, {x, y}};
          any = true;
        }
        known.min = {std::min(known.min.x, x), std::min(known.min.y, y)};
        known.max = {std::max(known.max.x, x), std::max(known.max.y, y)};
      }
    }
  }
  const auto width = static_cast<std::uint32_t>(any ? known.width() : 0);
  const auto height = static_cast<std::uint32_t>(any ? known.height() : 0);
  const slam::LogOddsGridOptions& o = grid.options();
  std::string out(kMapStateMagic);
  out.reserve(out.size() + 100 + std::size_t{width} * height);
  putF64(out, o.resolution_m);
  putF64(out, o.free_probability);
  putF64(out, o.occupied_probability);
  putF32(out, o.min_log_odds);
  putF32(out, o.max_log_odds);
  putI32(out, known.min.x);
  putI32(out, known.min.y);
  putU32(out, width);
  putU32(out, height);
  putF64(out, robot_pose.x);
  putF64(out, robot_pose.y);
  putF64(out, robot_pose.yaw);
  putF64(out, time_s);
  for (std::uint32_t j = 0; j < height; ++j) {
    for (std::uint32_t i = 0; i < width; ++i) {
      const slam::CellIndex c{known.min.x + static_cast<int>(i), known.min.y + static_cast<int>(j)};
      const std::int8_t v = grid.isKnown(c) ? quantize(grid.logOdds(c), o.min_log_odds, o.max_log_odds) : kUnknownCell;
      out.push_back(static_cast<char>(v));
    }
  }
  putU32(out, journalCrc({reinterpret_cast<const std::uint8_t*>(out.data()), out.size()}));
  return out;
}

Expected<MapState> decodeMapState(std::span<const std::uint8_t> bytes) noexcept {
  try {
    if (bytes.size() < kMapStateMagic.size() + 4 ||
        std::memcmp(bytes.data(), kMapStateMagic.data(), kMapStateMagic.size()) != 0) {
      return tl::unexpected(Error::protocol(fmt::format("does not start with {}", kMapStateMagic)));
    }
    const auto body = bytes.first(bytes.size() - 4);
    LittleEndianReader tail(bytes.last(4));
    std::uint32_t crc = 0;
    (void)tail.u32(crc);
    if (journalCrc(body) != crc) return tl::unexpected(Error::protocol("its CRC does not match (torn or corrupt)"));
    LittleEndianReader in(body.subspan(kMapStateMagic.size()));
    slam::LogOddsGridOptions o;
    std::int32_t min_x = 0, min_y = 0;
    std::uint32_t width = 0, height = 0;
    Pose2D pose;
    double time_s = 0.0;
    in.f64(o.resolution_m);
    in.f64(o.free_probability);
    in.f64(o.occupied_probability);
    in.f32(o.min_log_odds);
    in.f32(o.max_log_odds);
    in.i32(min_x);
    in.i32(min_y);
    in.u32(width);
    in.u32(height);
    in.f64(pose.x);
    in.f64(pose.y);
    in.f64(pose.yaw);
    in.f64(time_s);
    if (!in.ok()) return tl::unexpected(Error::protocol("its header is short"));
    const bool sane_options = std::isfinite(o.resolution_m) && o.resolution_m >= 0.005 && o.resolution_m <= 1.0 &&
                              o.free_probability > 0.0 && o.free_probability < 0.5 && o.occupied_probability > 0.5 &&
                              o.occupied_probability < 1.0 && std::isfinite(o.min_log_odds) &&
                              std::isfinite(o.max_log_odds) && o.min_log_odds < 0.0F && o.max_log_odds > 0.0F &&
                              o.max_log_odds <= 100.0F && o.min_log_odds >= -100.0F;
    if (!sane_options) return tl::unexpected(Error::protocol("its grid options are out of range"));
    if (!std::isfinite(pose.x) || !std::isfinite(pose.y) || !std::isfinite(pose.yaw) || !std::isfinite(time_s) ||
        std::fabs(pose.x) > 1e6 || std::fabs(pose.y) > 1e6) {
      return tl::unexpected(Error::protocol("its robot pose is not a pose"));
    }
    const std::uint64_t cells = std::uint64_t{width} * height;
    constexpr std::int64_t kMaxIndex = std::int64_t{1} << 30;
    if (cells > kMaxMapStateCells || std::abs(std::int64_t{min_x}) > kMaxIndex ||
        std::abs(std::int64_t{min_y}) > kMaxIndex) {
      return tl::unexpected(Error::protocol(fmt::format("it claims {} x {} cells", width, height)));
    }
    if (in.left() != cells) {
      return tl::unexpected(Error::protocol(fmt::format("it holds {} cell bytes, not {}", in.left(), cells)));
    }
    const auto raw = in.take(static_cast<std::size_t>(cells));
    MapState state{slam::LogOddsGrid(o), pose, time_s};
    if (cells > 0) {
      state.grid.growToContain(
          {{min_x, min_y}, {min_x + static_cast<int>(width) - 1, min_y + static_cast<int>(height) - 1}});
    }
    for (std::uint32_t j = 0; j < height; ++j) {
      for (std::uint32_t i = 0; i < width; ++i) {
        const auto v = static_cast<std::int8_t>(raw[std::size_t{j} * width + i]);
        if (v == kUnknownCell) continue;
        state.grid.setLogOdds({min_x + static_cast<int>(i), min_y + static_cast<int>(j)},
                              dequantize(v, o.min_log_odds, o.max_log_odds));
      }
    }
    return state;
  } catch (const std::exception& e) {
    // Allocation only (the sizes are bounded above).
    return tl::unexpected(Error::internal(fmt::format("cannot hold the map: {}", e.what())));
  }
}

Status writeMapState(const std::string& directory, const slam::LogOddsGrid& grid, const Pose2D& robot_pose,
                     double time_s) {
  namespace fs = std::filesystem;
  const fs::path newest = fs::path(directory) / kMapStateFile;
  const fs::path previous = fs::path(directory) / kPreviousMapStateFile;
  const std::string bytes = encodeMapState(grid, robot_pose, time_s);
  // The newest becomes the fallback first: a crash between the two steps
  // leaves the fallback, which a reader finds.
  std::error_code ec;
  if (fs::exists(newest, ec)) {
    fs::rename(newest, previous, ec);
    if (ec)
      return fail(
          Error::io(fmt::format("{}: cannot keep it as {}: {}", newest.string(), previous.string(), ec.message())));
  }
  return writeFileAtomically(newest.string(), bytes);
}

RestoredMap readMapState(const std::string& directory) {
  namespace fs = std::filesystem;
  RestoredMap out;
  for (const std::string_view name : {kMapStateFile, kPreviousMapStateFile}) {
    const fs::path path = fs::path(directory) / name;
    std::error_code ec;
    if (!fs::exists(path, ec)) continue;
    std::ifstream in(path, std::ios::binary);
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (!in.good() && !in.eof()) {
      out.warnings.push_back(fmt::format("{}: cannot be read", path.string()));
      continue;
    }
    auto decoded = decodeMapState(bytes);
    if (!decoded) {
      out.warnings.push_back(fmt::format("{}: {}: not used", path.string(), decoded.error().message));
      continue;
    }
    if (name == kPreviousMapStateFile && !out.warnings.empty()) {
      out.warnings.push_back(fmt::format("using the previous map state {}", path.string()));
    }
    out.map.emplace(std::move(*decoded));
    break;
  }
  return out;
}

}  // namespace usard::daemon
