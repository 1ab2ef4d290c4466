#pragma once

#include <chrono>
#include <cstddef>
#include <string>

namespace usard::tools {

/// A progress bar on stderr: redrawn in place on a terminal, one line every
/// few seconds in a log.
class ProgressBar {
 public:
  ProgressBar(std::size_t total, std::string unit);
  void update(std::size_t done);

 private:
  std::size_t total_;
  std::string unit_;
  bool tty_;
  std::chrono::steady_clock::time_point start_{std::chrono::steady_clock::now()};
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace usard::tools
