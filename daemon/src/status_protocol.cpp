#include "usard/daemon/status_protocol.hpp"

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

namespace usard::daemon {

tl::expected<StatusRequest, ProtocolError> parseStatusRequest(std::string_view line) noexcept {
  try {
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line.empty()) {
      return tl::unexpected(ProtocolError{"bad_request", "empty line; send one JSON object per line", {}});
    }
    // A key given twice would let the last one win unseen
    // ({"cmd":"status","cmd":"shutdown"} shuts down), so, as the config
    // loader does, such a request is refused. One key set per open object;
    // arrays push an empty marker so that the stack matches the nesting.
    std::vector<std::optional<std::vector<std::string>>> open_objects;
    std::string duplicate;
    const nlohmann::json::parser_callback_t on_event = [&](int /*depth*/, nlohmann::json::parse_event_t event,
                                                           nlohmann::json& parsed) {
      using E = nlohmann::json::parse_event_t;
      switch (event) {
        case E::object_start: open_objects.emplace_back(std::vector<std::string>{}); break;
        case E::array_start: open_objects.emplace_back(std::nullopt); break;
        case E::object_end:
        case E::array_end:
          if (!open_objects.empty()) open_objects.pop_back();
          break;
        case E::key:
          if (!open_objects.empty() && open_objects.back() && parsed.is_string()) {
            auto& keys = *open_objects.back();
            const auto& key = parsed.get_ref<const std::string&>();
            if (std::find(keys.begin(), keys.end(), key) != keys.end()) {
              if (duplicate.empty()) duplicate = key;
            } else {
              keys.push_back(key);
            }
          }
          break;
        case E::value: break;
      }
      return true;
    };
    nlohmann::json doc = nlohmann::json::parse(line.begin(), line.end(), on_event, /*allow_exceptions=*/false);
    if (doc.is_discarded()) {
      return tl::unexpected(ProtocolError{"bad_json", "the line is not valid JSON", {}});
    }
    if (!duplicate.empty()) {
      return tl::unexpected(
          ProtocolError{"bad_request", "duplicate key \"" + duplicate + "\"; give each key once", {}});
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

std::string StatusClient::describe() const {
  std::string text = "client #" + std::to_string(connection) + " (pid " + std::to_string(pid);
  if (!command.empty()) text += " " + command;
  text += ", uid " + std::to_string(uid) + ")";
  return text;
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
