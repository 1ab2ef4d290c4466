#include "usard/daemon/status_server.hpp"
#include "usard/daemon/task_pool.hpp"

#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <deque>
#include <fstream>
#include <list>
#include <optional>
#include <vector>

#include <spdlog/spdlog.h>
#include <boost/asio.hpp>

namespace usard::daemon {
namespace asio = boost::asio;
using UnixSocket = asio::local::stream_protocol::socket;

namespace {

/// True when something accepts connections on `path`.
bool someoneListens(const std::string& path) {
  const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
  const bool listening = ::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) == 0;  // NOLINT
  ::close(fd);
  return listening;
}

/// The peer's credentials; privileged is root or the daemon's own user.
StatusClient peerOf(UnixSocket& socket, std::uint64_t connection) {
  StatusClient client;
  client.connection = connection;
  ucred cred{};
  socklen_t len = sizeof cred;
  if (::getsockopt(socket.native_handle(), SOL_SOCKET, SO_PEERCRED, &cred, &len) == 0) {
    client.pid = cred.pid;
    client.uid = cred.uid;
    client.gid = cred.gid;
    client.privileged = cred.uid == 0 || cred.uid == ::geteuid();
    std::ifstream comm("/proc/" + std::to_string(cred.pid) + "/comm");
    std::getline(comm, client.command);
  }
  return client;
}

using SteadyClock = std::chrono::steady_clock;

std::chrono::milliseconds millisecondsOf(double seconds) {
  return std::chrono::milliseconds(static_cast<std::int64_t>(seconds * 1e3));
}

}  // namespace

struct StatusServer::Impl {
  Impl(const StatusConfig& cfg, StatusHandler h, Counters& c)
      : config(cfg), handler(std::move(h)), counters(c), acceptor(io), sweeper(io) {}

  class Session : public std::enable_shared_from_this<Session> {
   public:
    Session(Impl& server, UnixSocket socket, StatusClient client)
        : server_(server), socket_(std::move(socket)), client_(std::move(client)) {
      line_.reserve(server_.config.max_request_bytes);
    }

    void start() { read(); }
    void close() {
      boost::system::error_code ignored;
      socket_.shutdown(UnixSocket::shutdown_both, ignored);
      socket_.close(ignored);
    }
    /// Tells the client why (best effort, never blocking) and closes.
    void closeWith(const std::string& code, const std::string& message) {
      if (!writing_) {
        const std::string reply = errorReply({code, message, {}}) + "\n";
        boost::system::error_code ignored;
        socket_.non_blocking(true, ignored);
        socket_.write_some(asio::buffer(reply), ignored);
      }
      finish();
    }

    const StatusClient& client() const noexcept { return client_; }
    SteadyClock::time_point lastActivity() const noexcept { return last_activity_; }
    /// When the line being received began; nullopt between lines.
    std::optional<SteadyClock::time_point> partialLineSince() const noexcept {
      if (line_.empty() && !discarding_) return std::nullopt;
      return line_started_;
    }

   private:
    void read() {
      if (reading_ || closed_) return;
      if (pending_bytes_ > server_.config.max_pending_reply_bytes) return;  // resumes once replies drain
      reading_ = true;
      socket_.async_read_some(asio::buffer(buffer_),
                              [self = shared_from_this()](const boost::system::error_code& ec, std::size_t n) {
                                self->reading_ = false;
                                if (ec) {
                                  self->finish();
                                  return;
                                }
                                const auto now = SteadyClock::now();
                                self->last_activity_ = now;
                                if (self->line_.empty() && !self->discarding_) self->line_started_ = now;
                                self->consume(n);
                                self->read();
                              });
    }

