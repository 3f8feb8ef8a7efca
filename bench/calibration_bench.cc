// Google Benchmark of the whole calibration: reference fit + 48-parameter fit +
// outlier search + covariance, on one core, the paper's method (artificial) and
// joint side by side in the same run (joint=1 runs artificial first as its start;
// joint=2 is the joint fit solved by Ceres' DENSE_SCHUR over the same analytic
// Jacobians, JointFitOptions::ceres_solver, as the library baseline). Also
// counts the peak heap the call uses, to show memory linear in postures (counters
// peak_MB, bytes_per_posture).
//
// BM_Scenario/<file>/postures:N: every posture scenario of config/ (sim-*.toml but
// the daemon's rig configs) as users make their files from it, at the paper's 183
// postures and at 100 000, with the default options; its counters are where the
// solve time went (calib::SolvePhases), docs/performance.md's breakdown.
#include <benchmark/benchmark.h>
#include <glog/logging.h>

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include "calib/calibrate.h"
#include "formats/scenario_toml.h"
#include "sim/scenario.h"

namespace {

std::atomic<long> g_current{0}, g_peak{0};

void Track(long delta) {
  const long now = g_current.fetch_add(delta) + delta;
  long peak = g_peak.load();
  while (now > peak && !g_peak.compare_exchange_weak(peak, now)) {
  }
}

}  // namespace

void* operator new(std::size_t n) {
  void* p = std::malloc(n + 16);
  if (!p) throw std::bad_alloc();
  *static_cast<std::size_t*>(p) = n;
  Track(static_cast<long>(n));
  return static_cast<char*>(p) + 16;
}
void operator delete(void* p) noexcept {
  if (!p) return;
  char* base = static_cast<char*>(p) - 16;
  Track(-static_cast<long>(*reinterpret_cast<std::size_t*>(base)));
  std::free(base);
}
void operator delete(void* p, std::size_t) noexcept { operator delete(p); }

namespace tensorcal::calib {
namespace {

PostureSet Postures(int n) {
  sim::Scenario s;
  if (n == 183) {
    s.plan = sim::PaperPlan();
  } else {
    s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, n, Vec3::Zero()}};
  }
  return sim::Simulate(s, 1).postures;
}

void BM_Calibrate(benchmark::State& state) {
  const PostureSet ps = Postures(static_cast<int>(state.range(0)));
  CalibrationOptions opt;  // robust, covariance
  opt.robust = state.range(1) != 0;
  opt.method = state.range(2) != 0 ? Method::kJoint : Method::kArtificial;
  opt.joint.ceres_solver = state.range(2) == 2;
  long peak = 0;
  for (auto _ : state) {
    const long before = g_current.load();
    g_peak.store(before);
    Result<Calibration> c = Calibrate(ps, opt);
    peak = std::max(peak, g_peak.load() - before);
    if (!c || !c->quality.pass) state.SkipWithError("calibration failed");
    benchmark::DoNotOptimize(c);
  }
  state.counters["postures"] = static_cast<double>(ps.size());
  state.counters["peak_MB"] = peak / 1e6;
  state.counters["bytes_per_posture"] = static_cast<double>(peak) / ps.size();
}
BENCHMARK(BM_Calibrate)
    ->ArgsProduct({{183, 1000, 10000, 100000}, {1, 0}, {0, 1, 2}})
    ->ArgNames({"postures", "robust", "joint"})
    ->Unit(benchmark::kMillisecond);

void BM_Correct(benchmark::State& state) {
  const PostureSet ps = Postures(4096);
  const Corrector correct(sim::PaperPresets());
  size_t k = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(correct(ps[k++ & 4095]));
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_Correct);

