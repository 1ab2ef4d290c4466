#include "usard/daemon/operator_requests.hpp"

#include <thread>

namespace usard::daemon {

OperatorRequests::Outcome OperatorRequests::request(std::uint32_t object_id, worldmodel::ObjectState verdict,
                                                    hal::Doorbell& doorbell, std::chrono::milliseconds timeout) {
  std::lock_guard lock(round_trip_);
  const std::uint64_t sequence = next_sequence_++;
  if (!requests_.tryPush(VerdictRequest{sequence, object_id, verdict})) {
    ++refused_;
    return {std::nullopt, Failure::kBusy};
  }
  doorbell.ring();
  const auto until = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    while (VerdictReply* reply = replies_.front()) {
      const VerdictReply r = *reply;
      replies_.pop();
      if (r.sequence == sequence) return {r, Failure::kTimedOut};
      // An older request's answer, which came after it gave up: dropped.
    }
    if (std::chrono::steady_clock::now() >= until) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ++timed_out_;
  return {std::nullopt, Failure::kTimedOut};
}

}  // namespace usard::daemon
