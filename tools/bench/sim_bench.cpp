// Simulator cost per stream, on the office-loop scenario, through the real
// sim backends (the same code the daemon runs). Each benchmark reports
// `realtime_x`: simulated seconds produced per wall-clock second on one
// core. BM_AllStreams steps all five devices at their default rates, in
// time order, so its factor is what a whole simulated run costs.

#include <benchmark/benchmark.h>

#include <cstdio>
#include <memory>
#include <stop_token>
#include <string>

#include "usard/hal/clock.hpp"
#include "usard/hal/frame_exchange.hpp"
#include "usard/hal/sensor_stream.hpp"
#include "usard/hal/sim/scenario.hpp"
#include "usard/hal/sim/sim_backends.hpp"

namespace usard::hal::sim {
namespace {

std::shared_ptr<const SimWorld> officeLoop() {
  static const std::shared_ptr<const SimWorld> world = [] {
    auto sc = loadScenarioFile(std::string(USARD_SOURCE_DIR) + "/config/scenarios/office-loop.yaml");
    if (!sc) {
      std::fprintf(stderr, "cannot load office-loop\n");
      std::abort();
    }
    return std::make_shared<const SimWorld>(std::move(*SimWorld::fromScenario(*sc, std::chrono::seconds(600))));
  }();
  return world;
}

SimContext context() {
  SimContext ctx;
  ctx.world = officeLoop();
  ctx.seed = 42;
  return ctx;
}

template <typename Options>
Options options(const char* id, double rate) {
  Options o;
  o.backend = "sim";
  o.id = id;
  o.rate_hz = rate;
  return o;
}

/// A sampled device with a consumer that drains it after every step.
template <typename Iface, typename Msg>
class SampledDevice {
 public:
  SampledDevice(const typename Iface::Options& o, BackendRegistry& registry)
      : stream_(8, bell_), publisher_(DeviceId::fromString(o.id), stream_, health_, clock_, o.rate_hz) {
    device_ = std::move(*registry.create<Iface>(o, publisher_));
    (void)device_->open();
  }
  void step(const std::stop_token& stop) {
    (void)device_->step(stop);
    Msg m;
    while (stream_.ring.tryPop(m)) benchmark::DoNotOptimize(m);
  }

 private:
  SimClock clock_{0.0};
  Doorbell bell_;
  SensorStream<Msg> stream_;
  DeviceHealth health_;
  SensorPublisher<Msg> publisher_;
  std::unique_ptr<Iface> device_;
};

template <typename Iface>
class CameraDevice {
 public:
  CameraDevice(const typename Iface::Options& o, BackendRegistry& registry, PixelFormat format)
      : exchange_(2, static_cast<std::size_t>(o.width * o.height * bytesPerPixel(format)), bell_),
        publisher_(DeviceId::fromString(o.id), exchange_, health_, clock_, o.rate_hz, format, o.width, o.height) {
    device_ = std::move(*registry.create<Iface>(o, publisher_));
    (void)device_->open();
  }
  void step(const std::stop_token& stop) {
    (void)device_->step(stop);
    FrameRef f;
    while (exchange_.tryPop(f)) {
      benchmark::DoNotOptimize(exchange_.pixels(f.buffer));
      exchange_.release(f.buffer);
    }
  }

 private:
  SimClock clock_{0.0};
  Doorbell bell_;
  FrameExchange exchange_;
  DeviceHealth health_;
  FramePublisher publisher_;
  std::unique_ptr<Iface> device_;
};

struct AllDevices {
  BackendRegistry registry;
  std::unique_ptr<SampledDevice<LaserScanner, LaserScan>> laser;
  std::unique_ptr<SampledDevice<Imu, ImuSample>> imu;
  std::unique_ptr<SampledDevice<WheelEncoders, WheelEncoderSample>> wheels;
  std::unique_ptr<CameraDevice<VisualCamera>> visual;
  std::unique_ptr<CameraDevice<ThermalCamera>> thermal;

  AllDevices() {
    registerSimBackends(registry, context());
    auto lo = options<LaserOptions>("laser0", 40);
    laser = std::make_unique<SampledDevice<LaserScanner, LaserScan>>(lo, registry);
    imu = std::make_unique<SampledDevice<Imu, ImuSample>>(options<ImuOptions>("imu0", 100), registry);
    wheels = std::make_unique<SampledDevice<WheelEncoders, WheelEncoderSample>>(
        options<WheelEncoderOptions>("wheels0", 50), registry);
    visual = std::make_unique<CameraDevice<VisualCamera>>(options<VisualCameraOptions>("camera0", 15), registry,
                                                          PixelFormat::kRgb8);
    thermal = std::make_unique<CameraDevice<ThermalCamera>>(options<ThermalCameraOptions>("thermal0", 8.7), registry,
                                                            PixelFormat::kY16);
  }
};

/// One step is one sample; realtime_x = (1 / rate) simulated seconds per step over the wall time.
template <typename Step>
void runStream(benchmark::State& state, double rate_hz, Step&& step) {
  std::stop_source stop;
  for (auto _ : state) step(stop.get_token());
  state.counters["realtime_x"] = benchmark::Counter(1.0 / rate_hz, benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Laser(benchmark::State& state) {
  AllDevices d;
  runStream(state, 40, [&](const std::stop_token& s) { d.laser->step(s); });
}
void BM_Imu(benchmark::State& state) {
  AllDevices d;
  runStream(state, 100, [&](const std::stop_token& s) { d.imu->step(s); });
}
void BM_WheelEncoders(benchmark::State& state) {
  AllDevices d;
  runStream(state, 50, [&](const std::stop_token& s) { d.wheels->step(s); });
}
void BM_VisualCamera(benchmark::State& state) {
  AllDevices d;
  runStream(state, 15, [&](const std::stop_token& s) { d.visual->step(s); });
}
void BM_ThermalCamera(benchmark::State& state) {
  AllDevices d;
  runStream(state, 8.7, [&](const std::stop_token& s) { d.thermal->step(s); });
}

/// One iteration is one simulated second of all five streams at their default rates.
void BM_AllStreams(benchmark::State& state) {
  AllDevices d;
  std::stop_source stop;
  const auto token = stop.get_token();
  double thermal_due = 0;
  for (auto _ : state) {
    for (int k = 0; k < 40; ++k) d.laser->step(token);
    for (int k = 0; k < 100; ++k) d.imu->step(token);
    for (int k = 0; k < 50; ++k) d.wheels->step(token);
    for (int k = 0; k < 15; ++k) d.visual->step(token);
    for (thermal_due += 8.7; thermal_due >= 1.0; thermal_due -= 1.0) d.thermal->step(token);
  }
  state.counters["realtime_x"] = benchmark::Counter(1.0, benchmark::Counter::kIsIterationInvariantRate);
}

BENCHMARK(BM_Laser)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_Imu)->Unit(benchmark::kMicrosecond)->MinTime(1.0);
BENCHMARK(BM_WheelEncoders)->Unit(benchmark::kMicrosecond)->MinTime(1.0);
BENCHMARK(BM_VisualCamera)->Unit(benchmark::kMillisecond)->MinTime(3.0);
BENCHMARK(BM_ThermalCamera)->Unit(benchmark::kMillisecond)->MinTime(2.0);
BENCHMARK(BM_AllStreams)->Unit(benchmark::kMillisecond)->MinTime(5.0);

}  // namespace
}  // namespace usard::hal::sim

BENCHMARK_MAIN();
