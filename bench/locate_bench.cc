// Google Benchmark of locate/ on one core: stages 1–2 (background and detection)
// per input frame of a 1 kHz, 2 m/s lawnmower survey (counter frames_per_s), and
// one dipole fit over every pass within its window.
#include <benchmark/benchmark.h>

#include "locate/locate.h"
#include "locate/synthetic.h"

namespace tensorcal::locate {
namespace {

synthetic::Plan BenchPlan() {
  synthetic::Plan p;
  p.lines = 6;
  p.length_m = 100;
  p.spacing_m = 2;
  p.noise_nT = {1, 1.2, 0.8, 1};
  p.offset_p = {Vec3(2, -1, 0.5), Vec3(-1, 1, 2), Vec3(0.5, 0.5, -2), Vec3(-2, 1, 1)};
  p.sources = {{Vec3(3, 30, -0.8), Vec3(0.3, 1, -1)},
               {Vec3(7, 70, -1.5), Vec3(2, 0, -3)}};
  return p;
}

Options BenchOptions(const synthetic::Plan& p) {
  Options o;
  o.noise_nT = p.noise_nT;
  return o;
}

void BM_BackgroundAndDetect(benchmark::State& state) {
  const synthetic::Plan p = BenchPlan();
  const std::vector<Frame> frames = synthetic::Simulate(p, 1);
  const Options o = BenchOptions(p);
  size_t candidates = 0;
  for (auto _ : state) {
    const Background bg = RemoveBackground(frames, o);
    const Detection d = Detect(bg, o);
    candidates = d.candidates.size();
    benchmark::DoNotOptimize(candidates);
  }
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations() * frames.size()));
  state.counters["frames_per_s"] = benchmark::Counter(
      static_cast<double>(frames.size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["candidates"] = static_cast<double>(candidates);
}
BENCHMARK(BM_BackgroundAndDetect)->Unit(benchmark::kMillisecond);

void BM_FitDipole(benchmark::State& state) {
  const synthetic::Plan p = BenchPlan();
  const Options o = BenchOptions(p);
  const Background bg = RemoveBackground(synthetic::Simulate(p, 2), o);
  const Detection d = Detect(bg, o);
  if (d.candidates.empty()) {
    state.SkipWithError("no candidate");
    return;
  }
  const Candidate& c = d.candidates.front();
  const FirstGuess g = FirstEstimate(bg, c, o);
  size_t used = 0;
  for (auto _ : state) {
    const FitResult r = FitDipole(bg, c, g, o);
    used = r.target ? r.target->frames_used : 0;
    benchmark::DoNotOptimize(used);
  }
  state.counters["frames_used"] = static_cast<double>(used);
}
BENCHMARK(BM_FitDipole)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tensorcal::locate

BENCHMARK_MAIN();
