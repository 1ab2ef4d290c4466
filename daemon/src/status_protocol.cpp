#include "usard/daemon/status_protocol.hpp"

namespace usard::daemon {

tl::expected<StatusRequest, ProtocolError> parseStatusRequest(std::string_view line) noexcept {
  try {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) {
      return tl::unexpected(ProtocolError{"bad_request", "empty line; send one JSON object per line", {}});
    }
    nlohmann::json doc = nlohmann::json::parse(line.begin(), line.end(), nullptr, /*allow_exceptions=*/false);
    if (doc.is_discarded()) {
      return tl::unexpected(ProtocolError{"bad_json", "the line is not valid JSON", {}});
    }
    if (!doc.is_object()) {
      return tl::unexpected(
          ProtocolError{"bad_request", "a request must be a JSON object like {\"cmd\":\"status\"}", {}});
    }
    StatusRequest req;
    if (auto it = doc.find("id"); it != doc.end()) req.id = *it;
    const auto cmd = doc.find("cmd");
    if (cmd == doc.end() || !cmd->is_string()) {
      return tl::unexpected(ProtocolError{"bad_request", "missing string field \"cmd\"", req.id});
    }
    req.cmd = cmd->get<std::string>();
    if (auto it = doc.find("args"); it != doc.end()) {
      if (!it->is_object()) return tl::unexpected(ProtocolError{"bad_request", "\"args\" must be an object", req.id});
      req.args = *it;
    } else {
      req.args = nlohmann::json::object();
    }
    for (const auto& [key, value] : doc.items()) {
      if (key != "cmd" && key != "id" && key != "args") {
        return tl::unexpected(ProtocolError{"bad_request", "unknown field \"" + key + "\"", req.id});
      }
    }
    return req;
  } catch (const std::exception& e) {  // allocation failure and the like
    return tl::unexpected(ProtocolError{"internal", e.what(), {}});
  }
}

namespace {
std::string dumpLine(const nlohmann::json& j) {
  return j.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}
}  // namespace

std::string okReply(const nlohmann::json& id, const nlohmann::json& result) {
  nlohmann::json reply = {{"ok", true}, {"result", result}};
  if (!id.is_null()) reply["id"] = id;
  return dumpLine(reply);
}

std::string errorReply(const ProtocolError& error) {
  nlohmann::json reply = {{"ok", false}, {"error", {{"code", error.code}, {"message", error.message}}}};
  if (!error.id.is_null()) reply["id"] = error.id;
  return dumpLine(reply);
}

}  // namespace usard::daemon
