#include "usard/tools/progress_bar.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <utility>

namespace usard::tools {

ProgressBar::ProgressBar(std::size_t total, std::string unit)
    : total_(total), unit_(std::move(unit)), tty_(isatty(STDERR_FILENO) != 0) {}

void ProgressBar::update(std::size_t done) {
  const auto now = std::chrono::steady_clock::now();
  if (done != total_ && now - last_ < std::chrono::milliseconds(tty_ ? 100 : 5000)) return;
  last_ = now;
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const int width = 30;
  const auto filled = static_cast<int>(width * done / std::max<std::size_t>(total_, 1));
  const double eta = done > 0 ? elapsed * static_cast<double>(total_ - done) / static_cast<double>(done) : 0.0;
  std::fprintf(stderr, "%s[%s%s] %zu/%zu %s  %.0f s elapsed, %.0f s left%s", tty_ ? "\r" : "",
               std::string(static_cast<std::size_t>(filled), '#').c_str(),
               std::string(static_cast<std::size_t>(width - filled), '.').c_str(), done, total_, unit_.c_str(), elapsed,
               eta, tty_ ? "" : "\n");
  if (done == total_ && tty_) std::fprintf(stderr, "\n");
}

}  // namespace usard::tools
