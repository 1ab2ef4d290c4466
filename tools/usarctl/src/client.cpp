#include "usard/usarctl/client.hpp"

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <system_error>

namespace usard::usarctl {
namespace {
constexpr std::size_t kMaxReplyBytes = 64U << 20U;

class Fd {
 public:
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() {
    if (fd_ >= 0) ::close(fd_);
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  int get() const { return fd_; }

 private:
  int fd_;
};

std::string errnoText() {
  return std::error_code(errno, std::generic_category()).message();
}

int remainingMs(std::chrono::steady_clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
  return left.count() > 0 ? static_cast<int>(left.count()) : 0;
}
}  // namespace

std::string defaultSocketPath() {
  const char* env = std::getenv("USARD_SOCKET");  // NOLINT(concurrency-mt-unsafe): single-threaded tool
  return env != nullptr && *env != '\0' ? std::string(env) : std::string("/run/usard/usard.sock");
}

tl::expected<nlohmann::json, ClientError> request(const std::string& socket_path, const nlohmann::json& req,
                                                  std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  sockaddr_un addr{};
  if (socket_path.size() >= sizeof(addr.sun_path)) {
    return tl::unexpected(ClientError{kUsage, "socket path too long: " + socket_path});
  }
  Fd fd(::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (fd.get() < 0) return tl::unexpected(ClientError{kNotRunning, std::string("socket: ") + errnoText()});
  addr.sun_family = AF_UNIX;
  std::memcpy(addr.sun_path, socket_path.c_str(), socket_path.size() + 1);
  if (::connect(fd.get(), reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {  // NOLINT
    return tl::unexpected(
        ClientError{kNotRunning, "usard is not running (cannot connect to " + socket_path + ": " + errnoText() + ")"});
  }
  const std::string line = req.dump() + "\n";
  std::size_t sent = 0;
  while (sent < line.size()) {
    const ssize_t n = ::send(fd.get(), line.data() + sent, line.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return tl::unexpected(ClientError{kNotRunning, std::string("send: ") + errnoText()});
    sent += static_cast<std::size_t>(n);
  }
  std::string reply;
  char buf[65536];
  while (reply.find('\n') == std::string::npos) {
    pollfd p{fd.get(), POLLIN, 0};
    const int ready = ::poll(&p, 1, remainingMs(deadline));
    if (ready < 0 && errno == EINTR) continue;
    if (ready == 0) {
      return tl::unexpected(
          ClientError{kTimeout, "no reply from usard within " + std::to_string(timeout.count()) + " ms"});
    }
    const ssize_t n = ::recv(fd.get(), buf, sizeof buf, 0);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return tl::unexpected(ClientError{kBadReply, "usard closed the connection without a reply"});
    reply.append(buf, static_cast<std::size_t>(n));
    if (reply.size() > kMaxReplyBytes) return tl::unexpected(ClientError{kBadReply, "reply too large"});
  }
  reply.resize(reply.find('\n'));
  nlohmann::json doc = nlohmann::json::parse(reply, nullptr, false);
  if (doc.is_discarded() || !doc.is_object() || !doc.contains("ok")) {
    return tl::unexpected(ClientError{kBadReply, "the reply is not a usard reply: " + reply.substr(0, 200)});
  }
  return doc;
}

}  // namespace usard::usarctl