    void consume(std::size_t n) {
      for (std::size_t i = 0; i < n; ++i) {
        const char c = buffer_[i];
        if (c == '\n') {
          if (discarding_) {
            discarding_ = false;  // the oversized line is over; the next one is read normally
          } else {
            handleLine();
          }
          line_.clear();
          line_started_ = SteadyClock::now();  // the rest of this read starts the next line
          continue;
        }
        if (discarding_) continue;
        if (line_.size() >= server_.config.max_request_bytes) {
          server_.counters.bad_requests.fetch_add(1, std::memory_order_relaxed);
          queueReply(errorReply({"line_too_long",
                                 "request line exceeds " + std::to_string(server_.config.max_request_bytes) +
                                     " bytes; it is ignored up to its newline",
                                 {}}));
          discarding_ = true;
          line_.clear();
          continue;
        }
        line_.push_back(c);
      }
    }

    void handleLine() {
      server_.counters.requests.fetch_add(1, std::memory_order_relaxed);
      auto request = parseStatusRequest(line_);
      if (!request) {
        server_.counters.bad_requests.fetch_add(1, std::memory_order_relaxed);
        queueReply(errorReply(request.error()));
        return;
      }
      request->client = client_;
      try {
        queueReply(server_.handler(*request));
      } catch (const std::exception& e) {
        queueReply(errorReply({"internal", std::string("request failed: ") + e.what(), request->id}));
      }
    }

    void queueReply(std::string reply) {
      reply.push_back('\n');
      pending_bytes_ += reply.size();
      outbox_.push_back(std::move(reply));
      if (!writing_) write();
    }

    void write() {
      if (outbox_.empty() || closed_) return;
      writing_ = true;
      asio::async_write(socket_, asio::buffer(outbox_.front()),
                        [self = shared_from_this()](const boost::system::error_code& ec, std::size_t) {
                          self->writing_ = false;
                          if (ec) {
                            self->finish();
                            return;
                          }
                          self->last_activity_ = SteadyClock::now();
                          self->pending_bytes_ -= self->outbox_.front().size();
                          self->outbox_.pop_front();
                          self->write();
                          self->read();  // in case reading paused for backpressure
                        });
    }

    void finish() {
      if (closed_) return;
      closed_ = true;
      close();
      server_.forget(this);
    }

    Impl& server_;
    UnixSocket socket_;
    StatusClient client_;
    SteadyClock::time_point last_activity_{SteadyClock::now()};
    SteadyClock::time_point line_started_{SteadyClock::now()};
    std::array<char, 4096> buffer_{};
    std::string line_;
    std::deque<std::string> outbox_;
    std::size_t pending_bytes_{0};
    bool reading_{false};
    bool writing_{false};
    bool discarding_{false};
    bool closed_{false};
  };

  void accept() {
    acceptor.async_accept([this](const boost::system::error_code& ec, UnixSocket socket) {
      if (ec) {
        if (ec == asio::error::operation_aborted) return;
        spdlog::warn("status socket: accept failed: {}", ec.message());
        accept();
        return;
      }
      StatusClient client = peerOf(socket, ++connection_number);
      // Ordinary clients leave operator_slots free; an operator (root or
      // our own user) who finds even those taken replaces the client that
      // has been idle longest, so that usarctl always gets in.
      const auto max_all = static_cast<std::size_t>(config.max_clients);
      const auto max_ordinary = max_all - static_cast<std::size_t>(std::max(0, config.operator_slots));
      if (sessions.size() >= (client.privileged ? max_all : max_ordinary)) {
        if (client.privileged && !sessions.empty()) {
          auto idlest = std::min_element(sessions.begin(), sessions.end(), [](const auto& a, const auto& b) {
            return a->lastActivity() < b->lastActivity();
          });
          const auto idle_s = std::chrono::duration<double>(SteadyClock::now() - (*idlest)->lastActivity()).count();
          spdlog::warn("status socket: full ({} clients); {} replaces {}, idle {:.1f} s", sessions.size(),
                       client.describe(), (*idlest)->client().describe(), idle_s);
          counters.evicted_connections.fetch_add(1, std::memory_order_relaxed);
          auto victim = *idlest;  // keeps it alive through its own removal
          victim->closeWith("evicted", "the server is full and an operator connected; reconnect later");
        } else {
          reject(std::move(socket), client);
          accept();
          return;
        }
      }
      counters.connections.fetch_add(1, std::memory_order_relaxed);
      auto session = std::make_shared<Session>(*this, std::move(socket), std::move(client));
      sessions.push_back(session);
      counters.clients.store(static_cast<int>(sessions.size()), std::memory_order_relaxed);
      session->start();
      accept();
    });
  }

