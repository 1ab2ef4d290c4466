#pragma once

#include <chrono>
#include <string>

#include <nlohmann/json.hpp>
#include <tl/expected.hpp>

namespace usard::usarctl {

/// Exit codes of usarctl, after sysexits.h where one fits.
enum ExitCode : int {
  kOk = 0,
  kDaemonError = 1,  ///< the daemon answered with an error
  kUsage = 64,       ///< EX_USAGE
  kNotRunning = 69,  ///< EX_UNAVAILABLE: nobody listens on the socket
  kTimeout = 75,     ///< EX_TEMPFAIL: no answer in time
  kBadReply = 76,    ///< EX_PROTOCOL: the answer is not a reply
};

struct ClientError {
  ExitCode code;
  std::string message;
};

/// The default socket: $USARD_SOCKET, else /run/usard/usard.sock.
std::string defaultSocketPath();

/// Sends one request line and returns the parsed reply object.
tl::expected<nlohmann::json, ClientError> request(const std::string& socket_path, const nlohmann::json& request,
                                                  std::chrono::milliseconds timeout);

/// A systemctl-status-like summary of a `status` result.
std::string formatStatus(const nlohmann::json& status, bool color);
/// A `victims` or `hazmats` result as a table, one object per line.
std::string formatObjects(const nlohmann::json& result, const std::string& list_name);
/// The pose reply as a line for people: metres and degrees, 1-sigma.
std::string formatPose(const nlohmann::json& pose);

}  // namespace usard::usarctl
