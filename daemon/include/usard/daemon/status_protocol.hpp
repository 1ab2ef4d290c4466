#pragma once

// The status protocol: JSON Lines over a local stream socket. One request
// object per line, one reply object per line:
//   request: {"cmd": "status", "id": <any, optional, echoed>}
//   reply:   {"ok": true,  "id": ..., "result": {...}}
//            {"ok": false, "id": ..., "error": {"code": "...", "message": "..."}}

#include <string>
#include <string_view>

#include <nlohmann/json.hpp>
#include <tl/expected.hpp>

namespace usard::daemon {

struct StatusRequest {
  std::string cmd;
  nlohmann::json id;    ///< null when absent
  nlohmann::json args;  ///< object; empty when absent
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
