// Shared helpers for the accuracy tests: random presets, fresh-data scoring, and
// the temperature tests' head drift.
#pragma once

#include <array>
#include <cmath>
#include <random>

#include "calib/calibrate.h"
#include "sim/scenario.h"

namespace tensorcal::testing {

using calib::kDeg;
using calib::SensorParams;

// Presets of the same kind as the paper's Table 3, drawn at random.
inline std::array<SensorParams, calib::kSensors> RandomPresets(uint64_t seed) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> a(-4 * kDeg, 4 * kDeg), c(0.8, 1.3),
      i(-400, 400);
  std::array<SensorParams, calib::kSensors> s;
  for (SensorParams& p : s) {
    p.theta = a(g);
    p.phi = a(g);
    p.psi = a(g);
    p.c = calib::Vec3(c(g), c(g), c(g));
    p.i = calib::Vec3(i(g), i(g), i(g));
    p.alpha = a(g);
    p.beta = a(g);
    p.gamma = a(g);
  }
  return s;
}

// The heads' temperature drift that the temperature tests give the simulated
// sensors, as a scenario TOML's [[sensor]] tables: the scale's drift
// in ppm/°C and the bias's in nT/°C, per axis. Append it after [temperature].
inline constexpr const char* kHeadDriftToml =
    "[[sensor]]\nid = 1\nscale_ppm_per_C = [30, -20, 25]\n"
    "bias_nT_per_C = [0.8, -0.5, 0.3]\n"
    "[[sensor]]\nid = 2\nscale_ppm_per_C = [-15, 35, 10]\n"
    "bias_nT_per_C = [-0.6, 0.9, 0.2]\n"
    "[[sensor]]\nid = 3\nscale_ppm_per_C = [20, 5, -30]\n"
    "bias_nT_per_C = [0.4, 0.1, -0.9]\n"
    "[[sensor]]\nid = 4\nscale_ppm_per_C = [8, 28, 18]\n"
    "bias_nT_per_C = [1.0, -0.2, 0.5]\n";

// RMS over sensors of the TMI RMSE and RMS over components of the tensor RMSE,
// both against the true field of a simulated set.
struct Score {
  double tmi = 0, tensor = 0;
};

inline Score ScoreOn(const std::array<SensorParams, calib::kSensors>& p,
                     const sim::SimulatedSet& set, double baseline_m) {
  calib::RmseAccumulator acc(baseline_m);
  const calib::Corrector correct(p);
  for (size_t k = 0; k < set.postures.size(); ++k) {
    acc.Add(correct(set.postures[k]), set.true_tmi[k]);
  }
  Score s;
  for (double x : acc.Tmi()) s.tmi += x * x / calib::kSensors;
  for (double x : acc.Tensor()) s.tensor += x * x / 6;
  s.tmi = std::sqrt(s.tmi);
  s.tensor = std::sqrt(s.tensor);
  return s;
}

inline std::array<SensorParams, calib::kSensors> ParamsOf(const calib::Calibration& c) {
  std::array<SensorParams, calib::kSensors> p;
  for (int n = 0; n < calib::kSensors; ++n) p[n] = c.sensors[n].params;
  return p;
}

}  // namespace tensorcal::testing
