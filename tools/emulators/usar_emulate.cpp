// usar-emulate: serves an emulated device in real time, to rehearse a bench
// configuration without the hardware.
//   usar-emulate hokuyo --tcp [PORT] | --pty LINK  [--model utm30lx|ust10lx|urg04lx] [--drift-ppm X]
//   usar-emulate xsens --pty LINK [--ned] [--burst-ms N]
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <thread>

#include "usard/emulators/emulator_host.hpp"
#include "usard/emulators/scip_device.hpp"
#include "usard/emulators/xsens_device.hpp"

namespace {

volatile std::sig_atomic_t g_stop = 0;

int usage() {
  std::fprintf(stderr,
               "usage: usar-emulate hokuyo (--tcp [PORT] | --pty LINK) [--model utm30lx|ust10lx|urg04lx] "
               "[--drift-ppm X]\n"
               "       usar-emulate xsens --pty LINK [--ned] [--burst-ms N]\n");
  return 64;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace usard::emulators;
  if (argc < 2) return usage();
  const std::string kind = argv[1];
  EmulatorHost::Link link = EmulatorHost::Link::kPty;
  std::string where;
  ScipDeviceOptions scip;
  XsensDeviceOptions xsens;
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc && argv[i + 1][0] != '-';
    if (arg == "--tcp") {
      link = EmulatorHost::Link::kTcp;
      if (has_value) where = argv[++i];
    } else if (arg == "--pty" && has_value) {
      link = EmulatorHost::Link::kPty;
      where = argv[++i];
    } else if (arg == "--model" && has_value) {
      const std::string model = argv[++i];
      if (model == "utm30lx") {
        scip.model = utm30lx();
      } else if (model == "ust10lx") {
        scip.model = ust10lx();
      } else if (model == "urg04lx") {
        scip.model = urg04lx();
      } else {
        return usage();
      }
    } else if (arg == "--drift-ppm" && has_value) {
      scip.clock_drift_ppm = std::atof(argv[++i]);
      xsens.clock_drift_ppm = scip.clock_drift_ppm;
    } else if (arg == "--ned") {
      xsens.frame_bits = 0x4;
    } else if (arg == "--burst-ms" && has_value) {
      xsens.burst_period = std::chrono::milliseconds(std::atoi(argv[++i]));
    } else {
      return usage();
    }
  }
  std::unique_ptr<ByteDevice> device;
  if (kind == "hokuyo") {
    device = std::make_unique<ScipDevice>(scip);
  } else if (kind == "xsens") {
    if (link != EmulatorHost::Link::kPty) return usage();
    device = std::make_unique<XsensDevice>(xsens);
  } else {
    return usage();
  }
  if (link == EmulatorHost::Link::kPty && where.empty()) return usage();
  auto host = EmulatorHost::start(link, std::move(device), where);
  if (!host) {
    std::fprintf(stderr, "usar-emulate: %s\n", host.error().message.c_str());
    return 71;
  }
  (*host)->withDevice([](ByteDevice& d, usard::TimePoint now) { d.powerCycle(now); });
  std::signal(SIGINT, [](int) { g_stop = 1; });
  std::signal(SIGTERM, [](int) { g_stop = 1; });
  std::printf("usar-emulate: %s on %s (Ctrl-C stops)\n", kind.c_str(), (*host)->endpoint().c_str());
  std::fflush(stdout);
  while (g_stop == 0) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  return 0;
}
