#include "usard/emulators/emulator_host.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <pty.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

namespace usard::emulators {
namespace {

void closeFd(int& fd) {
  if (fd >= 0) ::close(fd);
  fd = -1;
}

void setNonBlocking(int fd) {
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
}

// Closes a TCP socket so that the peer gets a reset, not a FIN.
void resetSocket(int& fd) {
  if (fd < 0) return;
  const linger hard{1, 0};
  ::setsockopt(fd, SOL_SOCKET, SO_LINGER, &hard, sizeof hard);
  closeFd(fd);
}

}  // namespace

EmulatorHost::EmulatorHost(Link link, std::unique_ptr<ByteDevice> device, std::string link_path)
    : link_(link), device_(std::move(device)), link_path_(std::move(link_path)) {}

Expected<std::unique_ptr<EmulatorHost>> EmulatorHost::start(Link link, std::unique_ptr<ByteDevice> device,
                                                            const std::string& link_path) {
  if (link == Link::kPty && link_path.empty()) return fail(Error::invalidArgument("a pty emulator needs a link path"));
  std::unique_ptr<EmulatorHost> host(new EmulatorHost(link, std::move(device), link_path));
  if (auto opened = host->openLink(); !opened) return fail(opened.error());
  host->thread_ = std::jthread([raw = host.get()](const std::stop_token& stop) { raw->pump(stop); });
  return host;
}

EmulatorHost::~EmulatorHost() {
  thread_.request_stop();
  if (thread_.joinable()) thread_.join();
  closeLink();
  if (listen_fd_ >= 0) closeFd(listen_fd_);
}

Status EmulatorHost::openLink() {
  if (link_ == Link::kPty) {
    int master = -1;
    int slave = -1;
    if (::openpty(&master, &slave, nullptr, nullptr, nullptr) != 0)
      return fail(Error::io(std::string("openpty: ") + std::strerror(errno)));
    termios tio{};
    ::tcgetattr(slave, &tio);
    ::cfmakeraw(&tio);
    ::tcsetattr(slave, TCSANOW, &tio);
    setNonBlocking(master);
    const char* name = ::ttyname(slave);
    if (name == nullptr) {
      ::close(master);
      ::close(slave);
      return fail(Error::io("ttyname failed"));
    }
    ::unlink(link_path_.c_str());
    if (::symlink(name, link_path_.c_str()) != 0) {
      ::close(master);
      ::close(slave);
      return fail(Error::io("symlink " + link_path_ + ": " + std::strerror(errno)));
    }
    master_fd_ = master;
    slave_fd_ = slave;
    endpoint_ = link_path_;
    return {};
  }
  // TCP: the same port on every replug, as a sensor keeps its address.
  std::uint16_t port = 0;
  if (!endpoint_.empty()) {
    port = static_cast<std::uint16_t>(std::stoi(endpoint_.substr(endpoint_.rfind(':') + 1)));
  } else if (!link_path_.empty()) {
    port = static_cast<std::uint16_t>(std::stoi(link_path_));  // a port asked for
  }
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) return fail(Error::io(std::string("socket: ") + std::strerror(errno)));
  const int one = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(port);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0 || ::listen(fd, 1) != 0) {
    const int e = errno;
    ::close(fd);
    return fail(Error::io(std::string("bind/listen: ") + std::strerror(e)));
  }
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  listen_fd_ = fd;
  endpoint_ = "127.0.0.1:" + std::to_string(ntohs(addr.sin_port));
  return {};
}

void EmulatorHost::closeLink() {
  if (link_ == Link::kPty) {
    closeFd(master_fd_);
    closeFd(slave_fd_);
    ::unlink(link_path_.c_str());
  } else {
    resetSocket(client_fd_);
    closeFd(listen_fd_);
  }
}

void EmulatorHost::withDevice(const std::function<void(ByteDevice&, TimePoint now)>& f) {
  std::lock_guard lock(mutex_);
  f(*device_, clock_.now());
}