// The per-frame correction with the heads' temperatures beside the one
// without, in the same run: temperature 0 is operator()(raw), 1 is
// operator()(raw, temp_C) of a calibration with a temperature model.
void BM_CorrectTemperature(benchmark::State& state) {
  constexpr size_t kFrames = 4096;
  const PostureSet ps = Postures(kFrames);
  Calibration cal;
  const auto presets = sim::PaperPresets();
  for (int n = 0; n < kSensors; ++n) {
    cal.sensors[n].params = presets[n];
    cal.sensors[n].params.temp.scale_per_C = Vec3(20e-6, -15e-6, 30e-6);
    cal.sensors[n].params.temp.bias_nT_per_C = Vec3(0.5, -0.3, 0.8);
  }
  cal.temperature = TemperatureModel{};
  const Corrector correct(cal);
  std::vector<std::array<double, kSensors>> temp(kFrames);
  for (size_t k = 0; k < kFrames; ++k) {
    for (int n = 0; n < kSensors; ++n) temp[k][n] = 10 + 20.0 * k / kFrames + n;
  }
  const bool with = state.range(0) != 0;
  size_t k = 0;
  for (auto _ : state) {
    const size_t j = k++ & (kFrames - 1);
    if (with) {
      benchmark::DoNotOptimize(correct(ps[j].raw, temp[j]));
    } else {
      benchmark::DoNotOptimize(correct(ps[j].raw));
    }
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_CorrectTemperature)->Arg(0)->Arg(1)->ArgName("temperature");

// A scenario file's plan at n postures, as the bars' recipe makes it
// (bench/postures-100k.toml): the paper's plan at 183, random postures at any
// other count, the file's seconds per posture kept. A plan of sweeps about one
// axis (sim-one-axis.toml: a degenerate set on purpose) stays one: n postures
// about that axis.
std::vector<sim::PlanStep> PlanAt(const std::vector<sim::PlanStep>& plan, int n) {
  const bool one_axis =
      !plan.empty() && std::all_of(plan.begin(), plan.end(), [&](const sim::PlanStep& p) {
        return p.kind == sim::PlanStep::Kind::kSweep && p.axis == plan[0].axis;
      });
  if (one_axis) {
    return {{sim::PlanStep::Kind::kSweep, plan[0].axis, 360.0 / n, n, Vec3::Zero()}};
  }
  if (n == 183) return sim::PaperPlan();
  return {{sim::PlanStep::Kind::kRandom, 'z', 0, n, Vec3::Zero()}};
}

// The posture scenarios of config/: sim-*.toml but the rig configs (sim-rig*.toml,
// the daemon's), by name.
std::vector<std::filesystem::path> ScenarioFiles() {
  std::vector<std::filesystem::path> out;
  for (const auto& e : std::filesystem::directory_iterator(TENSORCAL_CONFIG_DIR)) {
    const std::string name = e.path().filename().string();
    if (name.starts_with("sim-") && !name.starts_with("sim-rig") &&
        e.path().extension() == ".toml") {
      out.push_back(e.path());
    }
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The phases of the solve (SolvePhases), ms of the last iteration.
void PhaseCounters(const Calibration& c, benchmark::State& state) {
  const SolvePhases& t = c.fit.phases;
  state.counters["outliers_ms"] = t.outliers_ms;
  state.counters["reference_ms"] = t.reference_ms;
  state.counters["sensors_ms"] = t.sensors_ms;
  state.counters["joint_ms"] = t.joint_ms;
  state.counters["identify_ms"] = t.identify_ms;
  state.counters["lm_ms"] = t.lm_ms;
  state.counters["noise_ms"] = t.noise_ms;
  state.counters["covariance_ms"] = t.covariance_ms;
  state.counters["temperature_ms"] = t.temperature_ms;
  state.counters["verdict_ms"] = t.verdict_ms;
  state.counters["temperature_rounds"] = t.temperature_rounds;
  state.counters["rounds"] = t.noise_rounds;
  state.counters["iterations"] = t.lm_iterations;
}

// A calibration with the default options of a scenario file's postures. The
// verdict is a counter, not an error: sim-one-axis fails on purpose, and
// sim-noisy-head's noisy head fails the TMI gate.
void BM_Scenario(benchmark::State& state, const std::filesystem::path& file, int n) {
  Result<formats::ScenarioFile> f = formats::ReadScenarioToml(file.string());
  if (!f) {
    state.SkipWithError(f.error().c_str());
    return;
  }
  sim::Scenario s = f->scenario;
  s.plan = PlanAt(s.plan, n);
  const PostureSet ps = sim::Simulate(s, f->seed.value_or(1)).postures;
  const CalibrationOptions opt;
  Result<Calibration> c = Error("not run");
  for (auto _ : state) {
    c = Calibrate(ps, opt);
    if (!c) state.SkipWithError(c.error().c_str());
    benchmark::DoNotOptimize(c);
  }
  if (!c) return;
  state.counters["postures"] = static_cast<double>(ps.size());
  state.counters["pass"] = c->quality.pass ? 1 : 0;
  state.counters["outliers"] = static_cast<double>(c->outliers.size());
  state.counters["fitted_temperature"] =
      c->temperature && c->temperature->source == TemperatureModel::Source::kFitted ? 1
                                                                                    : 0;
  PhaseCounters(*c, state);
}

void RegisterScenarios() {
  for (const std::filesystem::path& file : ScenarioFiles()) {
    for (int n : {183, 100000}) {
      const std::string name =
          "BM_Scenario/" + file.stem().string() + "/postures:" + std::to_string(n);
      benchmark::RegisterBenchmark(name.c_str(), BM_Scenario, file, n)
          ->Unit(benchmark::kMillisecond);
    }
  }
}

}  // namespace
}  // namespace tensorcal::calib

int main(int argc, char** argv) {
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(argv[0]);
  tensorcal::calib::RegisterScenarios();
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
