// The target chain's accuracy over random surveys: random rigs (presets like the
// paper's), a 20 nT/m site gradient, each rig calibrated from its own simulated
// session (the default method, not the truth), the survey world's fields at each
// sensor through the rig's errors and noise, then locate/. Beside each target,
// the oracle: its true position and moment, and its Cramér–Rao bound computed
// here from the same geometry, the frames the fit used and the noise.
//
// Prints the table of docs/accuracy.md ("Buried targets").
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <random>

#include "calib/calibrate.h"
#include "locate/local_frame.h"
#include "locate/locate.h"
#include "sim/survey_world.h"
#include "sim_helpers.h"

namespace tensorcal {
namespace {

using calib::Mat3;
using calib::Vec3;

constexpr double kRate = 1000;  // frames per second, as the card delivers them

struct Rig {
  sim::Scenario scenario;
  calib::Calibration cal;
  std::array<double, 4> noise{};
};

Rig MakeRig(uint64_t seed) {
  Rig r;
  r.scenario.sensors = testing::RandomPresets(seed);
  r.scenario.gradient_nT_per_m = sim::RandomGradient(20, seed);
  r.scenario.tmi_noise_nT = 0.1;
  const sim::SimulatedSet set = sim::Simulate(r.scenario, seed);
  auto cal = calib::Calibrate(set.postures, calib::CalibrationOptions{});
  EXPECT_TRUE(cal) << cal.error();
  if (cal) r.cal = *cal;
  for (int n = 0; n < 4; ++n) r.noise[n] = r.cal.sensors[n].noise_nT.value_or(1.0);
  return r;
}

struct Buried {
  Vec3 p, m;
  double snr = 0;  // closest approach: ‖G‖_F / (3 σ_G), σ_G = √2 σ / d
};

// A lawnmower of `lines` lines, 2 m apart, at 2 m/s, with targets every 8 m along
// the lines at random depths (0.3–2 m), moments (0.1–5 A·m²) and offsets (within
// 3 m of a line).
sim::SurveyWorld MakeWorld(uint64_t seed, int lines, double length, double noise,
                           std::vector<Buried>* truth) {
  std::mt19937_64 g(seed * 7919);
  std::uniform_real_distribution<double> u(0, 1);
  sim::SurveyWorld w;
  w.pattern.line_length_m = length;
  w.pattern.line_spacing_m = 2;
  w.pattern.speed_m_s = 2;
  const locate::LocalFrame f(w.pattern.origin_lat_deg, w.pattern.origin_lon_deg);
  for (double north = 8; north <= length - 8; north += 8) {
    Buried b;
    const double depth = 0.3 + 1.7 * u(g);
    const double east = -1 + (2.0 * (lines - 1) + 2) * u(g);
    b.p = Vec3(east, north, -depth);
    b.m = Vec3(u(g) - 0.5, u(g) - 0.5, u(g) - 0.5).normalized() *
          std::exp(std::log(0.1) + std::log(50.0) * u(g));
    const double line_east = std::clamp(std::round(east / 2) * 2, 0.0, 2.0 * (lines - 1));
    const Mat3 G = locate::DipoleGradient(Vec3(line_east, north, w.height_m), b.p, b.m);
    b.snr = G.norm() / (3 * std::sqrt(2.0) * noise / 0.5);
    const auto [lat, lon] = f.ToLatLon(east, north);
    w.targets.push_back({lat, lon, depth, b.m});
    truth->push_back(b);
  }
  return w;
}

// The survey as the rig records it: the fields through the rig's true errors
// plus noise, corrected by its calibration, positioned by the pattern.
std::vector<locate::Frame> Record(const Rig& r, const sim::SurveyWorld& w, double seconds,
                                  uint64_t seed) {
  std::mt19937_64 g(seed);
  std::normal_distribution<double> n01(0, 1);
  const calib::Corrector correct(r.cal);
  std::vector<locate::Frame> out;
  for (int64_t k = 0; k < static_cast<int64_t>(seconds * kRate); ++k) {
    const double t = k / kRate;
    const auto b = sim::FieldsInPlatform(r.scenario, w, t);
    std::array<Vec3, 4> raw;
    for (int n = 0; n < 4; ++n) {
      raw[n] = calib::Forward(r.scenario.sensors[n], b[n]);
      for (int a = 0; a < 3; ++a) raw[n][a] += r.scenario.sensor_noise_nT * n01(g);
    }
    const sim::SurveyPoint p = sim::SurveyAt(w.pattern, t);
    locate::Frame f;
    f.utc_ns = k * 1'000'000;
    f.centre_enu = Vec3(p.east_m, p.north_m, w.height_m);
    f.heading_deg = p.track_deg;
    f.b = correct(raw);
    out.push_back(f);
  }
  return out;
}

struct Row {
  double depth, moment, bound_h, bound_z, star_h, star_z, fit_h, fit_z;
};

// Everything the surveys found, against the truth.
struct Tally {
  int strong = 0, strong_found = 0, false_alarms = 0;
  double line_km = 0;
  std::vector<double> h_ratio, z_ratio, angles;
  double min_dipolarity = 1;
  std::vector<Row> rows;
};

// One found target against its truth; the bound at the truth, over the frames
// the fit used (those within window_m/2 of where it was seeded).
void Score(uint64_t seed, const Rig& rig, const locate::Background& bg,
           const locate::Options& o, const Buried& b, const locate::Target& t, Tally* y) {
  std::vector<locate::AnomalyFrame> near;
  for (const locate::AnomalyFrame& a : bg.frames)
    if ((a.centre_enu - t.first_guess_enu).head<2>().norm() <= o.window_m / 2)
      near.push_back(a);
  const Mat3 crb = locate::PositionBound(near, b.p, b.m, rig.noise, o.baseline_m);
  const double bh = std::sqrt(crb(0, 0) + crb(1, 1)), bz = std::sqrt(crb(2, 2));
  const double fh = (t.position_enu - b.p).head<2>().norm();
  const double fz = std::abs(t.position_enu.z() - b.p.z());
  y->rows.push_back({-b.p.z(), b.m.norm(), bh, bz,
                     (t.first_guess_enu - b.p).head<2>().norm(),
                     std::abs(t.first_guess_enu.z() - b.p.z()), fh, fz});
  if (b.snr < 10) return;
  y->h_ratio.push_back(fh / std::max(1.5 * bh, 0.05));
  y->z_ratio.push_back(fz / std::max(1.5 * bz, 0.05));
  y->min_dipolarity = std::min(y->min_dipolarity, t.dipolarity);
  EXPECT_GT(t.dipolarity, 0.8) << "seed " << seed << ": a compact dipole at "
                               << b.p.transpose() << " is dipolar";
  y->angles.push_back(
      std::acos(std::clamp(t.moment_enu.normalized().dot(b.m.normalized()), -1.0, 1.0)) /
      calib::kDeg);
}

// One random rig's survey of four 40 m lines.
void Survey(uint64_t seed, Tally* y) {
  const Rig rig = MakeRig(seed);
  std::vector<Buried> truth;
  const int lines = 4;
  const double length = 40;
  const sim::SurveyWorld w =
      MakeWorld(seed, lines, length, rig.scenario.sensor_noise_nT, &truth);
  const auto frames = Record(rig, w, (lines * length + (lines - 1) * 2) / 2, seed);
  y->line_km += lines * length / 1000;
  locate::Options o;
  o.noise_nT = rig.noise;
  const locate::Survey s = locate::FindTargets(frames, o);
  const locate::Background bg = locate::RemoveBackground(frames, o);
  std::vector<bool> used(s.targets.size(), false);
  for (const Buried& b : truth) {
    y->strong += b.snr >= 10;
    int best = -1;
    double err = 1.5;  // a found target further than this is another one
    for (size_t k = 0; k < s.targets.size(); ++k) {
      const double e = (s.targets[k].position_enu - b.p).head<2>().norm();
      if (!used[k] && e < err) err = e, best = static_cast<int>(k);
    }
    if (best < 0) {
      EXPECT_LT(b.snr, 10) << "seed " << seed << ": missed the target at "
                           << b.p.transpose() << ", |m| " << b.m.norm();
      continue;
    }
    used[best] = true;
    y->strong_found += b.snr >= 10;
    Score(seed, rig, bg, o, b, s.targets[best], y);
  }
  for (bool u : used) y->false_alarms += !u;
}

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? INFINITY : v[v.size() / 2];
}

double Worst(const std::vector<double>& v) {
  return v.empty() ? INFINITY : *std::max_element(v.begin(), v.end());
}

TEST(LocateAccuracy, RandomSurveysAreFoundAndLocatedAtTheBound) {
  Tally y;
  for (uint64_t seed = 1; seed <= 6; ++seed) Survey(seed, &y);
  std::printf(
      "| depth m | |m| A·m² | bound σ_h m | bound σ_z m | stage 3 err_h | "
      "stage 3 err_z | stage 4 err_h | stage 4 err_z |\n");
  for (const Row& r : y.rows)
    std::printf("| %.2f | %.2f | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f |\n", r.depth,
                r.moment, r.bound_h, r.bound_z, r.star_h, r.star_z, r.fit_h, r.fit_z);
  std::printf(
      "strong %d found %d, false %d over %.2f km; err/allowance median h %.2f "
      "z %.2f, worst h %.2f z %.2f; median angle %.1f°; dipolarity ≥ %.3f\n",
      y.strong, y.strong_found, y.false_alarms, y.line_km, Median(y.h_ratio),
      Median(y.z_ratio), Worst(y.h_ratio), Worst(y.z_ratio), Median(y.angles),
      y.min_dipolarity);
  EXPECT_EQ(y.strong_found, y.strong);
  EXPECT_LE(y.false_alarms, std::max(1.0, std::floor(y.line_km)));
  // With neighbours 8 m apart, fitted together: the median error within half
  // of max(1.5 × the bound, 5 cm), horizontally and in depth, and the worst
  // within 1.5 times it; every strong target dipolar.
  EXPECT_LE(Median(y.h_ratio), 0.5);
  EXPECT_LE(Median(y.z_ratio), 0.5);
  EXPECT_LE(Worst(y.h_ratio), 1.5);
  EXPECT_LE(Worst(y.z_ratio), 1.5);
  EXPECT_LE(Median(y.angles), 5.0);
}

}  // namespace
}  // namespace tensorcal
