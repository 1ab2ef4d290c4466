#include "usard/daemon/persistence.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

namespace usard::daemon {
namespace {
// strerror() is not thread-safe; the error category's message is.
std::string errnoText() {
  return std::error_code(errno, std::generic_category()).message();
}
}  // namespace

Status ensureDirectory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return fail(Error::io("cannot create directory '" + dir + "': " + ec.message()));
  if (!std::filesystem::is_directory(dir, ec)) return fail(Error::io("'" + dir + "' is not a directory"));
  return {};
}

std::string temporaryPathFor(const std::string& path) {
  const std::filesystem::path target(path);
  const std::filesystem::path dir = target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  return (dir / ("." + target.filename().string() + ".tmp")).string();
}

namespace {
/// fsync, close, rename over `path`, fsync of the directory; closes `fd`
/// and removes `tmp` on failure.
Status commit(int fd, const std::string& tmp, const std::string& path) {
  if (::fsync(fd) != 0) {
    const std::string why = errnoText();
    ::close(fd);
    ::unlink(tmp.c_str());
    return fail(Error::io("fsync of '" + tmp + "' failed: " + why));
  }
  if (::close(fd) != 0) {
    const std::string why = errnoText();
    ::unlink(tmp.c_str());
    return fail(Error::io("close of '" + tmp + "' failed: " + why));
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = errnoText();
    ::unlink(tmp.c_str());
    return fail(Error::io("cannot rename '" + tmp + "' to '" + path + "': " + why));
  }
  const std::filesystem::path target(path);
  const std::filesystem::path dir = target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int rc = ::fsync(dfd);
    const std::string why = errnoText();
    ::close(dfd);
    if (rc != 0) return fail(Error::io("fsync of directory '" + dir.string() + "' failed: " + why));
  }
  return {};
}
}  // namespace

WriteResult writeAll(int fd, std::string_view bytes) noexcept {
  WriteResult r;
  while (r.written < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + r.written, bytes.size() - r.written);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      r.error = n == 0 ? -1 : errno;
      break;
    }
    r.written += static_cast<std::size_t>(n);
  }
  return r;
}

std::string writeErrorText(int error) {
  return error == -1 ? std::string("no space written") : std::error_code(error, std::generic_category()).message();
}

Status writeFileAtomically(const std::string& path, const std::string& contents) {
  const std::string tmp = temporaryPathFor(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0640);
  if (fd < 0) return fail(Error::io("cannot create '" + tmp + "': " + errnoText()));
  if (const WriteResult w = writeAll(fd, contents); w.error != 0) {
    ::close(fd);
    ::unlink(tmp.c_str());
    return fail(Error::io("cannot write '" + tmp + "': " + writeErrorText(w.error)));
  }
  return commit(fd, tmp, path);
}

Status publishTemporaryFile(const std::string& tmp, const std::string& path) {
  const int fd = ::open(tmp.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) {
    const std::string why = errnoText();
    ::unlink(tmp.c_str());
    return fail(Error::io("cannot open '" + tmp + "': " + why));
  }
  // The library created it with 0666 less the umask; outputs are 0640.
  if (::fchmod(fd, 0640) != 0) {
    const std::string why = errnoText();
    ::close(fd);
    ::unlink(tmp.c_str());
    return fail(Error::io("cannot set mode 0640 on '" + tmp + "': " + why));
  }
  return commit(fd, tmp, path);
}

}  // namespace usard::daemon
