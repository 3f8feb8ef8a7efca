// The MQTT sink's cost against a real mosquitto on loopback: CPU (% of one core,
// the whole process) publishing at 100 lines/s and at the card's maximum tensor
// rate (15 625 frames/s) decimated to 1 kHz, beside the TCP stream server at the
// same rates (the baseline); and how fast a 100 MB backlog drains on reconnect.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <cstdlib>
#include <filesystem>

#include "daemon/sinks/mqtt_sink.h"
#include "daemon/stream_server.h"
#include "rig/lines.h"
#include "tests/mosquitto_broker.h"

namespace tensorcal {
namespace {

using Clock = std::chrono::steady_clock;
constexpr int64_t kUtc0 = 1797120000LL * 1'000'000'000;

struct Dir {
  Dir() {
    char t[] = "/tmp/tensorcal-mqtt-bench-XXXXXX";
    path = mkdtemp(t);
  }
  ~Dir() { std::filesystem::remove_all(path); }
  std::filesystem::path path;
};

double CpuSeconds(int who = RUSAGE_SELF) {
  rusage u{};
  getrusage(who, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// CPU time over wall time, in % of one core: the whole process, and its threads
// other than the bench's own (the sink's or the server's threads: what the
// output costs beyond formatting the lines and calling Publish()).
struct Share {
  double process = 0, others = 0;
};

// `rate` tensor lines a second, in blocks every 10 ms, for `seconds`, through
// `publish`.
template <typename F>
Share CpuShare(double rate, double seconds, F publish) {
  std::vector<std::string> json;
  std::vector<daemon::Line> lines;
  const double cpu0 = CpuSeconds(), own0 = CpuSeconds(RUSAGE_THREAD);
  const auto t0 = Clock::now();
  uint64_t seq = 0;
  for (int block = 0; block < seconds * 100; ++block) {
    json.clear();
    lines.clear();
    for (; static_cast<double>(seq) < rate * (block + 1) / 100; ++seq) {
      rig::TensorFrame f;
      f.seq = seq;
      f.utc_ns = kUtc0 + static_cast<int64_t>(static_cast<double>(seq) * 1e9 / rate);
      f.mono_ns = f.utc_ns - kUtc0;
      json.push_back(rig::TensorLine(f, 0));
    }
    for (size_t k = 0; k < json.size(); ++k) {
      lines.push_back(
          {daemon::LineClass::kTensor,
           kUtc0 + static_cast<int64_t>(static_cast<double>(seq - json.size() + k) * 1e9 /
                                        rate),
           json[k]});
    }
    publish(lines, json);
    std::this_thread::sleep_until(t0 + std::chrono::milliseconds(10 * (block + 1)));
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  const double cpu = CpuSeconds() - cpu0, own = CpuSeconds(RUSAGE_THREAD) - own0;
  return {100 * cpu / wall, 100 * (cpu - own) / wall};
}

void Report(benchmark::State& state, Share s) {
  state.counters["cpu_pct"] = s.process;
  state.counters["threads_pct"] = s.others;
}

daemon::MqttOptions Options(const testing::Broker& b, const Dir& d) {
  daemon::MqttOptions o;
  o.enabled = true;
  o.broker = "mqtt://127.0.0.1:" + std::to_string(b.port());
  o.state_dir = d.path.string();
  o.tensor_rate_hz = 0;
  o.reconnect_min_s = 0.1;
  o.reconnect_max_s = 0.5;
  return o;
}

// args: lines per second offered, tensor_rate_hz (0: all)
void BM_MqttSinkCpu(benchmark::State& state) {
  Dir dir;
  testing::Broker broker(dir.path);
  if (!broker.Start()) return state.SkipWithError("mosquitto did not start");
  daemon::MqttOptions o = Options(broker, dir);
  o.tensor_rate_hz = static_cast<double>(state.range(1));
  auto sink = daemon::MqttSink::Start(o);
  if (!sink || !testing::WaitFor([&] { return (*sink)->connected(); }, 10)) {
    return state.SkipWithError("the sink did not connect");
  }
  for (auto _ : state) {
    Report(state, CpuShare(static_cast<double>(state.range(0)), 5,
                           [&](auto& lines, auto&) { (*sink)->Publish(lines); }));
  }
  state.counters["sent"] = static_cast<double>((*sink)->sent());
  state.counters["dropped"] = static_cast<double>((*sink)->Health().dropped);
}
BENCHMARK(BM_MqttSinkCpu)
    ->Args({100, 0})
    ->Args({15625, 1000})
    ->Iterations(1)
    ->UseRealTime();

// The baseline: the TCP stream server (no client connected) offered the same
// lines, its cost per published line.
void BM_StreamServerCpu(benchmark::State& state) {
  daemon::StreamOptions so;
  so.listen = "127.0.0.1:0";
  auto server = daemon::StreamServer::Start(so, nullptr);
  if (!server) return state.SkipWithError(server.error().c_str());
  for (auto _ : state) {
    Report(state, CpuShare(static_cast<double>(state.range(0)), 5,
                           [&](auto&, auto& json) { (*server)->Publish(json); }));
  }
}
BENCHMARK(BM_StreamServerCpu)->Arg(100)->Arg(15625)->Iterations(1)->UseRealTime();

// A backlog of `range(0)` MB queued while the broker is away, drained after it
// comes back: messages per second from the broker's start to the last PUBACK.
void BM_MqttDrain(benchmark::State& state) {
  Dir dir;
  testing::Broker broker(dir.path);
  daemon::MqttOptions o = Options(broker, dir);
  o.queue_mb = static_cast<double>(state.range(0)) * 1.25;
  auto sink = daemon::MqttSink::Start(o);
  if (!sink) return state.SkipWithError(sink.error().c_str());
  const uint64_t target = static_cast<uint64_t>(state.range(0)) << 20;
  uint64_t lines = 0, bytes = 0;
  std::vector<std::string> json;
  std::vector<daemon::Line> block;
  while (bytes < target) {
    json.clear();
    block.clear();
    for (int k = 0; k < 1000; ++k, ++lines) {
      rig::TensorFrame f;
      f.seq = lines;
      f.utc_ns = kUtc0 + static_cast<int64_t>(lines) * 1'000'000;
      f.mono_ns = f.utc_ns - kUtc0;
      json.push_back(rig::TensorLine(f, 0));
      bytes += json.back().size() + 9;
    }
    for (const std::string& j : json) block.push_back({daemon::LineClass::kTensor, 0, j});
    (*sink)->Publish(block);
    testing::WaitFor([&] { return (*sink)->queued() + 20000 > lines; }, 60);
  }
  testing::WaitFor([&] { return (*sink)->queued() == lines; }, 60);
  for (auto _ : state) {
    const auto t0 = Clock::now();
    const double cpu0 = CpuSeconds(), broker0 = CpuSeconds(RUSAGE_CHILDREN);
    if (!broker.Start()) return state.SkipWithError("mosquitto did not start");
    testing::WaitFor([&] { return (*sink)->sent() >= lines; }, 300);
    const double s = std::chrono::duration<double>(Clock::now() - t0).count();
    const double sink_cpu = CpuSeconds() - cpu0;
    broker.Stop();  // its CPU time is known once it is reaped
    const double broker_cpu = CpuSeconds(RUSAGE_CHILDREN) - broker0;
    state.SetIterationTime(s);
    state.counters["lines"] = static_cast<double>(lines);
    state.counters["msgs_per_s"] = static_cast<double>((*sink)->sent()) / s;
    // What the CPU allows when the sink and the broker each have a core: on a
    // loaded machine the wall-clock rate mostly measures the other load.
    state.counters["sink_cpu_s"] = sink_cpu;
    state.counters["broker_cpu_s"] = broker_cpu;
    state.counters["msgs_per_cpu_s"] =
        static_cast<double>(lines) / std::max(sink_cpu, broker_cpu);
  }
  state.counters["dropped"] = static_cast<double>((*sink)->Health().dropped);
}
BENCHMARK(BM_MqttDrain)
    ->Arg(100)
    ->Iterations(1)
    ->UseManualTime()
    ->Unit(benchmark::kSecond);

}  // namespace
}  // namespace tensorcal

BENCHMARK_MAIN();
