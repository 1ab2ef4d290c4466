// The status protocol against the real server in a running usard: bad
// input of every kind gets an error reply and disturbs nobody.

#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <thread>
#include <vector>

#include "daemon_process.hpp"

namespace usard::testing {
namespace {

using namespace std::chrono_literals;

/// A raw client connection, to send exactly the bytes a test wants.
class RawClient {
 public:
  explicit RawClient(const std::string& path) {
    fd_ = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, path.c_str(), sizeof(addr.sun_path) - 1);
    connected_ = ::connect(fd_, reinterpret_cast<sockaddr*>(&addr), sizeof addr) == 0;
  }
  ~RawClient() { ::close(fd_); }
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;

  bool connected() const { return connected_; }
  bool send(const std::string& bytes) const {
    std::size_t sent = 0;
    while (sent < bytes.size()) {
      const ssize_t n = ::send(fd_, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) return false;
      sent += static_cast<std::size_t>(n);
    }
    return true;
  }
  /// Writes without ever blocking for `duration`, as fast as the peer takes
  /// the bytes; returns how many it took.
  std::size_t flood(const std::string& line, std::chrono::milliseconds duration) const {
    ::fcntl(fd_, F_SETFL, ::fcntl(fd_, F_GETFL) | O_NONBLOCK);
    std::size_t total = 0;
    const auto end = std::chrono::steady_clock::now() + duration;
    while (std::chrono::steady_clock::now() < end) {
      const ssize_t n = ::send(fd_, line.data(), line.size(), MSG_NOSIGNAL);
      if (n > 0) {
        total += static_cast<std::size_t>(n);
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
    }
    return total;
  }
  /// Reads one reply line.
  std::optional<nlohmann::json> readReply(std::chrono::milliseconds timeout = 5s) {
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    while (buffer_.find('\n') == std::string::npos) {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
      if (left.count() <= 0) return std::nullopt;
      pollfd p{fd_, POLLIN, 0};
      if (::poll(&p, 1, static_cast<int>(left.count())) <= 0) return std::nullopt;
      char buf[8192];
      const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
      if (n <= 0) return std::nullopt;
      buffer_.append(buf, static_cast<std::size_t>(n));
    }
    const auto nl = buffer_.find('\n');
    auto doc = nlohmann::json::parse(buffer_.substr(0, nl), nullptr, false);
    buffer_.erase(0, nl + 1);
    if (doc.is_discarded()) return std::nullopt;
    return doc;
  }

 private:
  int fd_{-1};
  bool connected_{false};
  std::string buffer_;
};

class StatusSocket : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    daemon_ = new DaemonProcess(DaemonProcess::Options::withArgs({"--duration", "0"}));
    ASSERT_TRUE(daemon_->waitForSocket(10s)) << daemon_->stderrText();
  }
  static void TearDownTestSuite() {
    daemon_->sendSignal(SIGTERM);
    EXPECT_EQ(daemon_->waitExit(5s), 0);
    delete daemon_;
    daemon_ = nullptr;
  }
  void TearDown() override { ASSERT_TRUE(daemon_->running()) << "the daemon must survive every test"; }

  static nlohmann::json status() {
    auto r = daemon_->request({{"cmd", "status"}});
    EXPECT_TRUE(r.has_value());
    return r ? (*r)["result"] : nlohmann::json::object();
  }

  static DaemonProcess* daemon_;
};

DaemonProcess* StatusSocket::daemon_ = nullptr;

TEST_F(StatusSocket, MalformedJsonGetsAnErrorAndTheConnectionLivesOn) {
  RawClient c(daemon_->socketPath());
  ASSERT_TRUE(c.connected());
  ASSERT_TRUE(c.send("{not json\n{\"cmd\":\"pose\",\"id\":3}\n"));
  auto bad = c.readReply();
  ASSERT_TRUE(bad);
  EXPECT_EQ((*bad)["ok"], false);
  EXPECT_EQ((*bad)["error"]["code"], "bad_json");
  auto good = c.readReply();
  ASSERT_TRUE(good);
  EXPECT_EQ((*good)["ok"], true);
  EXPECT_EQ((*good)["id"], 3);
  EXPECT_TRUE((*good)["result"].contains("x_m"));
}

