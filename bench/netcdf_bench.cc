// The NetCDF-CF survey output (docs/netcdf.md): `tensorcal replay` of a full-rate
// capture to NetCDF beside the NDJSON it wrote until now (the baseline) and the
// tensor CSV, in the same run; and the daemon's NetCDF sink at the card's
// maximum rate (15 625 frames/s), its thread's CPU and the whole process's.
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <thread>

#include "capture/capture.h"
#include "capture/replay.h"
#include "daemon/sinks/netcdf_sink.h"
#include "rig/lines.h"
#include "rig/netcdf_writer.h"
#include "rig/tensor_csv.h"

namespace tensorcal {
namespace {

namespace fs = std::filesystem;
constexpr int64_t kUtc0 = 1797120000LL * 1'000'000'000;

struct Dir {
  Dir() {
    char t[] = "/tmp/tensorcal-netcdf-bench-XXXXXX";
    path = mkdtemp(t);
  }
  ~Dir() { fs::remove_all(path); }
  fs::path path;
};

// 20 s of 16 channels at the card's full rate (2000 blocks of 156 frames) with
// varying codes, written by the real capture writer.
const std::string& Capture() {
  static const Dir dir;
  static const std::string path = [] {
    const std::string p = (dir.path / "full-rate.tcap").string();
    auto w = capture::CaptureWriter::Create(p, rig::RigConfig().ToJson());
    drivers::adc::AdcBlock b;
    b.channels = 16;
    b.codes.resize(156 * 16);
    for (int k = 0; k < 2000; ++k) {
      for (size_t i = 0; i < b.codes.size(); ++i)
        b.codes[i] =
            static_cast<uint16_t>(30000 + (i * 7 + static_cast<size_t>(k)) % 5000);
      b.first_frame = static_cast<uint64_t>(k) * 156;
      b.at.mono_ns = k * 10'000'000LL;
      b.at.utc_ns = kUtc0 + b.at.mono_ns;
      (*w)->Add(capture::AdcRecord(b));
    }
    if (!(*w)->Flush()) std::abort();
    return p;
  }();
  return path;
}

capture::ReplayOptions Options() {
  capture::ReplayOptions o;
  o.calibration = calib::Calibration();
  o.calibration_id = "2026-12-13T00:00:00Z";
  return o;
}

// The baseline: every record as an NDJSON line into one string, as the CLI does.
void BM_ReplayToNdjson(benchmark::State& state) {
  const std::string& cap = Capture();
  uint64_t tensors = 0;
  for (auto _ : state) {
    std::string out;
    auto sum = capture::Replay(cap, Options(), [&](const std::string& l) {
      out += l;
      out += '\n';
    });
    tensors += sum->tensors;
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(tensors));
}
BENCHMARK(BM_ReplayToNdjson)->Unit(benchmark::kMillisecond)->MinTime(2);

void BM_ReplayToCsv(benchmark::State& state) {
  const std::string& cap = Capture();
  uint64_t tensors = 0;
  for (auto _ : state) {
    std::string out = rig::TensorCsvHeader();
    auto sum = capture::Replay(
        cap, Options(), [](const std::string&) {},
        [&](std::span<const rig::TensorFrame> fs) {
          for (const rig::TensorFrame& f : fs) rig::AppendTensorCsvRow(f, &out);
        });
    tensors += sum->tensors;
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(tensors));
}
BENCHMARK(BM_ReplayToCsv)->Unit(benchmark::kMillisecond)->MinTime(2);

// Replay into a NetCDF file in /tmp, closed (all written) in each iteration.
void BM_ReplayToNetcdf(benchmark::State& state) {
  const Dir dir;
  const std::string& cap = Capture();
  uint64_t tensors = 0, bytes = 0;
  for (auto _ : state) {
    rig::NetcdfOptions no;
    no.calibration_id = "2026-12-13T00:00:00Z";
    auto w = rig::NetcdfWriter::Create((dir.path / "out.nc").string(), no);
    auto sum = capture::Replay(
        cap, Options(), [](const std::string&) {},
        [&](std::span<const rig::TensorFrame> fs) {
          if (!(*w)->Append(fs)) std::abort();
        });
    if (!(*w)->Close()) std::abort();
    tensors += sum->tensors;
    bytes += fs::file_size(dir.path / "out.nc");
  }
  state.SetItemsProcessed(static_cast<int64_t>(tensors));
  state.counters["file_bytes_per_frame"] =
      static_cast<double>(bytes) / static_cast<double>(tensors);
}
BENCHMARK(BM_ReplayToNetcdf)->Unit(benchmark::kMillisecond)->MinTime(2);

double CpuSeconds(int who) {
  rusage u{};
  getrusage(who, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

// 15 625 TENSOR frames a second (the card's maximum, no averaging) in blocks
// every 10 ms for 10 s, through the sink (arg 1) or to no output (arg 0, the
// baseline: making the frames and lines). cpu_pct: the whole process;
// sink_thread_pct: the sink's own thread.
void BM_NetcdfSinkCpu(benchmark::State& state) {
  Dir dir;
  daemon::NetcdfSinkOptions o;
  o.enabled = true;
  o.dir = (dir.path / "survey").string();
  std::unique_ptr<daemon::NetcdfSink> sink;
  if (state.range(0)) sink = std::move(*daemon::NetcdfSink::Start(o));
  std::vector<rig::TensorFrame> frames(156);
  std::vector<daemon::Line> lines(156);
  const rig::CalibrationId id = rig::CalibrationId::Of("2026-12-13T00:00:00Z");
  for (auto _ : state) {
    const double cpu0 = CpuSeconds(RUSAGE_SELF);
    const double sink0 = sink ? sink->ThreadCpuSeconds() : 0;
    const auto t0 = std::chrono::steady_clock::now();
    uint64_t seq = 0;
    for (int block = 0; block < 1000; ++block) {
      for (size_t k = 0; k < frames.size(); ++k, ++seq) {
        rig::TensorFrame& f = frames[k];
        f.seq = seq;
        f.utc_ns = kUtc0 + static_cast<int64_t>(seq) * 64'000;
        f.tensor.tmi = 48000 + 1e-3 * static_cast<double>(seq % 1000);
        f.calibration = id;
        lines[k] = {daemon::LineClass::kTensor, f.utc_ns, "{}", &f};
      }
      if (sink) sink->Publish(lines);
      std::this_thread::sleep_until(t0 + std::chrono::milliseconds(10 * (block + 1)));
    }
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    state.counters["cpu_pct"] = 100 * (CpuSeconds(RUSAGE_SELF) - cpu0) / wall;
    if (sink)
      state.counters["sink_thread_pct"] = 100 * (sink->ThreadCpuSeconds() - sink0) / wall;
  }
  if (sink) {
    state.counters["dropped"] = static_cast<double>(sink->Health().dropped);
    sink.reset();  // flushes and closes
  }
}
BENCHMARK(BM_NetcdfSinkCpu)->Arg(0)->Arg(1)->Iterations(1)->UseRealTime();

}  // namespace
}  // namespace tensorcal

BENCHMARK_MAIN();
