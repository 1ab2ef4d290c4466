#pragma once

namespace usard::daemon {

/// The usard process: arguments, config, signals, systemd, lifecycle.
/// Returns the exit status (0, or 78 for a configuration error, ...).
int runUsard(int argc, char** argv);

}  // namespace usard::daemon
