#include "usard/drivers/driver_backends.hpp"

namespace usard::drivers {

void registerDriverBackends(hal::BackendRegistry& /*registry*/) {
  // No real-device driver is compiled in yet: configs that name one load and
  // validate, and the daemon refuses to start them with a message naming the
  // missing backend (BackendRegistry::create).
}

const KnownBackendNames& knownBackendNames() {
  static const KnownBackendNames names{
      {"sim", "replay", "hokuyo-serial", "hokuyo-tcp"},
      {"sim", "replay", "v4l2"},
      {"sim", "replay", "lepton-uvc", "lepton-v4l2"},
      {"sim", "replay", "xsens-mti"},
      {"sim", "replay", "canopen"},
  };
  return names;
}

bool isHardwareBackend(std::string_view backend) {
  return backend != "sim" && backend != "replay";
}

}  // namespace usard::drivers
