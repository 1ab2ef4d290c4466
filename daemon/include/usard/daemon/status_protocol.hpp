#pragma once

// The status protocol: JSON Lines over a local stream socket. One request
// object per line, one reply object per line:
//   request: {"cmd": "status", "id": <any, optional, echoed>}
//   reply:   {"ok": true,  "id": ..., "result": {...}}
//            {"ok": false, "id": ..., "error": {"code": "...", "message": "..."}}

#include <cstdint>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>
#include <tl/expected.hpp>

namespace usard::daemon {

/// Who is on the other end of a connection (SO_PEERCRED at accept).
struct StatusClient {
  long pid{-1};
  unsigned uid{0};
  unsigned gid{0};
  std::string command;          ///< the peer's /proc/PID/comm, when it could be read
  bool privileged{false};       ///< root or the daemon's own user
  std::uint64_t connection{0};  ///< the server's connection number
  [[nodiscard]] std::string describe() const;
};

struct StatusRequest {
  std::string cmd;
  nlohmann::json id;    ///< null when absent
  nlohmann::json args;  ///< object; empty when absent
  StatusClient client;  ///< filled in by the server
};

struct ProtocolError {
  std::string code;  ///< machine-readable: bad_json, bad_request, line_too_long, unknown_command, ...
  std::string message;
  nlohmann::json id;  ///< the request's id when it could be read
};

/// Parses one request line (without its newline; a trailing '\r' is
/// tolerated). Never throws.
tl::expected<StatusRequest, ProtocolError> parseStatusRequest(std::string_view line) noexcept;

/// Reply lines, without the trailing newline. Never throw: strings that are
/// not valid UTF-8 are replaced, not rejected.
std::string okReply(const nlohmann::json& id, const nlohmann::json& result);
std::string errorReply(const ProtocolError& error);

}  // namespace usard::daemon
