#pragma once

// The Hokuyo laser as a hal::LaserScanner: a transport (serial or TCP), a
// ScipSession on it, and the scans published through the laser's HAL path
// with device time mapped to the daemon's clock.

#include <functional>
#include <memory>
#include <string>

#include "usard/drivers/hokuyo/scip_session.hpp"
#include "usard/drivers/transport.hpp"
#include "usard/hal/sensors.hpp"

namespace usard::drivers::hokuyo {

class HokuyoLaser final : public hal::LaserScanner {
 public:
  /// `backend` names it in messages ("hokuyo-serial", "hokuyo-tcp").
  HokuyoLaser(std::string backend, TransportFactory open_transport, ScipSessionOptions options, Publisher& publisher);

  std::string_view backendName() const noexcept override { return backend_; }
  Status open() override;
  hal::StepResult step(const std::stop_token& stop) noexcept override;
  void close() noexcept override;

  const ScipSession* session() const noexcept { return session_.get(); }

 private:
  void publishScan(const ScipScan& scan, const std::stop_token& stop) noexcept;
  void reportHealth() noexcept;

  std::string backend_;
  TransportFactory open_transport_;
  ScipSessionOptions options_;
  Publisher& publisher_;
  std::unique_ptr<ByteTransport> transport_;
  std::unique_ptr<ScipSession> session_;
  std::uint64_t warnings_seen_{0};
  std::uint64_t bad_scans_seen_{0};
  bool streaming_reported_{false};
};

}  // namespace usard::drivers::hokuyo