  void reject(UnixSocket socket, const StatusClient& client) {
    counters.rejected_connections.fetch_add(1, std::memory_order_relaxed);
    const std::string reply =
        errorReply({"too_many_clients",
                    "the daemon serves at most " + std::to_string(config.max_clients) + " clients at once (" +
                        std::to_string(config.operator_slots) + " kept for operators); try again later",
                    {}}) +
        "\n";
    boost::system::error_code ignored;
    socket.non_blocking(true, ignored);
    socket.write_some(asio::buffer(reply), ignored);
    socket.close(ignored);
    // A flood must not flood the log: the first refusal at once, then a
    // count every few seconds (flushed by the sweep).
    ++rejected_unlogged;
    last_rejected = client.describe();
    logRejections(false);
  }

  void logRejections(bool from_sweep) {
    if (rejected_unlogged == 0) return;
    const auto now = SteadyClock::now();
    if (!from_sweep && now - last_rejection_log < std::chrono::seconds(5) && logged_any_rejection) return;
    if (from_sweep && now - last_rejection_log < std::chrono::seconds(5)) return;
    spdlog::warn("status socket: refused {} connection(s), the server being full ({} clients); the latest from {}",
                 rejected_unlogged, sessions.size(), last_rejected);
    rejected_unlogged = 0;
    last_rejection_log = now;
    logged_any_rejection = true;
  }

  /// Every quarter of the shorter timeout (at most a second): closes
  /// clients idle past idle_timeout_s and lines unfinished past
  /// partial_line_timeout_s.
  void sweep() {
    const auto idle_limit = millisecondsOf(config.idle_timeout_s);
    const auto partial_limit = millisecondsOf(config.partial_line_timeout_s);
    const auto period = std::clamp(std::min(idle_limit, partial_limit) / 4, std::chrono::milliseconds(50),
                                   std::chrono::milliseconds(1000));
    sweeper.expires_after(period);
    sweeper.async_wait([this](const boost::system::error_code& ec) {
      if (ec) return;
      const auto now = SteadyClock::now();
      std::vector<std::pair<std::shared_ptr<Session>, bool>> expired;  // bool: a partial line
      for (const auto& s : sessions) {
        const auto partial = s->partialLineSince();
        if (partial && now - *partial > millisecondsOf(config.partial_line_timeout_s)) {
          expired.emplace_back(s, true);
        } else if (now - s->lastActivity() > millisecondsOf(config.idle_timeout_s)) {
          expired.emplace_back(s, false);
        }
      }
      for (auto& [s, partial] : expired) {
        if (partial) {
          counters.timed_out_connections.fetch_add(1, std::memory_order_relaxed);
          spdlog::warn("status socket: {} sent part of a line and nothing more for {:.0f} s; disconnected",
                       s->client().describe(), config.partial_line_timeout_s);
          s->closeWith("partial_line_timeout", "a request line must be complete within " +
                                                   std::to_string(static_cast<int>(config.partial_line_timeout_s)) +
                                                   " s of its first byte");
        } else {
          counters.timed_out_connections.fetch_add(1, std::memory_order_relaxed);
          spdlog::info("status socket: {} idle for {:.0f} s; disconnected", s->client().describe(),
                       config.idle_timeout_s);
          s->closeWith("idle_timeout", "no request for " + std::to_string(static_cast<int>(config.idle_timeout_s)) +
                                           " s; reconnect to go on");
        }
      }
      logRejections(true);
      sweep();
    });
  }

