#pragma once

// The operator's verdicts (confirm, discard) travel from the status thread
// to the fusion thread, which alone owns the world model, and the fusion
// thread's answer travels back. Both hand-offs are bounded SPSC queues.
//
// Overflow policy: a full request queue refuses the request at once (the
// operator gets a "busy" error and nothing changes); a full reply queue
// cannot happen while one request waits at a time (the status side holds a
// mutex across its round trip), and a reply that comes after its requester
// gave up is recognised by its sequence number and dropped.

#include <chrono>
#include <cstdint>
#include <mutex>
#include <optional>

#include "usard/core/spsc_ring.hpp"
#include "usard/core/worldmodel/world_model.hpp"
#include "usard/hal/doorbell.hpp"

namespace usard::daemon {

struct VerdictRequest {
  std::uint64_t sequence{0};
  std::uint32_t object_id{0};
  worldmodel::ObjectState verdict{worldmodel::ObjectState::kConfirmed};
};

struct VerdictReply {
  std::uint64_t sequence{0};
  worldmodel::WorldModel::VerdictResult result{worldmodel::WorldModel::VerdictResult::kUnknownId};
  worldmodel::ObjectState state{worldmodel::ObjectState::kPending};  ///< the object's state afterwards
  double time_s{0.0};                                                ///< the fused time at which it was applied
};

class OperatorRequests {
 public:
  static constexpr std::size_t kCapacity = 8;
  OperatorRequests() : requests_(kCapacity), replies_(kCapacity) {}

  /// Any thread but the fusion thread: hands the verdict over, rings
  /// `doorbell` and waits up to `timeout` for the fusion thread's answer.
  /// Nullopt when it did not come in time (the request may still be
  /// applied later: the caller says so) or the queue was full.
  enum class Failure : std::uint8_t { kBusy, kTimedOut };
  struct Outcome {
    std::optional<VerdictReply> reply;
    Failure failure{Failure::kTimedOut};
  };
  Outcome request(std::uint32_t object_id, worldmodel::ObjectState verdict, hal::Doorbell& doorbell,
                  std::chrono::milliseconds timeout);

  /// Fusion thread, real-time: applies every waiting request with `apply`
  /// (a VerdictReply(const VerdictRequest&) callable) and answers it. True
  /// when there was any.
  template <typename Apply>
  bool serve(Apply&& apply) noexcept {
    bool any = false;
    while (const VerdictRequest* r = requests_.front()) {
      VerdictReply reply = apply(*r);
      reply.sequence = r->sequence;
      requests_.pop();
      (void)replies_.tryPush(reply);  // cannot be full: see the overflow policy
      any = true;
    }
    return any;
  }

  [[nodiscard]] std::uint64_t refused() const noexcept { return refused_; }
  [[nodiscard]] std::uint64_t timedOut() const noexcept { return timed_out_; }

 private:
  std::mutex round_trip_;  ///< one request in flight at a time
  std::uint64_t next_sequence_{1};
  std::uint64_t refused_{0}, timed_out_{0};  ///< under round_trip_
  SpscFifo<VerdictRequest> requests_;
  SpscFifo<VerdictReply> replies_;
};

}  // namespace usard::daemon
