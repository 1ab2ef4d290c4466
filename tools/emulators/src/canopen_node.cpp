#include "usard/emulators/canopen_node.hpp"

#include <fcntl.h>
#include <linux/can.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "usard/drivers/canopen/codec.hpp"

namespace usard::emulators {

namespace co = drivers::canopen;

namespace {

bool mappable(std::uint16_t index) {
  return index == 0x6064 || index == 0x606C || index == 0x6041;
}

}  // namespace

CanopenNode::CanopenNode(CanopenNodeOptions options) : options_(options) {
  resetObjects();
}

void CanopenNode::resetObjects() {
  const std::uint32_t n = options_.node;
  od_ = {
      {{0x1000, 0}, 0x00020192},                                  // CiA 402 drive
      {{0x1017, 0}, 0},          {{0x1800, 1}, 0x40000180U + n},  // TPDO1 valid, no RTR
      {{0x1800, 2}, 0xFF},                                        // event-driven, as shipped
      {{0x1A00, 0}, 1},          {{0x1A00, 1}, 0x60410010},       // the factory maps the statusword
      {{0x6041, 0}, 0x0237},     {{0x6064, 0}, 0},
      {{0x606C, 0}, 0},          {{0x6077, 0}, 0},
  };
  for (std::uint8_t s = 2; s <= 8; ++s) od_[{0x1A00, s}] = 0;
}

void CanopenNode::powerCycle(TimePoint now) {
  power_on_ = now;
  resetObjects();
  state_ = 0x7F;
  sync_count_ = 0;
  next_heartbeat_ = TimePoint::max();
  out_.clear();
  hal::CanFrame boot;
  boot.id = co::kHeartbeat + options_.node;
  boot.dlc = 1;
  boot.data[0] = 0x00;
  queue(now + std::chrono::milliseconds(10), boot);
}

std::int32_t CanopenNode::positionAt(TimePoint t) const {
  const double travelled = toSeconds(t - power_on_) * options_.velocity_counts_s;
  const auto counts = static_cast<std::int64_t>(travelled);
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(options_.position_start) +
                                   static_cast<std::uint32_t>(counts));
}

std::uint32_t CanopenNode::objectValue(std::uint16_t index, std::uint8_t sub) const {
  const auto it = od_.find({index, sub});
  return it == od_.end() ? 0 : it->second;
}

void CanopenNode::queue(TimePoint due, const hal::CanFrame& f) {
  if (!out_.empty()) due = std::max(due, out_.back().first);
  out_.emplace_back(due, f);
}

void CanopenNode::sendEmergency(std::uint16_t code, TimePoint now) {
  co::Emergency e;
  e.node = options_.node;
  e.error_code = code;
  e.error_register = code == 0 ? 0 : 0x01;
  queue(now, co::encode(e));
}

void CanopenNode::receive(const hal::CanFrame& frame, TimePoint now) {
  if (silent_) return;
  const std::uint32_t id = frame.id & 0x7FFU;
  if (id == co::kNmt && frame.dlc == 2 && (frame.data[1] == 0 || frame.data[1] == options_.node)) {
    switch (static_cast<co::NmtCommand>(frame.data[0])) {
      case co::NmtCommand::kStart: state_ = 0x05; break;
      case co::NmtCommand::kStop: state_ = 0x04; break;
      case co::NmtCommand::kEnterPreOperational: state_ = 0x7F; break;
      case co::NmtCommand::kResetNode:
      case co::NmtCommand::kResetCommunication: powerCycle(now); break;
    }
    return;
  }
  if (id == co::kSync && frame.dlc == 0) {
    const std::uint32_t cob = od_[{0x1800, 1}];
    const std::uint32_t type = od_[{0x1800, 2}];
    if (state_ != 0x05 || (cob & 0x80000000U) != 0 || type == 0 || type > 240) return;
    if (++sync_count_ % static_cast<int>(type) != 0) return;
    hal::CanFrame pdo;
    pdo.id = cob & 0x7FFU;
    std::size_t at = 0;
    for (std::uint8_t s = 1; s <= od_[{0x1A00, 0}] && s <= 8; ++s) {
      const std::uint32_t entry = od_[{0x1A00, s}];
      const auto index = static_cast<std::uint16_t>(entry >> 16U);
      const std::size_t bytes = (entry & 0xFFU) / 8;
      std::uint32_t value = od_[{index, 0}];
      if (index == 0x6064) value = static_cast<std::uint32_t>(positionAt(now));
      if (index == 0x606C) value = static_cast<std::uint32_t>(options_.velocity_counts_s);
      for (std::size_t b = 0; b < bytes && at < 8; ++b) pdo.data[at++] = static_cast<std::uint8_t>(value >> (8U * b));
    }
    pdo.dlc = options_.tpdo_length_override != 0 ? options_.tpdo_length_override : static_cast<std::uint8_t>(at);
    queue(now + options_.tpdo_delay, pdo);
    return;
  }
  if (id == co::kSdoRequest + options_.node) handleSdo(frame, now);
}

