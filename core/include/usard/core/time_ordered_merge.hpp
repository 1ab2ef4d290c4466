#pragma once

#include <cstddef>
#include <optional>
#include <span>

#include "usard/core/time.hpp"

namespace usard {

/// One input stream as the merger sees it at a moment.
struct MergeSource {
  std::optional<TimePoint> head;  ///< time of the oldest queued sample, if any
  TimePoint watermark{};          ///< the stream promises no later sample is older than this
  bool finished{false};           ///< the stream has ended; no sample will follow
};

/// Picks the source whose head must be processed next so that samples from
/// all sources are handled in (time, source index) order, as Cartographer's
/// OrderedMultiQueue does. A head may go only once every other source has
/// either a later head, a watermark past it, or has finished; otherwise a
/// sample that is still in flight could overtake it.
///
/// Returns nullopt when nothing may go yet (or nothing is queued).
/// `blocker`, when given, is set to the source that holds things up.
std::optional<std::size_t> selectNextSource(std::span<const MergeSource> sources,
                                            std::size_t* blocker = nullptr) noexcept;

}  // namespace usard
