#include "usard/drivers/transport.hpp"

#include <fcntl.h>
#include <linux/serial.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/file.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

namespace usard::drivers {
namespace {

int pollTimeoutMs(Duration timeout) {
  if (timeout <= Duration::zero()) return 0;
  // Round up, so a short wait is a wait and not a busy loop.
  return static_cast<int>((timeout.count() + 999'999) / 1'000'000);
}

std::string errnoText(int e) {
  return std::strerror(e);
}

bool isGone(int e) {
  return e == EIO || e == ENXIO || e == ENODEV || e == EPIPE || e == ECONNRESET || e == ENOTCONN || e == ETIMEDOUT ||
         e == EHOSTUNREACH || e == ENETUNREACH || e == EBADF;
}

}  // namespace

FdTransport::FdTransport(int fd, std::string description) noexcept : fd_(fd), description_(std::move(description)) {}

FdTransport::~FdTransport() {
  close();
}

void FdTransport::close() noexcept {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

Expected<std::size_t> FdTransport::read(std::span<std::uint8_t> buffer, Duration timeout) noexcept {
  if (fd_ < 0) return fail(Error::unavailable(description_ + ": not open"));
  pollfd p{fd_, POLLIN, 0};
  const int ready = ::poll(&p, 1, pollTimeoutMs(timeout));
  if (ready < 0) {
    if (errno == EINTR) return std::size_t{0};
    return fail(Error::io(description_ + ": poll: " + errnoText(errno)));
  }
  if (ready == 0) return std::size_t{0};
  if ((p.revents & POLLIN) == 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0)
    return fail(Error::unavailable(description_ + ": the device hung up (unplugged?)"));
  const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
  if (n > 0) return static_cast<std::size_t>(n);
  if (n == 0) return fail(Error::unavailable(description_ + ": end of stream (unplugged or connection closed)"));
  if (errno == EAGAIN || errno == EINTR) return std::size_t{0};
  const int e = errno;
  if (isGone(e)) return fail(Error::unavailable(description_ + ": " + errnoText(e) + " (unplugged?)"));
  return fail(Error::io(description_ + ": read: " + errnoText(e)));
}

Status FdTransport::write(std::span<const std::uint8_t> bytes) noexcept {
  if (fd_ < 0) return fail(Error::unavailable(description_ + ": not open"));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(100);
  std::size_t done = 0;
  while (done < bytes.size()) {
    // send() with MSG_NOSIGNAL on sockets: a peer's reset must not raise SIGPIPE.
    ssize_t n = ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
    if (n < 0 && errno == ENOTSOCK) n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    const int e = n < 0 ? errno : EAGAIN;
    if (e == EINTR) continue;
    if (e != EAGAIN) {
      if (isGone(e)) return fail(Error::unavailable(description_ + ": " + errnoText(e) + " (unplugged?)"));
      return fail(Error::io(description_ + ": write: " + errnoText(e)));
    }
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return fail(Error::io(description_ + ": write timed out (device not reading)"));
    pollfd p{fd_, POLLOUT, 0};
    (void)::poll(&p, 1, static_cast<int>(left.count()));
  }
  return {};
}

void FdTransport::flushInput() noexcept {
  if (fd_ < 0) return;
  if (::tcflush(fd_, TCIFLUSH) == 0) return;
  // Not a tty: drain what is queued.
  std::uint8_t sink[512];
  while (::recv(fd_, sink, sizeof sink, MSG_DONTWAIT) > 0) {
  }
}

namespace {

speed_t speedFor(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 2000000: return B2000000;
    case 4000000: return B4000000;
    default: return B0;
  }
}

}  // namespace

Expected<std::unique_ptr<FdTransport>> openSerialPort(const std::string& path, int baud) {
  const speed_t speed = speedFor(baud);
  if (speed == B0) return fail(Error::config(path + ": unsupported bit rate " + std::to_string(baud)));
  const int fd = ::open(path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT)
      return fail(Error::unavailable(path + ": no such device (unplugged? check the /dev/serial/by-id path)"));
    if (e == EACCES)
      return fail(Error::unavailable(path + ": permission denied (the service user needs the 'dialout' group)"));
    if (e == EBUSY) return fail(Error::unavailable(path + ": busy: another process holds it exclusively"));
    return fail(Error::unavailable(path + ": open: " + errnoText(e)));
  }
  auto transport = std::make_unique<FdTransport>(fd, path);
  if (::flock(fd, LOCK_EX | LOCK_NB) != 0) {
    const int e = errno;
    if (e == EWOULDBLOCK)
      return fail(Error::unavailable(path + ": already in use by another process (try: lsof " + path + ")"));
    return fail(Error::io(path + ": flock: " + errnoText(e)));
  }
  (void)::ioctl(fd, TIOCEXCL);
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) return fail(Error::io(path + ": not a serial port: " + errnoText(errno)));
  ::cfmakeraw(&tio);
  tio.c_cflag |= CLOCAL | CREAD;
  tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS | PARENB);
  tio.c_iflag |= IGNPAR;
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  ::cfsetispeed(&tio, speed);
  ::cfsetospeed(&tio, speed);
  if (::tcsetattr(fd, TCSANOW, &tio) != 0) return fail(Error::io(path + ": tcsetattr: " + errnoText(errno)));
  // USB-serial adapters (FTDI) hold bytes for their latency timer, 16 ms by
  // default; low-latency mode sets it to 1 ms where the driver allows.
  serial_struct serial{};
  if (::ioctl(fd, TIOCGSERIAL, &serial) == 0) {
    serial.flags |= ASYNC_LOW_LATENCY;
    (void)::ioctl(fd, TIOCSSERIAL, &serial);
  }
  ::tcflush(fd, TCIOFLUSH);
  return transport;
}

