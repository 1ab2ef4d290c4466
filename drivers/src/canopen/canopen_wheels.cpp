#include "usard/drivers/canopen/canopen_wheels.hpp"

#include <cstdio>

namespace usard::drivers::canopen {
namespace {

std::string objectName(std::uint16_t index, std::uint8_t sub) {
  char text[16];
  std::snprintf(text, sizeof text, "0x%04X:%02X", index, sub);
  return text;
}

}  // namespace

CanopenWheels::CanopenWheels(CanChannelFactory open_channel, CanopenWheelOptions options, Publisher& publisher)
    : open_channel_(std::move(open_channel)), options_(options), publisher_(publisher) {}

std::vector<CanopenWheels::Write> CanopenWheels::configuration(std::uint8_t node) const {
  const std::uint32_t cob = kTpdo1 + node;
  return {
      {0x1800, 1, 0x80000000U | cob, 4},  // TPDO1 off while it is remapped
      {0x1A00, 0, 0, 1},
      {0x1A00, 1, 0x60640020, 4},  // position actual value, INT32
      {0x1A00, 2, 0x606C0020, 4},  // velocity actual value, INT32
      {0x1A00, 0, 2, 1},
      {0x1800, 2, 1, 1},    // on every SYNC
      {0x1800, 1, cob, 4},  // TPDO1 on
      {0x1017, 0, options_.heartbeat_ms, 2},
  };
}

Status CanopenWheels::sendFrame(const hal::CanFrame& f) {
  Status sent = channel_->write(f);
  if (!sent && sent.error().code == Error::Code::kUnavailable &&
      sent.error().message.find("transmit queue full") != std::string::npos) {
    ++tx_full_;
    publisher_.core().noteError(sent.error().message);
    return {};  // counted; the SYNC window or the SDO timeout notices what was lost
  }
  return sent;
}

Status CanopenWheels::open() {
  publisher_.core().setState(hal::DeviceState::kOpening);
  channel_.reset();
  auto channel = open_channel_();
  if (!channel) return fail(channel.error());
  channel_ = std::move(*channel);
  state_ = State::kConfiguring;
  nodes_[0] = Node{};
  nodes_[1] = Node{};
  nodes_[0].id = options_.left_node;
  nodes_[1].id = options_.right_node;
  config_node_ = 0;
  config_step_ = -1;
  sync_outstanding_ = false;
  return nextConfigStep(publisher_.core().clock().now());
}

Status CanopenWheels::nextConfigStep(TimePoint now) {
  sdo_resends_ = 0;
  if (config_step_ < 0) {
    // Both nodes to pre-operational, where PDOs may be remapped.
    for (const Node& n : nodes_)
      if (auto s = sendFrame(encodeNmt(NmtCommand::kEnterPreOperational, n.id)); !s) return s;
    config_step_ = 0;
  }
  const auto writes = configuration(nodes_[config_node_].id);
  if (static_cast<std::size_t>(config_step_) >= writes.size()) {
    if (auto s = sendFrame(encodeNmt(NmtCommand::kStart, nodes_[config_node_].id)); !s) return s;
    nodes_[config_node_].last_heartbeat = now;
    if (++config_node_ == nodes_.size()) {
      state_ = State::kRunning;
      next_sync_ = now;
      publisher_.core().setState(hal::DeviceState::kStreaming);
      publisher_.core().health().setDeviceInfo("CANopen nodes " + std::to_string(options_.left_node) + " (left), " +
                                               std::to_string(options_.right_node) + " (right) on " +
                                               channel_->describe());
      return {};
    }
    config_step_ = 0;
  }
  const Write w = configuration(nodes_[config_node_].id)[static_cast<std::size_t>(config_step_)];
  sdo_sent_ = now;
  return sendFrame(encodeSdoDownload(nodes_[config_node_].id, w.index, w.sub, w.value, w.size));
}

void CanopenWheels::sync(TimePoint now, const std::stop_token& stop) {
  if (sync_outstanding_) {
    // The SYNC window closed: a node that did not answer lost its sample.
    for (const Node& n : nodes_) {
      if (!n.tpdo_in) {
        ++missed_tpdos_;
        publisher_.core().noteError("node " + std::to_string(n.id) + ": TPDO1 missing in its SYNC window");
      }
    }
  }
  for (Node& n : nodes_) n.tpdo_in = false;
  (void)stop;
  if (auto s = sendFrame(encodeSync()); !s) publisher_.core().noteError(s.error().message);
  last_sync_ = now;
  sync_outstanding_ = true;
}

Status CanopenWheels::handle(const CanEvent& event, TimePoint now, const std::stop_token& stop) {
  switch (event.kind) {
    case CanEvent::Kind::kNone: return {};
    case CanEvent::Kind::kBusOff: return fail(Error::unavailable(channel_->describe() + ": CAN bus-off"));
    case CanEvent::Kind::kErrorPassive:
      publisher_.core().noteError(channel_->describe() + ": CAN controller error passive");
      return {};
    case CanEvent::Kind::kBusError: publisher_.core().noteError(channel_->describe() + ": CAN bus error"); return {};
    case CanEvent::Kind::kRestarted:
      publisher_.core().noteError(channel_->describe() + ": CAN controller restarted after bus-off");
      return {};
    case CanEvent::Kind::kFrame: break;
  }
  if (event.rtr) return {};
  if (state_ == State::kConfiguring) {
    if (const auto r = decodeSdoResponse(event.frame); r && r->node == nodes_[config_node_].id) {
      const Write w = configuration(r->node)[static_cast<std::size_t>(config_step_)];
      if (r->index != w.index || r->sub != w.sub) return {};
      if (r->kind == SdoResponse::Kind::kAbort) {
        char code[16];
        std::snprintf(code, sizeof code, "0x%08X", r->abort_code);
        return fail(Error::protocol("node " + std::to_string(r->node) + ": SDO write of " + objectName(w.index, w.sub) +
                                    " aborted: " + std::string(describeSdoAbort(r->abort_code)) + " (" + code + ")"));
      }
      ++config_step_;
      return nextConfigStep(now);
    }
  }
  const auto decoded = decode(event.frame);
  const auto* message = std::get_if<Message>(&decoded);
  if (message == nullptr) {
    const DecodeError e = std::get<DecodeError>(decoded);
    if (e == DecodeError::kBadLength && (event.frame.id & 0x780U) == kTpdo1) {
      publisher_.core().noteError("node " + std::to_string(event.frame.id & 0x7FU) +
                                  ": TPDO1 of the wrong length (is its mapping what we wrote?)");
      publisher_.core().countDeviceDrops(1);
    }
    return {};
  }
  Node* node = nullptr;
  const auto nodeOf = [&](std::uint8_t id) -> Node* {
    for (Node& n : nodes_)
      if (n.id == id) return &n;
    return nullptr;
  };
  if (const auto* hb = std::get_if<Heartbeat>(message)) {
    node = nodeOf(hb->node);
    if (node == nullptr) return {};
    node->last_heartbeat = now;
    if (hb->state == NmtState::kBootUp && state_ == State::kRunning)
      return fail(Error::unavailable("node " + std::to_string(hb->node) + " rebooted: reconfiguring"));
    if (state_ == State::kRunning && hb->state != NmtState::kOperational)
      publisher_.core().noteError("node " + std::to_string(hb->node) + " left the operational state");
    return {};
  }
  if (const auto* em = std::get_if<Emergency>(message)) {
    if (nodeOf(em->node) == nullptr) return {};
    ++emergencies_;
    char code[8];
    std::snprintf(code, sizeof code, "0x%04X", em->error_code);
    publisher_.core().noteError("node " + std::to_string(em->node) + " EMCY " + code + ": " +
                                std::string(describeEmergency(em->error_code)));
    return {};
  }
  if (const auto* pv = std::get_if<PositionVelocity>(message)) {
    node = nodeOf(pv->node);
    if (node == nullptr || state_ != State::kRunning || !sync_outstanding_) return {};
    node->position = pv->position;
    node->velocity = pv->velocity;
    node->tpdo_in = true;
    if (nodes_[0].tpdo_in && nodes_[1].tpdo_in) {
      sync_outstanding_ = false;
      hal::WheelEncoderSample& out = publisher_.draft();
      out.left_ticks = options_.left_sign * nodes_[0].unwrap.update(nodes_[0].position);
      out.right_ticks = options_.right_sign * nodes_[1].unwrap.update(nodes_[1].position);
      out.left_ticks_per_s = options_.left_sign * static_cast<double>(nodes_[0].velocity);
      out.right_ticks_per_s = options_.right_sign * static_cast<double>(nodes_[1].velocity);
      // Every node sampled its encoder when the SYNC went out.
      (void)publisher_.publish(last_sync_, toNanos(last_sync_), stop);
    }
  }
  return {};
}

hal::StepResult CanopenWheels::step(const std::stop_token& stop) noexcept {
  if (!channel_ || state_ == State::kFailed) return hal::StepResult::kFailed;
  const hal::Clock& clock = publisher_.core().clock();
  const auto failed = [&](const Error& e) {
    state_ = State::kFailed;
    publisher_.core().noteError(e.message);
    return hal::StepResult::kFailed;
  };
  const Duration period = durationFromSeconds(1.0 / options_.sync_rate_hz);
  TimePoint now = clock.now();
  const Duration wait =
      state_ == State::kRunning ? std::max(next_sync_ - now, Duration::zero()) : std::chrono::milliseconds(5);
  auto event = channel_->read(std::min<Duration>(wait, period));
  if (!event) return failed(event.error());
  now = clock.now();
  if (auto handled = handle(*event, now, stop); !handled) return failed(handled.error());
  // Drain what else is queued without waiting.
  for (int i = 0; i < 64 && event->kind != CanEvent::Kind::kNone; ++i) {
    event = channel_->read(Duration::zero());
    if (!event) return failed(event.error());
    if (auto handled = handle(*event, now, stop); !handled) return failed(handled.error());
  }
  if (state_ == State::kConfiguring) {
    if (now - sdo_sent_ > options_.sdo_timeout) {
      if (sdo_resends_++ >= 1)
        return failed(Error::unavailable("node " + std::to_string(nodes_[config_node_].id) + ": no SDO reply within " +
                                         std::to_string(options_.sdo_timeout.count() / 1'000'000) + " ms, twice"));
      const Write w = configuration(nodes_[config_node_].id)[static_cast<std::size_t>(config_step_)];
      sdo_sent_ = now;
      if (auto s = sendFrame(encodeSdoDownload(nodes_[config_node_].id, w.index, w.sub, w.value, w.size)); !s)
        return failed(s.error());
    }
    return hal::StepResult::kOk;
  }
  const Duration heartbeat_limit = 3 * std::chrono::milliseconds(options_.heartbeat_ms);
  for (const Node& n : nodes_) {
    if (now - n.last_heartbeat > heartbeat_limit)
      return failed(Error::unavailable("node " + std::to_string(n.id) + ": heartbeat lost for " +
                                       std::to_string((now - n.last_heartbeat).count() / 1'000'000) + " ms"));
  }
  if (now >= next_sync_) {
    sync(now, stop);
    next_sync_ += period;
    if (next_sync_ < now) next_sync_ = now + period;  // fell behind: do not burst
  }
  if (missed_tpdos_ != reported_missed_) {
    publisher_.core().countDeviceDrops(missed_tpdos_ - reported_missed_);
    reported_missed_ = missed_tpdos_;
  }
  publisher_.advanceWatermark(last_sync_ - period);
  return hal::StepResult::kOk;
}

void CanopenWheels::close() noexcept {
  channel_.reset();
}

}  // namespace usard::drivers::canopen
