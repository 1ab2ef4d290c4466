#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <thread>

#include "usard/core/error.hpp"
#include "usard/daemon/config.hpp"
#include "usard/daemon/status_protocol.hpp"

namespace usard::daemon {

/// Answers one parsed request with one reply line. Called on the status
/// thread; must not block for long.
using StatusHandler = std::function<std::string(const StatusRequest&)>;

/// The JSON Lines server on a local Unix stream socket (Boost.Asio), on its
/// own thread. Many clients at once; each is read and written asynchronously,
/// so a slow or stuck client holds up nobody else and never touches the
/// fusion thread. A client that sends but does not read its replies is no
/// longer read from once max_pending_reply_bytes of replies wait for it.
class StatusServer {
 public:
  struct Counters {
    std::atomic<std::uint64_t> connections{0};
    std::atomic<std::uint64_t> rejected_connections{0};
    std::atomic<std::uint64_t> evicted_connections{0};    ///< idle clients an operator replaced
    std::atomic<std::uint64_t> timed_out_connections{0};  ///< idle or partial-line timeouts
    std::atomic<std::uint64_t> requests{0};
    std::atomic<std::uint64_t> bad_requests{0};
    std::atomic<int> clients{0};
  };

  /// Binds `socket_path` (mode 0660), replacing a stale socket file but
  /// refusing to take over one a live daemon still answers on.
  static Expected<std::unique_ptr<StatusServer>> create(const std::string& socket_path, const StatusConfig& config,
                                                        StatusHandler handler);
  ~StatusServer();
  StatusServer(const StatusServer&) = delete;
  StatusServer& operator=(const StatusServer&) = delete;

  void start();
  /// Closes every connection, joins the thread and removes the socket file.
  void stop();

  const std::string& socketPath() const noexcept { return path_; }
  const Counters& counters() const noexcept { return counters_; }

 private:
  struct Impl;
  StatusServer(std::string path, std::unique_ptr<Impl> impl);

  std::string path_;
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  Counters counters_;
};

}  // namespace usard::daemon