  void forget(Session* s) {
    sessions.remove_if([s](const std::shared_ptr<Session>& p) { return p.get() == s; });
    counters.clients.store(static_cast<int>(sessions.size()), std::memory_order_relaxed);
  }

  StatusConfig config;
  StatusHandler handler;
  Counters& counters;
  asio::io_context io;
  asio::local::stream_protocol::acceptor acceptor;
  asio::steady_timer sweeper;
  std::list<std::shared_ptr<Session>> sessions;
  std::uint64_t connection_number{0};
  std::uint64_t rejected_unlogged{0};
  std::string last_rejected;
  SteadyClock::time_point last_rejection_log{};
  bool logged_any_rejection{false};
};

StatusServer::StatusServer(std::string path, std::unique_ptr<Impl> impl)
    : path_(std::move(path)), impl_(std::move(impl)) {}

StatusServer::~StatusServer() {
  stop();
}

Expected<std::unique_ptr<StatusServer>> StatusServer::create(const std::string& socket_path, const StatusConfig& config,
                                                             StatusHandler handler) {
  if (socket_path.size() >= sizeof(sockaddr_un{}.sun_path)) {
    return fail(Error::config("status socket path '" + socket_path + "' is longer than " +
                              std::to_string(sizeof(sockaddr_un{}.sun_path) - 1) + " bytes"));
  }
  struct stat st {};
  if (::lstat(socket_path.c_str(), &st) == 0) {
    if (!S_ISSOCK(st.st_mode)) {
      return fail(Error::unavailable("'" + socket_path + "' exists and is not a socket; not replacing it"));
    }
    if (someoneListens(socket_path)) {
      return fail(Error::unavailable("another daemon answers on '" + socket_path + "'"));
    }
    ::unlink(socket_path.c_str());  // stale, from a daemon that did not exit cleanly
  }
  auto server = std::unique_ptr<StatusServer>(new StatusServer(socket_path, nullptr));
  server->impl_ = std::make_unique<Impl>(config, std::move(handler), server->counters_);
  boost::system::error_code ec;
  auto& acceptor = server->impl_->acceptor;
  const asio::local::stream_protocol::endpoint endpoint(socket_path);
  acceptor.open(endpoint.protocol(), ec);
  if (!ec) acceptor.bind(endpoint, ec);
  if (ec) return fail(Error::io("cannot bind status socket '" + socket_path + "': " + ec.message()));
  if (::chmod(socket_path.c_str(), 0660) != 0) {
    return fail(Error::io("cannot set mode 0660 on '" + socket_path +
                          "': " + std::error_code(errno, std::generic_category()).message()));
  }
  acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return fail(Error::io("cannot listen on '" + socket_path + "': " + ec.message()));
  return server;
}

namespace {
constexpr int kStatusNice = 10;
}  // namespace

void StatusServer::start() {
  impl_->accept();
  impl_->sweep();
  thread_ = std::thread([this] {
    // Clients (however many, however greedy) come after fusion, the devices
    // and detection when the CPU is short.
    nameThisThread("usard-status");
    if (!lowerThisThreadsPriority(kStatusNice)) {
      spdlog::warn("status server: cannot lower the thread's priority: {}",
                   std::error_code(errno, std::generic_category()).message());
    }
    try {
      impl_->io.run();
    } catch (const std::exception& e) {
      spdlog::error("status server stopped: {}", e.what());
    }
  });
}

void StatusServer::stop() {
  if (!impl_) return;
  asio::post(impl_->io, [this] {
    boost::system::error_code ignored;
    impl_->acceptor.close(ignored);
    impl_->sweeper.cancel();
    for (auto& s : impl_->sessions) s->close();
  });
  if (thread_.joinable()) {
    // Give the loop a moment to run the close handlers, then stop it.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
    while (counters_.clients.load() > 0 && std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    impl_->io.stop();
    thread_.join();
  }
  impl_->sessions.clear();
  ::unlink(path_.c_str());
  impl_.reset();
}

}  // namespace usard::daemon
