#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "usard/core/error.hpp"

namespace usard::daemon {

/// Writes `contents` to `path` so that a crash or power cut leaves either the
/// old file or the new one, never a torn one: write a temporary file, fsync
/// it, rename it over the target, fsync the directory. On failure the
/// temporary file is removed and the old file is left as it was; a failed
/// fsync is never retried on the same descriptor.
Status writeFileAtomically(const std::string& path, const std::string& contents);

/// The hidden temporary file a writer fills before publishTemporaryFile:
/// ".NAME.tmp" beside `path`.
std::string temporaryPathFor(const std::string& path);

/// The second half of writeFileAtomically, for files that a library writes
/// itself (libtiff): sets mode 0640 on `tmp`, fsyncs it, renames it over
/// `path` and fsyncs the directory. On failure `tmp` is removed.
Status publishTemporaryFile(const std::string& tmp, const std::string& path);

/// Writes all of `bytes` to `fd`, going on after short writes and EINTR.
/// `error` is 0, the errno of the failed write, or -1 when write(2) wrote
/// nothing (a full device can answer so); writeErrorText names it.
struct WriteResult {
  std::size_t written{0};
  int error{0};
};
WriteResult writeAll(int fd, std::string_view bytes) noexcept;
std::string writeErrorText(int error);

/// Creates `dir` and its parents if missing.
Status ensureDirectory(const std::string& dir);

}  // namespace usard::daemon
