#include "usard/core/time_ordered_merge.hpp"

namespace usard {

std::optional<std::size_t> selectNextSource(std::span<const MergeSource> sources, std::size_t* blocker) noexcept {
  std::optional<std::size_t> best;
  for (std::size_t i = 0; i < sources.size(); ++i) {
    if (!sources[i].head) continue;
    if (!best || *sources[i].head < *sources[*best].head) best = i;
  }
  if (!best) return std::nullopt;
  const TimePoint t = *sources[*best].head;
  for (std::size_t j = 0; j < sources.size(); ++j) {
    if (j == *best || sources[j].head || sources[j].finished) continue;
    // Ties go to the lower index, so a stream with a lower index must have
    // promised strictly later samples, a higher one at least as late.
    const bool safe = j < *best ? sources[j].watermark > t : sources[j].watermark >= t;
    if (!safe) {
      if (blocker != nullptr) *blocker = j;
      return std::nullopt;
    }
  }
  return best;
}

}  // namespace usard