Expected<std::unique_ptr<FdTransport>> connectTcp(const std::string& host_port, Duration timeout) {
  const auto colon = host_port.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == host_port.size())
    return fail(Error::config("'" + host_port + "' is not host:port"));
  const std::string host = host_port.substr(0, colon);
  const std::string port = host_port.substr(colon + 1);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  hints.ai_flags = AI_NUMERICSERV;
  addrinfo* found = nullptr;
  if (const int rc = ::getaddrinfo(host.c_str(), port.c_str(), &hints, &found); rc != 0)
    return fail(Error::unavailable(host_port + ": " + ::gai_strerror(rc)));
  std::string last_error = "no address";
  for (addrinfo* a = found; a != nullptr; a = a->ai_next) {
    const int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (fd < 0) {
      last_error = errnoText(errno);
      continue;
    }
    auto transport = std::make_unique<FdTransport>(fd, host_port);
    int rc = ::connect(fd, a->ai_addr, a->ai_addrlen);
    if (rc != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      rc = ::poll(&p, 1, pollTimeoutMs(timeout));
      if (rc == 0) {
        last_error = "no answer within " + std::to_string(pollTimeoutMs(timeout)) + " ms";
        continue;
      }
      int so_error = 0;
      socklen_t len = sizeof so_error;
      ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so_error, &len);
      rc = so_error == 0 ? 0 : -1;
      errno = so_error;
    }
    if (rc != 0) {
      last_error = errnoText(errno);
      continue;
    }
    const int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    ::setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &one, sizeof one);
    const int idle_s = 2;
    const int interval_s = 1;
    const int probes = 3;
    ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &idle_s, sizeof idle_s);
    ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &interval_s, sizeof interval_s);
    ::setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &probes, sizeof probes);
    ::freeaddrinfo(found);
    return transport;
  }
  ::freeaddrinfo(found);
  return fail(Error::unavailable(host_port + ": cannot connect: " + last_error));
}

}  // namespace usard::drivers
