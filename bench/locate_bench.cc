// Google Benchmark of locate/ on one core: stages 1–2 (background and detection)
// per input frame of a 1 kHz, 2 m/s lawnmower survey (counter frames_per_s);
// one final fit over a realistic window (two passes, 1 kHz frames at 2 m/s,
// 5 cm bins) and over every pass of a six-line survey within the window; and
// the live engine over a whole survey, fits included.
#include <benchmark/benchmark.h>

#include "locate/live.h"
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

// Two 40 m passes 2 m apart, a target between them.
synthetic::Plan TwoPassPlan() {
  synthetic::Plan p = BenchPlan();
  p.lines = 2;
  p.length_m = 40;
  p.sources = {{Vec3(1.2, 20, -0.9), Vec3(0.4, 0.8, -1.2)}};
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

// One final fit of the plan's first candidate over every pass within its window.
void FitBench(benchmark::State& state, const synthetic::Plan& p) {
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
  int passes = 0;
  for (auto _ : state) {
    const FitResult r = FitDipole(bg, c, g, o);
    used = r.target ? r.target->frames_used : 0;
    passes = r.target ? r.target->passes : 0;
    benchmark::DoNotOptimize(used);
  }
  state.counters["frames_used"] = static_cast<double>(used);
  state.counters["passes"] = passes;
}

void BM_FitDipoleTwoPasses(benchmark::State& state) { FitBench(state, TwoPassPlan()); }
BENCHMARK(BM_FitDipoleTwoPasses)->Unit(benchmark::kMillisecond);

void BM_FitDipoleSixLines(benchmark::State& state) { FitBench(state, BenchPlan()); }
BENCHMARK(BM_FitDipoleSixLines)->Unit(benchmark::kMillisecond);

// The whole live engine (stages 1–4, every fit and update) per input frame.
void BM_LiveLocator(benchmark::State& state) {
  const synthetic::Plan p = BenchPlan();
  const std::vector<Frame> frames = synthetic::Simulate(p, 3);
  const Options o = BenchOptions(p);
  size_t targets = 0;
  for (auto _ : state) {
    LiveLocator live(o);
    for (size_t k = 0; k < frames.size(); k += 100) {
      live.Add(std::span<const Frame>(frames).subspan(
          k, std::min<size_t>(100, frames.size() - k)));
    }
    live.Finish();
    targets = live.targets().size();
    benchmark::DoNotOptimize(targets);
  }
  state.counters["frames_per_s"] = benchmark::Counter(
      static_cast<double>(frames.size()), benchmark::Counter::kIsIterationInvariantRate);
  state.counters["targets"] = static_cast<double>(targets);
}
BENCHMARK(BM_LiveLocator)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tensorcal::locate

BENCHMARK_MAIN();