void EmulatorHost::unplug() {
  std::lock_guard lock(mutex_);
  closeLink();
  plugged_ = false;
}

Status EmulatorHost::replug() {
  std::lock_guard lock(mutex_);
  if (plugged_) return {};
  if (auto opened = openLink(); !opened) return opened;
  device_->powerCycle(clock_.now());
  plugged_ = true;
  return {};
}

void EmulatorHost::resetConnection() {
  std::lock_guard lock(mutex_);
  if (client_fd_ < 0) return;
  resetSocket(client_fd_);
  device_->connectionClosed(clock_.now());
}

void EmulatorHost::setBurstPeriod(Duration period) {
  std::lock_guard lock(mutex_);
  burst_period_ = period;
}

std::uint64_t EmulatorHost::connections() const {
  std::lock_guard lock(mutex_);
  return connections_;
}

void EmulatorHost::pump(const std::stop_token& stop) {
  std::vector<std::uint8_t> out;
  std::vector<std::uint8_t> unsent;
  std::uint8_t buffer[4096];
  while (!stop.stop_requested()) {
    int data_fd = -1;
    int accept_fd = -1;
    int wait_ms = 2;
    {
      std::lock_guard lock(mutex_);
      data_fd = link_ == Link::kPty ? master_fd_ : client_fd_;
      accept_fd = link_ == Link::kTcp && client_fd_ < 0 ? listen_fd_ : -1;
      const TimePoint due = device_->nextDue();
      const TimePoint now = clock_.now();
      if (due <= now || !unsent.empty()) wait_ms = 0;
    }
    pollfd fds[2];
    int n = 0;
    if (data_fd >= 0) fds[n++] = {data_fd, POLLIN, 0};
    if (accept_fd >= 0) fds[n++] = {accept_fd, POLLIN, 0};
    if (n == 0) {
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
      continue;
    }
    if (wait_ms > 0) ::poll(fds, static_cast<nfds_t>(n), wait_ms);

    std::lock_guard lock(mutex_);
    const TimePoint now = clock_.now();
    const int current = link_ == Link::kPty ? master_fd_ : client_fd_;
    if (link_ == Link::kTcp && client_fd_ < 0 && listen_fd_ >= 0) {
      const int client = ::accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
      if (client >= 0) {
        client_fd_ = client;
        ++connections_;
        unsent.clear();
      }
      continue;
    }
    if (current < 0 || current != data_fd) continue;  // unplugged meanwhile
    const ssize_t got = ::read(current, buffer, sizeof buffer);
    if (got > 0) {
      device_->receive({buffer, static_cast<std::size_t>(got)}, now);
    } else if (link_ == Link::kTcp && (got == 0 || (errno != EAGAIN && errno != EINTR))) {
      closeFd(client_fd_);
      device_->connectionClosed(now);
      unsent.clear();
      continue;
    }
    if (burst_period_ > Duration::zero() && now - last_burst_ < burst_period_) continue;
    out.clear();
    device_->transmitDue(now, out);
    if (!out.empty()) last_burst_ = now;
    unsent.insert(unsent.end(), out.begin(), out.end());
    // A host that does not read loses the oldest bytes, as a device's
    // transmit buffer does.
    constexpr std::size_t kMaxUnsent = 64 * 1024;
    if (unsent.size() > kMaxUnsent)
      unsent.erase(unsent.begin(), unsent.begin() + static_cast<std::ptrdiff_t>(unsent.size() - kMaxUnsent));
    if (unsent.empty()) continue;
    const ssize_t wrote = link_ == Link::kTcp ? ::send(current, unsent.data(), unsent.size(), MSG_NOSIGNAL)
                                              : ::write(current, unsent.data(), unsent.size());
    if (wrote > 0) unsent.erase(unsent.begin(), unsent.begin() + wrote);
  }
}

}  // namespace usard::emulators
