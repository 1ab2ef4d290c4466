#include "usard/drivers/can/can_channel.hpp"

#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace usard::drivers {

FdCanChannel::FdCanChannel(int fd, std::string description) noexcept : fd_(fd), description_(std::move(description)) {}

FdCanChannel::~FdCanChannel() {
  if (fd_ >= 0) ::close(fd_);
}

Expected<CanEvent> FdCanChannel::read(Duration timeout) noexcept {
  pollfd p{fd_, POLLIN, 0};
  const int ms = timeout <= Duration::zero() ? 0 : static_cast<int>((timeout.count() + 999'999) / 1'000'000);
  const int ready = ::poll(&p, 1, ms);
  if (ready < 0 && errno != EINTR) return fail(Error::io(description_ + ": poll: " + std::strerror(errno)));
  if (ready <= 0) return CanEvent{};
  if ((p.revents & POLLIN) == 0 && (p.revents & (POLLHUP | POLLERR | POLLNVAL)) != 0)
    return fail(Error::unavailable(description_ + ": the CAN interface went away"));
  can_frame raw{};
  const ssize_t n = ::recv(fd_, &raw, sizeof raw, MSG_DONTWAIT);
  if (n == 0) return fail(Error::unavailable(description_ + ": the CAN link closed"));
  if (n < 0) {
    if (errno == EAGAIN || errno == EINTR) return CanEvent{};
    if (errno == ENETDOWN) return fail(Error::unavailable(description_ + ": the CAN interface is down"));
    return fail(Error::io(description_ + ": read: " + std::strerror(errno)));
  }
  if (static_cast<std::size_t>(n) != sizeof raw)
    return fail(Error::protocol(description_ + ": a CAN record of " + std::to_string(n) + " bytes"));
  CanEvent e;
  if ((raw.can_id & CAN_ERR_FLAG) != 0) {
    // Error frames: the class is in the id, the details in the data.
    if ((raw.can_id & CAN_ERR_BUSOFF) != 0) {
      e.kind = CanEvent::Kind::kBusOff;
    } else if ((raw.can_id & CAN_ERR_RESTARTED) != 0) {
      e.kind = CanEvent::Kind::kRestarted;
    } else if ((raw.can_id & CAN_ERR_CRTL) != 0 &&
               (raw.data[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0) {
      e.kind = CanEvent::Kind::kErrorPassive;
    } else {
      e.kind = CanEvent::Kind::kBusError;
    }
    return e;
  }
  if ((raw.can_id & CAN_EFF_FLAG) != 0) return CanEvent{};  // 29-bit ids are not CANopen's: ignore
  e.kind = CanEvent::Kind::kFrame;
  e.rtr = (raw.can_id & CAN_RTR_FLAG) != 0;
  e.frame.id = raw.can_id & CAN_SFF_MASK;
  e.frame.dlc = raw.can_dlc > 8 ? 8 : raw.can_dlc;
  std::memcpy(e.frame.data.data(), raw.data, 8);
  return e;
}

Status FdCanChannel::write(const hal::CanFrame& frame) noexcept {
  can_frame raw{};
  raw.can_id = frame.id & CAN_SFF_MASK;
  raw.can_dlc = frame.dlc > 8 ? 8 : frame.dlc;
  std::memcpy(raw.data, frame.data.data(), 8);
  const ssize_t n = ::send(fd_, &raw, sizeof raw, MSG_DONTWAIT | MSG_NOSIGNAL);
  if (n == static_cast<ssize_t>(sizeof raw)) return {};
  if (n < 0 && (errno == ENOBUFS || errno == EAGAIN))
    return fail(Error::unavailable(description_ + ": transmit queue full (bus-off, or nobody acknowledging)"));
  if (n < 0 && (errno == ENETDOWN || errno == EPIPE || errno == ECONNRESET || errno == ENXIO))
    return fail(Error::unavailable(description_ + ": " + std::strerror(errno)));
  return fail(Error::io(description_ + ": write: " + (n < 0 ? std::strerror(errno) : "short write")));
}

Expected<std::unique_ptr<FdCanChannel>> openSocketCan(const std::string& interface) {
  const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_CLOEXEC | SOCK_NONBLOCK, CAN_RAW);
  if (fd < 0) {
    const int e = errno;
    if (e == EAFNOSUPPORT || e == EPROTONOSUPPORT)
      return fail(
          Error::unavailable("this kernel has no SocketCAN (AF_CAN): load it with 'modprobe can_raw' "
                             "(and the adapter's driver), then 'ip link set " +
                             interface + " up type can bitrate 500000'"));
    return fail(Error::unavailable("CAN socket: " + std::string(std::strerror(e))));
  }
  auto channel = std::make_unique<FdCanChannel>(fd, interface);
  if (interface.size() >= IFNAMSIZ) return fail(Error::config("CAN interface name '" + interface + "' is too long"));
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, interface.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) != 0)
    return fail(Error::unavailable("no CAN interface '" + interface + "' (" + std::strerror(errno) +
                                   "; is the adapter plugged in and the link up?)"));
  const can_err_mask_t errors = CAN_ERR_MASK;
  ::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &errors, sizeof errors);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0)
    return fail(Error::unavailable("bind to CAN interface '" + interface + "': " + std::strerror(errno)));
  return channel;
}

}  // namespace usard::drivers