TEST_F(StatusSocket, OversizedLineIsRefusedAndTheNextLineIsServed) {
  RawClient c(daemon_->socketPath());
  ASSERT_TRUE(c.send(std::string(100'000, 'x') + "\n{\"cmd\":\"status\"}\n"));
  auto bad = c.readReply();
  ASSERT_TRUE(bad);
  EXPECT_EQ((*bad)["error"]["code"], "line_too_long");
  auto good = c.readReply();
  ASSERT_TRUE(good);
  EXPECT_EQ((*good)["ok"], true);
  EXPECT_FALSE(c.readReply(300ms)) << "one error per oversized line, not one per chunk";
}

TEST_F(StatusSocket, UnknownCommandIsAClearError) {
  auto r = daemon_->request({{"cmd", "map"}, {"id", "x"}});
  ASSERT_TRUE(r);
  EXPECT_EQ((*r)["ok"], false);
  EXPECT_EQ((*r)["id"], "x");
  EXPECT_EQ((*r)["error"]["code"], "unknown_command");
  EXPECT_NE((*r)["error"]["message"].get<std::string>().find("status"), std::string::npos)
      << "the error lists the commands that exist";
}

TEST_F(StatusSocket, BinaryGarbageAndEmptyLines) {
  RawClient c(daemon_->socketPath());
  std::string garbage;
  for (int i = 0; i < 256; ++i) garbage.push_back(static_cast<char>(i == 10 ? 0 : i));
  ASSERT_TRUE(c.send(garbage + "\n\n{\"cmd\":\"victims\"}\n"));
  EXPECT_EQ((*c.readReply())["ok"], false);
  EXPECT_EQ((*c.readReply())["error"]["code"], "bad_request");
  auto v = c.readReply();
  ASSERT_TRUE(v);
  EXPECT_TRUE((*v)["result"]["victims"].is_array());
}

// (Who is turned away when all 64 are taken, and how an operator still gets
// in: MissionSafety.SixtyFourIdleClientsDoNotLockTheOperatorOut.)
TEST_F(StatusSocket, SixtyFourClientsAtOnceAreAllServed) {
  std::vector<std::unique_ptr<RawClient>> clients;
  for (int i = 0; i < 64; ++i) {
    clients.push_back(std::make_unique<RawClient>(daemon_->socketPath()));
    ASSERT_TRUE(clients.back()->connected());
  }
  std::this_thread::sleep_for(200ms);  // let the server accept them all

  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int i = 0; i < 64; ++i) {
    threads.emplace_back([&, i] {
      RawClient& c = *clients[static_cast<std::size_t>(i)];
      for (int k = 0; k < 5; ++k) {
        if (!c.send("{\"cmd\":\"status\",\"id\":" + std::to_string(i) + "}\n")) return;
        auto r = c.readReply();
        if (r && (*r)["ok"] == true && (*r)["id"] == i) ++ok;
      }
    });
  }
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok.load(), 64 * 5);
}

TEST_F(StatusSocket, AClientThatNeverReadsDoesNotSlowTheDaemon) {
  // A status reply's size, to know how many requests fill the 1 MiB the
  // server queues per client.
  const std::size_t reply_bytes = status().dump().size();
  RawClient greedy(daemon_->socketPath());
  ASSERT_TRUE(greedy.connected());
  // Ask for far more replies than any buffer holds, and read none of them.
  const std::string request = std::string(200, ' ') + "{\"cmd\":\"status\"}\n";
  // A sanitized server answers a few times slower: flood it for longer.
  const std::size_t sent = greedy.flood(request, kSanitizedBuild ? 5000ms : 1500ms);
  // More requests than the server answers before it stops reading: their
  // replies exceed the 1 MiB it queues per client.
  EXPECT_GT(sent, (std::size_t{1} << 20) / reply_bytes * request.size()) << "replies of " << reply_bytes << " bytes";
  const auto before = status();
  std::this_thread::sleep_for(3s);
  const auto after = status();
  EXPECT_GT(after["fusion"]["loop_iterations"].get<std::uint64_t>(),
            before["fusion"]["loop_iterations"].get<std::uint64_t>());
  for (const char* name : {"laser", "visual_camera", "thermal_camera", "imu", "wheel_encoders"}) {
    const auto& d = after["devices"][name];
    const double configured = d["configured_rate_hz"].get<double>();
    EXPECT_GT(d["rate_hz"].get<double>(), 0.0) << name;
    if (!kRealTimeCapable) continue;  // see kRealTimeCapable
    EXPECT_NEAR(d["rate_hz"].get<double>(), configured, 0.1 * configured) << name;
    // None lost while the greedy client sits on its unread replies. (While
    // it floods, this test's own process takes a core of the two.)
    EXPECT_EQ(d["overflows"], before["devices"][name]["overflows"]) << name;
  }
  // Other clients are still served promptly.
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(daemon_->request({{"cmd", "pose"}}).has_value());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
}

}  // namespace
}  // namespace usard::testing