void CanopenNode::handleSdo(const hal::CanFrame& frame, TimePoint now) {
  ++sdo_requests_;
  const TimePoint due = now + std::chrono::microseconds(500);
  const auto request = co::decodeSdoRequest(frame);
  const std::uint8_t n = options_.node;
  if (!request) return queue(due, co::encodeSdoAbort(n, 0, 0, 0x05040001));
  const auto key = std::make_pair(request->index, request->sub);
  const auto abort = [&](std::uint32_t code) { queue(due, co::encodeSdoAbort(n, request->index, request->sub, code)); };
  const auto it = od_.find(key);
  if (it == od_.end()) {
    const bool index_known =
        std::any_of(od_.begin(), od_.end(), [&](const auto& e) { return e.first.first == request->index; });
    return abort(index_known ? 0x06090011 : 0x06020000);
  }
  if (!request->download) {
    std::uint32_t value = it->second;
    if (request->index == 0x6064) value = static_cast<std::uint32_t>(positionAt(now));
    const int size = request->index == 0x1017 || request->index == 0x6077 || request->index == 0x6041 ? 2
                     : request->index == 0x1800 && request->sub == 2                                  ? 1
                                                                                                      : 4;
    return queue(due, co::encodeSdoUploadData(n, request->index, request->sub, value, size));
  }
  const std::uint16_t index = request->index;
  if (index == 0x1000 || index >= 0x6000) return abort(0x06010002);  // read-only
  const bool pdo_object = index == 0x1800 || index == 0x1A00;
  if (pdo_object && state_ == 0x05) return abort(0x08000022);
  if (index == 0x1A00 && request->sub >= 1) {
    const bool pdo_valid = (od_[{0x1800, 1}] & 0x80000000U) == 0;
    if (od_[{0x1A00, 0}] != 0 || pdo_valid) return abort(0x08000022);
    const auto mapped = static_cast<std::uint16_t>(request->value >> 16U);
    if (!mappable(mapped) || (options_.refuse_mapping && mapped == 0x6064)) return abort(0x06040041);
  }
  if (index == 0x1A00 && request->sub == 0) {
    std::uint32_t bits = 0;
    for (std::uint8_t s = 1; s <= request->value && s <= 8; ++s) bits += od_[{0x1A00, s}] & 0xFFU;
    if (request->value > 8 || bits > 64) return abort(0x06040042);
  }
  it->second = request->value;
  if (index == 0x1017) {
    next_heartbeat_ = request->value == 0 ? TimePoint::max() : now + std::chrono::milliseconds(request->value);
  }
  queue(due, co::encodeSdoDownloadDone(n, request->index, request->sub));
}

void CanopenNode::transmitDue(TimePoint now, std::vector<hal::CanFrame>& out) {
  if (silent_) {
    out_.clear();
    return;
  }
  const std::uint32_t period_ms = od_[{0x1017, 0}];
  while (period_ms > 0 && next_heartbeat_ <= now) {
    hal::CanFrame hb;
    hb.id = co::kHeartbeat + options_.node;
    hb.dlc = 1;
    hb.data[0] = state_;
    queue(next_heartbeat_, hb);
    next_heartbeat_ += std::chrono::milliseconds(period_ms);
  }
  while (!out_.empty() && out_.front().first <= now) {
    out.push_back(out_.front().second);
    out_.pop_front();
  }
}

TimePoint CanopenNode::nextDue() const {
  if (silent_) return TimePoint::max();
  TimePoint next = out_.empty() ? TimePoint::max() : out_.front().first;
  const auto it = od_.find({0x1017, 0});
  if (it != od_.end() && it->second > 0) next = std::min(next, next_heartbeat_);
  return next;
}

