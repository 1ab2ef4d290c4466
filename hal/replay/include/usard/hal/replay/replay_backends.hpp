#pragma once

#include <memory>

#include "usard/hal/backend_registry.hpp"

namespace usard::hal::replay {

/// What the replay devices of one run share: where replayed time starts.
/// On the simulated clock a recording's time 0 is sim time 0, so a replay
/// gives the recorded sample times bit for bit; on the monotonic clock (a
/// bench run mixing replayed and real devices) it is when the first replay
/// device opened, the same for all of them.
struct ReplayContext;

std::shared_ptr<ReplayContext> makeReplayContext();

/// Registers the "replay" backend of every sensor class. Each device reads
/// its own samples from the bag named by its endpoint and plays them at the
/// clock's pace: recorded speed on a real-time clock, as fast as the
/// consumers take them on a free-running simulated one.
void registerReplayBackends(BackendRegistry& registry, std::shared_ptr<ReplayContext> context);

}  // namespace usard::hal::replay
