// End-to-end latency of the daemon's path: an ADC block at the card's maximum
// rate (16 channels, 250 kS/s: 156 frames every 10 ms) through the processing
// path and the stream server to a TCP client's socket, a TENSOR line per frame.
// Reports p50/p99/max latency from the block's arrival to the client reading the
// block's last line, and p50/p99 of the part spent before Publish returns.
#include <arpa/inet.h>
#include <benchmark/benchmark.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include "daemon/stream_server.h"
#include "rig/lines.h"
#include "rig/processor.h"

namespace tensorcal {
namespace {

using Clock = std::chrono::steady_clock;

// A client of the server on loopback, once the server has accepted it.
int ConnectClient(const daemon::StreamServer& server) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(server.port()));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  while (server.clients() == 0) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  return fd;
}

// A block of 156 frames of 16 channels, as the card sends every 10 ms.
drivers::adc::AdcBlock BenchBlock() {
  drivers::adc::AdcBlock b;
  b.channels = 16;
  b.codes.resize(156 * 16);
  for (size_t i = 0; i < b.codes.size(); ++i)
    b.codes[i] = static_cast<uint16_t>(30000 + (i * 7919) % 5000);
  return b;
}

// The latencies' percentiles, and of them the daemon's own work: processing,
// formatting and queueing the block's lines for the client (the rest is the
// server thread's wake-up, the kernel's loopback and the reader's).
void Report(benchmark::State& state, std::vector<double>* lat_us,
            std::vector<double>* work_us, uint64_t dropped) {
  std::sort(lat_us->begin(), lat_us->end());
  state.counters["p50_us"] = (*lat_us)[lat_us->size() / 2];
  state.counters["p99_us"] = (*lat_us)[lat_us->size() * 99 / 100];
  state.counters["max_us"] = lat_us->back();
  std::sort(work_us->begin(), work_us->end());
  state.counters["work_p50_us"] = (*work_us)[work_us->size() / 2];
  state.counters["work_p99_us"] = (*work_us)[work_us->size() * 99 / 100];
  state.counters["lines_per_block"] = 156;
  state.counters["dropped"] = static_cast<double>(dropped);
}

void BM_BlockToClientLatency(benchmark::State& state) {
  rig::RigConfig rig;
  rig.rate_hz = 15625;
  rig::Processor proc(rig, 1);
  proc.SetCalibration(calib::Calibration(), "bench");  // uncalibrated: the identity
  daemon::StreamOptions so;
  so.listen = "127.0.0.1:0";
  so.client_queue = 4096;
  auto server = daemon::StreamServer::Start(so, nullptr);
  const int fd = ConnectClient(**server);
  std::atomic<int64_t> last_seen_ns{0};
  std::atomic<uint64_t> marks{0};
  std::atomic<bool> stop{false};
  std::thread reader([&] {  // the client: counts block-ending lines as they arrive
    char buf[1 << 16];
    while (!stop) {
      const ssize_t n = recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      for (ssize_t i = 0; i < n; ++i) {
        if (buf[i] == '!') {  // the block's last line carries a mark
          last_seen_ns = Clock::now().time_since_epoch().count();
          ++marks;
        }
      }
    }
  });
  drivers::adc::AdcBlock b = BenchBlock();
  std::vector<rig::TensorFrame> frames;
  frames.reserve(256);
  std::vector<double> lat_us, work_us;
  std::vector<std::string> lines;
  lines.reserve(256);
  const rig::CalibrationId mark = rig::CalibrationId::Of("!"),
                           plain = rig::CalibrationId::Of("bench");
  auto next = Clock::now();
  for (auto _ : state) {
    std::this_thread::sleep_until(next);  // blocks arrive every 10 ms, as from the card
    next += std::chrono::milliseconds(10);
    const auto t0 = Clock::now();
    b.at = drivers::Timestamp::Now();
    frames.clear();
    proc.Process(b, &frames);
    const uint64_t want = marks + 1;
    lines.clear();
    for (size_t k = 0; k < frames.size(); ++k) {
      frames[k].calibration = k + 1 == frames.size() ? mark : plain;
      lines.push_back(rig::TensorLine(frames[k], frames[0].mono_ns));
    }
    (*server)->Publish(lines);  // as the daemon does: a block's lines at once
    work_us.push_back(
        std::chrono::duration<double, std::micro>(Clock::now() - t0).count());
    while (marks < want) std::this_thread::sleep_for(std::chrono::microseconds(20));
    lat_us.push_back((last_seen_ns - t0.time_since_epoch().count()) / 1e3);
  }
  stop = true;
  shutdown(fd, SHUT_RDWR);
  reader.join();
  close(fd);
  Report(state, &lat_us, &work_us, (*server)->dropped());
}
BENCHMARK(BM_BlockToClientLatency)
    ->Iterations(500)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace tensorcal

BENCHMARK_MAIN();