// ---- CanBusHost ---------------------------------------------------------------

CanBusHost::CanBusHost(std::vector<std::unique_ptr<CanBusDevice>> nodes) : nodes_(std::move(nodes)) {}

Expected<std::unique_ptr<CanBusHost>> CanBusHost::start(std::vector<std::unique_ptr<CanBusDevice>> nodes) {
  std::unique_ptr<CanBusHost> host(new CanBusHost(std::move(nodes)));
  if (auto ok = host->reconnect(); !ok) return fail(ok.error());
  const TimePoint now = host->clock_.now();
  for (auto& n : host->nodes_) n->powerCycle(now);
  host->thread_ = std::jthread([raw = host.get()](const std::stop_token& stop) { raw->pump(stop); });
  return host;
}

CanBusHost::~CanBusHost() {
  thread_.request_stop();
  if (thread_.joinable()) thread_.join();
  if (bus_fd_ >= 0) ::close(bus_fd_);
  if (driver_fd_ >= 0) ::close(driver_fd_);
}

Status CanBusHost::reconnect() {
  std::lock_guard lock(mutex_);
  int fds[2];
  if (::socketpair(AF_UNIX, SOCK_SEQPACKET | SOCK_CLOEXEC, 0, fds) != 0)
    return fail(Error::io(std::string("socketpair: ") + std::strerror(errno)));
  if (bus_fd_ >= 0) ::close(bus_fd_);
  if (driver_fd_ >= 0) ::close(driver_fd_);
  bus_fd_ = fds[0];
  driver_fd_ = fds[1];
  ::fcntl(bus_fd_, F_SETFL, ::fcntl(bus_fd_, F_GETFL) | O_NONBLOCK);
  ::fcntl(driver_fd_, F_SETFL, ::fcntl(driver_fd_, F_GETFL) | O_NONBLOCK);
  return {};
}

int CanBusHost::takeDriverFd() {
  std::lock_guard lock(mutex_);
  const int fd = driver_fd_;
  driver_fd_ = -1;
  return fd;
}

void CanBusHost::sendErrorFrame(std::uint32_t error_class, std::uint8_t controller_detail) {
  std::lock_guard lock(mutex_);
  can_frame raw{};
  raw.can_id = CAN_ERR_FLAG | error_class;
  raw.can_dlc = 8;
  raw.data[1] = controller_detail;
  (void)::send(bus_fd_, &raw, sizeof raw, MSG_DONTWAIT | MSG_NOSIGNAL);
}

void CanBusHost::withNode(std::size_t i, const std::function<void(CanBusDevice&, TimePoint)>& f) {
  std::lock_guard lock(mutex_);
  f(*nodes_.at(i), clock_.now());
}

std::uint64_t CanBusHost::framesFromDriver() const {
  std::lock_guard lock(mutex_);
  return from_driver_;
}

void CanBusHost::pump(const std::stop_token& stop) {
  std::vector<hal::CanFrame> out;
  while (!stop.stop_requested()) {
    int fd = -1;
    {
      std::lock_guard lock(mutex_);
      fd = bus_fd_;
    }
    pollfd p{fd, POLLIN, 0};
    ::poll(&p, 1, 1);
    std::lock_guard lock(mutex_);
    if (fd != bus_fd_) continue;
    const TimePoint now = clock_.now();
    can_frame raw{};
    while (::recv(bus_fd_, &raw, sizeof raw, MSG_DONTWAIT) == static_cast<ssize_t>(sizeof raw)) {
      ++from_driver_;
      hal::CanFrame f;
      f.id = raw.can_id & CAN_SFF_MASK;
      f.dlc = raw.can_dlc;
      std::memcpy(f.data.data(), raw.data, 8);
      for (auto& n : nodes_) n->receive(f, now);
    }
    out.clear();
    for (auto& n : nodes_) n->transmitDue(now, out);
    for (const auto& f : out) {
      can_frame tx{};
      tx.can_id = f.id;
      tx.can_dlc = f.dlc;
      std::memcpy(tx.data, f.data.data(), 8);
      (void)::send(bus_fd_, &tx, sizeof tx, MSG_DONTWAIT | MSG_NOSIGNAL);
    }
  }
}

}  // namespace usard::emulators
