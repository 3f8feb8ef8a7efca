// Tests of locate/: the dipole's field and gradient, μ and its noise, STAR, the
// background, detection, the dipole fit against its Cramér–Rao bound, and the
// live engine (blocks, delays, updates, memory), on synthetic lawnmower surveys
// (locate/synthetic.h).
#include "locate/locate.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <random>
#include <span>
#include <string>

#include "calib/tensor.h"
#include "locate/internal.h"
#include "locate/live.h"
#include "locate/synthetic.h"

namespace tensorcal::locate {
namespace {

using synthetic::Plan;
using synthetic::Source;

Vec3 RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0, 1);
  return Vec3(n(rng), n(rng), n(rng)).normalized();
}

Options OptionsFor(const Plan& p) {
  Options o;
  o.baseline_m = p.baseline_m;
  o.noise_nT = p.noise_nT;
  return o;
}

// μ at the detection threshold in one bin of the plan's survey, nT/m.
double ThresholdMu(const Plan& p, const Options& o) {
  const double per_bin = o.bin_m / (p.speed_mps / p.rate_hz);
  return (kMuNoiseMean + o.threshold_sigma * kMuNoiseSd) *
         TensorNoise(p.noise_nT, p.baseline_m) / std::sqrt(per_bin);
}

// Horizontal distance from p to the nearest line of the plan (lines run north).
double ToNearestLine(const Plan& p, const Vec3& at) {
  double best = 1e9;
  for (int k = 0; k < p.lines; ++k) {
    best = std::min(best, std::abs(at.x() - (p.start_enu.x() + k * p.spacing_m)));
  }
  return best;
}

// `count` sources 25 m apart along the lines (beyond one another's fit window),
// from 20 m in, anywhere across the lines, 0.3–2 m deep,
// 0.1–5 A·m² in any direction; redrawn until μ on the nearest line (3·k·|m|/r⁴)
// is at least 3× the detection threshold, so that each must be found.
std::vector<Source> RandomSources(const Plan& p, const Options& o, int count,
                                  std::mt19937_64& rng) {
  std::uniform_real_distribution<double> across(0, (p.lines - 1) * p.spacing_m),
      depth(0.3, 2.0), log_m(std::log(0.1), std::log(5.0)), jitter(-1, 1);
  std::vector<Source> s;
  while (static_cast<int>(s.size()) < count) {
    const Vec3 at(p.start_enu.x() + across(rng), 20 + 25.0 * s.size() + jitter(rng),
                  -depth(rng));
    const double m = std::exp(log_m(rng));
    const double r = std::hypot(ToNearestLine(p, at), p.start_enu.z() - at.z());
    if (3 * kDipoleNt * m / std::pow(r, 4) < 3 * ThresholdMu(p, o)) continue;
    s.push_back({at, m * RandomUnit(rng)});
  }
  return s;
}

Plan SurveyPlan(std::mt19937_64& rng) {
  Plan p;
  p.lines = 6;
  p.spacing_m = 2;
  p.length_m = 90;
  std::uniform_real_distribution<double> sigma(0.5, 2.0), offset(-3, 3);
  for (double& s : p.noise_nT) s = sigma(rng);
  for (Vec3& v : p.offset_p) v = Vec3(offset(rng), offset(rng), offset(rng));
  return p;
}

const Target* Nearest(const Survey& s, const Vec3& p) {
  const Target* best = nullptr;
  for (const Target& t : s.targets) {
    const double d = std::hypot(t.position_enu.x() - p.x(), t.position_enu.y() - p.y());
    if (!best ||
        d < std::hypot(best->position_enu.x() - p.x(), best->position_enu.y() - p.y())) {
      best = &t;
    }
  }
  return best;
}

double AngleDeg(const Vec3& a, const Vec3& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) /
         calib::kDeg;
}

double HorizontalDistanceOf(const Frame& f, const Target& t) {
  return (f.centre_enu - t.position_enu).head<2>().norm();
}

std::vector<AnomalyFrame> Within(const Background& bg, const Vec3& p, double r) {
  std::vector<AnomalyFrame> in;
  for (const AnomalyFrame& f : bg.frames) {
    if (std::hypot(f.centre_enu.x() - p.x(), f.centre_enu.y() - p.y()) <= r)
      in.push_back(f);
  }
  return in;
}

TEST(Dipole, GradientIsTheFiniteDifferenceOfTheField) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int t = 0; t < 100; ++t) {
    const Vec3 p(u(rng), u(rng), -1 - std::abs(u(rng)));
    const Vec3 m = 2 * RandomUnit(rng), r(u(rng), u(rng), 0.4);
    const Mat3 g = DipoleGradient(r, p, m);
    const double h = 1e-5;
    for (int j = 0; j < 3; ++j) {
      const Vec3 e = h * Vec3::Unit(j);
      const Vec3 col = (DipoleField(r + e, p, m) - DipoleField(r - e, p, m)) / (2 * h);
      EXPECT_LT((g.col(j) - col).norm(), 1e-6 * g.norm()) << t << " " << j;
    }
    EXPECT_LT(std::abs(g.trace()), 1e-12 * g.norm());
    EXPECT_LT((g - g.transpose()).norm(), 1e-12 * g.norm());
  }
}

// The fit's model of a bin (the four sensors, each over ±spread): with its
// derivatives the same field to the bit as without, the mean of the field at the
// nodes, and derivatives that are the field's finite differences.
TEST(Dipole, TheFitsModelOfABinIsTheFieldAndItsDerivatives) {
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-3, 3);
  for (int t = 0; t < 200; ++t) {
    std::array<Vec3, 4> at;
    for (Vec3& a : at) a = Vec3(u(rng), u(rng), 0.4 + 0.05 * u(rng));
    const Vec3 spread = t % 2 ? Vec3(0.01 * u(rng), 0.01 * u(rng), 0) : Vec3::Zero();
    const Vec3 p(u(rng), u(rng), -1 - std::abs(u(rng))), m = 2 * RandomUnit(rng);
    detail::Vec12 b, plain;
    detail::Mat12x6 j;
    detail::DipoleFrame(at, spread, p, m, &b, &j);
    detail::DipoleFrame(at, spread, p, m, &plain, nullptr);
    EXPECT_EQ(std::memcmp(b.data(), plain.data(), sizeof b), 0) << t;
    for (int n = 0; n < 4; ++n) {
      const Vec3 mean =
          spread.squaredNorm() > 0
              ? (DipoleField(at[n] + spread, p, m) + DipoleField(at[n] - spread, p, m)) /
                    2
              : DipoleField(at[n], p, m);
      EXPECT_LT((b.segment<3>(3 * n) - mean).norm(), 1e-12 * mean.norm()) << t;
    }
    const double h = 1e-6;
    for (int c = 0; c < 6; ++c) {
      const Vec3 e = h * Vec3::Unit(c % 3);
      detail::Vec12 hi, lo;
      detail::DipoleFrame(at, spread, c < 3 ? p + e : p, c < 3 ? m : m + e, &hi, nullptr);
      detail::DipoleFrame(at, spread, c < 3 ? p - e : p, c < 3 ? m : m - e, &lo, nullptr);
      const detail::Vec12 col = (hi - lo) / (2 * h);
      EXPECT_LT((j.col(c) - col).norm(), 1e-6 * j.col(c).norm()) << t << " " << c;
    }
  }
}

TEST(Dipole, SourceStrengthIsThreeKMOverRToTheFourthInAnyDirection) {
  std::mt19937_64 rng(2);
  for (int t = 0; t < 100; ++t) {
    const Vec3 d = (0.5 + t * 0.05) * RandomUnit(rng),
               m = (0.1 + t * 0.05) * RandomUnit(rng);
    const double mu = SourceStrength(DipoleGradient(d, Vec3::Zero(), m));
    EXPECT_NEAR(mu, 3 * kDipoleNt * m.norm() / std::pow(d.norm(), 4), 1e-9 * mu) << t;
  }
}

// The floor's constants are μ of the rig's tensor of pure white noise, in σ_G.
TEST(Detect, NoiseConstantsMatchAMonteCarloOfTheRigsTensor) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0, 1);
  const std::array<double, 4> sigma = {1.3, 1.3, 1.3, 1.3};
  const double sg = TensorNoise(sigma, 0.5);
  EXPECT_NEAR(sg, std::sqrt(2.0) * 1.3 / 0.5, 1e-12);
  std::vector<double> mu(200000);
  for (double& v : mu) {
    std::array<Vec3, 4> b;
    for (int s = 0; s < 4; ++s) b[s] = sigma[s] * Vec3(n(rng), n(rng), n(rng));
    v = SourceStrength(calib::ComputeTensor(b, 0.5).g) / sg;
  }
  double sum = 0, sum2 = 0;
  for (double v : mu) sum += v, sum2 += v * v;
  const double mean = sum / mu.size(), sd = std::sqrt(sum2 / mu.size() - mean * mean);
  std::nth_element(mu.begin(), mu.begin() + mu.size() / 2, mu.end());
  EXPECT_NEAR(mean, kMuNoiseMean, 0.01 * kMuNoiseMean);
  EXPECT_NEAR(sd, kMuNoiseSd, 0.01 * kMuNoiseSd);
  EXPECT_NEAR(mu[mu.size() / 2], kMuNoiseMedian, 0.01 * kMuNoiseMedian);
}

// One noise-free frame with the exact field and gradient: p = r + 3·G⁻¹·ΔB.
TEST(Star, RecoversThePositionAndMomentExactlyFromOneNoiseFreeFrame) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-3, 3), depth(0.3, 2), heading(0, 360);
  Options o;
  for (int t = 0; t < 200; ++t) {
    const Vec3 p(u(rng), u(rng), -depth(rng)), m = 3 * RandomUnit(rng);
    Background bg;
    AnomalyFrame f;
    f.centre_enu = Vec3(u(rng), u(rng), 0.4);
    f.platform_to_enu = PlatformToEnu(heading(rng));
    for (int n = 0; n < 4; ++n) {
      f.db[n] =
          DipoleField(f.centre_enu + f.platform_to_enu * SensorOffset(n, 0.5), p, m);
    }
    f.dB = DipoleField(f.centre_enu, p, m);
    f.dG = DipoleGradient(f.centre_enu, p, m);
    bg.frames = {f};
    const FirstGuess g = FirstEstimate(bg, {0, SourceStrength(f.dG), 0, {0}}, o);
    ASSERT_TRUE(g.ok) << t;
    EXPECT_LT((g.position_enu - p).norm(), 1e-9 * (f.centre_enu - p).norm()) << t;
    EXPECT_LT((g.moment_enu - m).norm(), 1e-7 * m.norm()) << t;
  }
}

// A survey of nothing but the earth field, a 20 nT/m regional gradient, each
// sensor's own offset in P and noise, on a lawnmower with turns.
TEST(Background, RemovesTheEarthFieldAndRegionalGradientWithoutATrend) {
  std::mt19937_64 rng(5);
  Plan p = SurveyPlan(rng);
  p.lines = 4;
  p.noise_nT = {1, 1, 1, 1};
  p.no_fix_every = 97;
  p.no_heading_every = 101;
  const std::vector<Frame> frames = synthetic::Simulate(p, 5);
  const Options o = OptionsFor(p);
  const Background bg = RemoveBackground(frames, o);
  size_t no_fix = 0, no_heading = 0, kept = 0;
  for (const Frame& f : frames) {
    if (!f.centre_enu.allFinite()) {
      ++no_fix;
    } else if (!std::isfinite(f.heading_deg)) {
      ++no_heading;
    }
  }
  for (const AnomalyFrame& f : bg.frames) kept += f.count;
  EXPECT_EQ(bg.skipped_no_fix, no_fix);
  EXPECT_EQ(bg.skipped_no_heading, no_heading);
  EXPECT_GT(bg.skipped_turning, 0u);  // the turns
  EXPECT_EQ(kept + no_fix + no_heading + bg.skipped_turning, frames.size());
  EXPECT_EQ(bg.segments, p.lines);  // one pass per line: the turns cut them
  for (int seg = 0; seg < bg.segments; ++seg) {
    std::vector<const AnomalyFrame*> f;
    for (const AnomalyFrame& a : bg.frames) {
      if (a.segment == seg) f.push_back(&a);
    }
    ASSERT_GT(f.size(), 1000u);
    // Least-squares line of each component along the pass, and the ends' mean.
    const double s0 = f.front()->along_m, len = f.back()->along_m - s0;
    for (int j = 0; j < 3; ++j) {
      double sx = 0, sy = 0, sxx = 0, sxy = 0, ends = 0;
      int n_ends = 0;
      for (const AnomalyFrame* a : f) {
        const double x = a->along_m - s0, y = a->dB(j);
        sx += x, sy += y, sxx += x * x, sxy += x * y;
        if (x < 5 || x > len - 5) ends += y, ++n_ends;
      }
      const double n = f.size();
      const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
      EXPECT_LT(std::abs(slope), 2e-3) << seg << " " << j;  // of 20 nT/m and more
      EXPECT_LT(std::abs(sy / n), 0.05) << seg << " " << j;
      EXPECT_LT(std::abs(ends / n_ends), 0.1) << seg << " " << j;
    }
    // The mean tensor over the pass: within twice what white noise alone leaves
    // (‖·‖ of nine components of σ_G·noise_scale/√n), of ‖G‖ ≈ 40 nT/m removed.
    Mat3 mean_g = Mat3::Zero();
    for (const AnomalyFrame* a : f) mean_g += a->dG / static_cast<double>(f.size());
    const double noise_only = 3 * TensorNoise(p.noise_nT, p.baseline_m) *
                              f[f.size() / 2]->noise_scale / std::sqrt(f.size());
    EXPECT_LT(mean_g.norm(), 2 * noise_only) << seg;
  }
}

// The anomaly of a dipole a metre down is left whole: the background does not
// follow it.
TEST(Background, KeepsTheAnomalyOfANearbyDipole) {
  std::mt19937_64 rng(6);
  Plan p = SurveyPlan(rng);
  p.noise_nT = {0.5, 0.5, 0.5, 0.5};
  p.lines = 3;
  const Vec3 at(p.start_enu.x() + p.spacing_m, 30, -1.0);
  p.sources = {{at, Vec3(0.3, 0.5, -0.8)}};
  const Options o = OptionsFor(p);
  const Background bg = RemoveBackground(synthetic::Simulate(p, 6), o);
  double peak = 0, peak_true = 0, err2 = 0;
  int n = 0;
  for (const AnomalyFrame& f : Within(bg, at, 3)) {
    for (int s = 0; s < 4; ++s) {
      const Vec3 truth =
          DipoleField(f.centre_enu + f.platform_to_enu * SensorOffset(s, 0.5), at,
                      p.sources[0].moment_enu);
      peak = std::max(peak, f.db[s].norm());
      peak_true = std::max(peak_true, truth.norm());
      err2 += (f.db[s] - truth).squaredNorm();
      ++n;
    }
  }
  ASSERT_GT(n, 100);
  EXPECT_GT(peak_true, 50);
  EXPECT_NEAR(peak, peak_true, 0.02 * peak_true);
  EXPECT_LT(std::sqrt(err2 / n), 0.02 * peak_true);
}

// Every target once, however many passes saw it; one of them from two passes.
TEST(Detect, FindsEveryTargetOnceAcrossPasses) {
  int multi = 0;
  for (uint64_t seed = 10; seed < 13; ++seed) {
    std::mt19937_64 rng(seed);
    Plan p = SurveyPlan(rng);
    const Options o = OptionsFor(p);
    p.sources = RandomSources(p, o, 3, rng);
    const Background bg = RemoveBackground(synthetic::Simulate(p, seed), o);
    const Detection d = Detect(bg, o);
    EXPECT_EQ(d.candidates.size(), p.sources.size()) << seed;
    EXPECT_GT(d.floor, 0);
    for (const Source& s : p.sources) {
      int found = 0;
      for (const Candidate& c : d.candidates) {
        const FirstGuess g = FirstEstimate(bg, c, o);
        if (g.ok && (g.position_enu - s.position_enu).head<2>().norm() < 1.5) {
          ++found;
          std::vector<int> segs;
          for (size_t k : c.peaks) segs.push_back(bg.frames[k].segment);
          std::sort(segs.begin(), segs.end());
          multi += std::unique(segs.begin(), segs.end()) - segs.begin() > 1;
          EXPECT_GT(c.mu, (kMuNoiseMean + o.threshold_sigma * kMuNoiseSd) / kMuNoiseSd *
                              c.floor);
        }
      }
      EXPECT_EQ(found, 1) << seed << " at " << s.position_enu.transpose();
    }
  }
  EXPECT_GT(multi, 0);
}

struct Errors {
  std::vector<double> z;      // position error / bound σ, per coordinate
  std::vector<double> ratio;  // fitted σ / bound σ, per coordinate
  double worst_angle = 0;
  int missed = 0, extra = 0;
};

void Accumulate(const Plan& p, const Options& o, uint64_t seed, Errors* e) {
  const std::vector<Frame> frames = synthetic::Simulate(p, seed);
  const Survey s = FindTargets(frames, o);
  const Background bg = RemoveBackground(frames, o);
  e->extra += static_cast<int>(s.targets.size()) - static_cast<int>(p.sources.size());
  for (const Source& src : p.sources) {
    const Target* t = Nearest(s, src.position_enu);
    if (!t || (t->position_enu - src.position_enu).head<2>().norm() > 1) {
      ++e->missed;
      continue;
    }
    const Mat3 bound =
        PositionBound(Within(bg, src.position_enu, o.window_m / 2), src.position_enu,
                      src.moment_enu, p.noise_nT, p.baseline_m);
    for (int i = 0; i < 3; ++i) {
      const double sd = std::sqrt(bound(i, i));
      e->z.push_back((t->position_enu(i) - src.position_enu(i)) / sd);
      e->ratio.push_back(t->sigma_enu(i) / sd);
    }
    e->worst_angle = std::max(e->worst_angle, AngleDeg(t->moment_enu, src.moment_enu));
    EXPECT_GT(t->dipolarity, 0.9) << seed;
    // snr and the time: those of the true dipole at the bin of closest approach.
    const AnomalyFrame& near = *std::min_element(
        bg.frames.begin(), bg.frames.end(), [&](const auto& a, const auto& b) {
          return (a.centre_enu - t->position_enu).template head<2>().norm() <
                 (b.centre_enu - t->position_enu).template head<2>().norm();
        });
    std::array<Vec3, 4> b_p;
    for (int n = 0; n < 4; ++n) {
      const Vec3 at = near.centre_enu + near.platform_to_enu * SensorOffset(n, 0.5);
      b_p[n] = near.platform_to_enu.transpose() *
               DipoleField(at, src.position_enu, src.moment_enu);
    }
    const double snr = calib::ComputeTensor(b_p, 0.5).g.norm() /
                       (3 * TensorNoise(p.noise_nT, p.baseline_m));
    EXPECT_NEAR(t->snr, snr, 0.05 * snr) << seed;
    EXPECT_EQ(t->utc_ns, near.utc_ns) << seed;
  }
  // Ids 1, 2, … in the order the targets were first reported; utc_ns is the
  // closest approach of every pass, which a later pass can make later.
  for (size_t i = 0; i < s.targets.size(); ++i) {
    EXPECT_EQ(s.targets[i].id, static_cast<int>(i + 1));
  }
}

void ExpectEfficient(const Errors& e, double ratio_lo, double ratio_hi) {
  ASSERT_FALSE(e.z.empty());
  double z2 = 0, worst = 0;
  for (double z : e.z) z2 += z * z, worst = std::max(worst, std::abs(z));
  const double rms = std::sqrt(z2 / e.z.size());
  const auto [lo, hi] = std::minmax_element(e.ratio.begin(), e.ratio.end());
  std::printf(
      "error/bound over %zu coordinates: RMS %.2f, worst %.2f; fitted σ/bound "
      "%.3f..%.3f; moment direction within %.2f°\n",
      e.z.size(), rms, worst, *lo, *hi, e.worst_angle);
  EXPECT_EQ(e.missed, 0);
  EXPECT_EQ(e.extra, 0);
  EXPECT_LT(rms, 2.0) << "RMS of error/bound over " << e.z.size();
  EXPECT_LT(worst, 5.0);
  for (double r : e.ratio) {
    EXPECT_GT(r, ratio_lo);
    EXPECT_LT(r, ratio_hi);
  }
  EXPECT_LT(e.worst_angle, 10.0);
}

// Position errors over seeds against the Cramér–Rao bound at the true dipole:
// their RMS within 2 σ, the fit's own σ close to the bound.
TEST(Locate, FittedPositionsAreWithinTheBoundOverSeeds) {
  Errors e;
  for (uint64_t seed = 20; seed < 24; ++seed) {
    std::mt19937_64 rng(seed);
    Plan p = SurveyPlan(rng);
    const Options o = OptionsFor(p);
    p.sources = RandomSources(p, o, 3, rng);
    Accumulate(p, o, seed, &e);
  }
  ExpectEfficient(e, 0.9, 1.1);
}

// Without the sensors' noise the floor comes from μ itself and σ from the fit's
// residuals: the same targets, σ still close to the bound of the true noise.
TEST(Locate, EstimatesTheNoiseWhenItIsNotGiven) {
  Errors e;
  for (uint64_t seed = 30; seed < 33; ++seed) {
    std::mt19937_64 rng(seed);
    Plan p = SurveyPlan(rng);
    Options o = OptionsFor(p);
    p.sources = RandomSources(p, o, 3, rng);
    o.noise_nT.reset();
    Accumulate(p, o, seed, &e);
  }
  ExpectEfficient(e, 0.8, 1.25);
}

// Nothing buried: no candidate, with or without the sensors' noise.
TEST(Locate, AQuietSurveyHasNoTargets) {
  for (uint64_t seed = 40; seed < 44; ++seed) {
    std::mt19937_64 rng(seed);
    Plan p = SurveyPlan(rng);
    p.lines = 8;
    Options o = OptionsFor(p);
    const std::vector<Frame> frames = synthetic::Simulate(p, seed);
    Survey s = FindTargets(frames, o);
    EXPECT_EQ(s.candidates, 0u) << seed;
    EXPECT_TRUE(s.targets.empty()) << seed;
    o.noise_nT.reset();
    s = FindTargets(frames, o);
    EXPECT_EQ(s.candidates, 0u) << seed;
    EXPECT_TRUE(s.targets.empty()) << seed;
  }
}

// A rig carried with a constant roll and pitch: the attitude goes through the
// whole chain (bins, tensor, sensor positions) and the target is still found
// within its bound.
TEST(Locate, ATiltedRigFindsTheTargetWithinItsBound) {
  std::mt19937_64 rng(55);
  Plan p = SurveyPlan(rng);
  p.lines = 3;
  p.roll_deg = 4;
  p.pitch_deg = -3;
  const Vec3 at(p.start_enu.x() + 1.3, 30, -0.9), m(1, -0.5, -1.2);
  p.sources = {{at, m}};
  const Options o = OptionsFor(p);
  const std::vector<Frame> frames = synthetic::Simulate(p, 55);
  const Survey s = FindTargets(frames, o);
  ASSERT_EQ(s.targets.size(), 1u);
  const Background bg = RemoveBackground(frames, o);
  const Mat3 bound =
      PositionBound(Within(bg, at, o.window_m / 2), at, m, p.noise_nT, p.baseline_m);
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(std::abs(s.targets[0].position_enu(i) - at(i)), 5 * std::sqrt(bound(i, i)));
  }
  EXPECT_LT(AngleDeg(s.targets[0].moment_enu, m), 10.0);
}

TEST(Locate, RejectsATargetDeeperThanTheLimit) {
  std::mt19937_64 rng(50);
  Plan p = SurveyPlan(rng);
  p.lines = 3;
  p.sources = {{Vec3(p.start_enu.x() + p.spacing_m, 30, -1.8), Vec3(0, 4, -3)}};
  Options o = OptionsFor(p);
  const std::vector<Frame> frames = synthetic::Simulate(p, 50);
  ASSERT_EQ(FindTargets(frames, o).targets.size(), 1u);
  o.max_depth_m = 1.0;
  const Survey s = FindTargets(frames, o);
  EXPECT_TRUE(s.targets.empty());
  ASSERT_EQ(s.rejected, 1u);
  ASSERT_EQ(s.reasons.size(), 1u);
  EXPECT_NE(s.reasons[0].find("deeper than max_depth_m"), std::string::npos)
      << s.reasons[0];
}

// A 4 m string of small dipoles is not one dipole: its dipolarity is well below
// a single dipole's of the same total moment.
TEST(Locate, AnExtendedSourceIsLessDipolar) {
  std::mt19937_64 rng(60);
  Plan p = SurveyPlan(rng);
  p.lines = 4;
  const Options o = OptionsFor(p);
  const Vec3 at(p.start_enu.x() + 3, 30, -0.8), m(0.5, 1.5, -2);
  Plan single = p, string = p;
  single.sources = {{at, m}};
  for (int k = 0; k < 9; ++k) {
    string.sources.push_back({at + Vec3(-2 + 0.5 * k, 0, 0), m / 9});
  }
  const Survey a = FindTargets(synthetic::Simulate(single, 60), o);
  const Survey b = FindTargets(synthetic::Simulate(string, 60), o);
  ASSERT_EQ(a.targets.size(), 1u);
  ASSERT_GE(b.targets.size() + b.rejected, 1u);
  EXPECT_GT(a.targets[0].dipolarity, 0.95);
  for (const Target& t : b.targets)
    EXPECT_LT(t.dipolarity, a.targets[0].dipolarity - 0.1);
}

// Four targets 8 m apart along the lines, so that their windows overlap and
// they are fitted together, on a survey of `lines` lines 60 m long.
Plan NeighboursPlan(uint64_t seed, int lines) {
  std::mt19937_64 rng(seed);
  Plan p = SurveyPlan(rng);
  p.lines = lines;
  p.length_m = 60;
  std::uniform_real_distribution<double> across(0.5, 2 * (lines - 1) - 0.5),
      depth(0.4, 1.5), size(0.5, 3);
  for (double north = 18; north <= 42; north += 8) {
    p.sources.push_back(
        {Vec3(across(rng), north, -depth(rng)), size(rng) * RandomUnit(rng)});
  }
  return p;
}

std::vector<Target> Live(const std::vector<Frame>& frames, const Options& o,
                         size_t block) {
  LiveLocator live(o);
  for (size_t k = 0; k < frames.size(); k += block) {
    live.Add(
        std::span<const Frame>(frames).subspan(k, std::min(block, frames.size() - k)));
  }
  live.Finish();
  return live.targets();
}

void ExpectSame(const std::vector<Target>& a, const std::vector<Target>& b,
                const std::string& what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].id, b[i].id) << what;
    EXPECT_EQ(a[i].utc_ns, b[i].utc_ns) << what;
    for (int k = 0; k < 3; ++k) {  // bit for bit
      EXPECT_EQ(a[i].position_enu(k), b[i].position_enu(k)) << what << " target " << i;
      EXPECT_EQ(a[i].moment_enu(k), b[i].moment_enu(k)) << what;
      EXPECT_EQ(a[i].sigma_enu(k), b[i].sigma_enu(k)) << what;
    }
    EXPECT_EQ(a[i].dipolarity, b[i].dipolarity) << what;
    EXPECT_EQ(a[i].snr, b[i].snr) << what;
    EXPECT_EQ(a[i].passes, b[i].passes) << what;
    EXPECT_EQ(a[i].frames_used, b[i].frames_used) << what;
  }
}

// The same survey in blocks of 1, 7 and 50 frames and all at once: the same
// targets to the bit, and those of FindTargets, which is this engine.
TEST(Live, TheTargetsDoNotDependOnHowTheFramesComeInBlocks) {
  const Plan p = NeighboursPlan(70, 3);
  const Options o = OptionsFor(p);
  const std::vector<Frame> frames = synthetic::Simulate(p, 70);
  const std::vector<Target> whole = Live(frames, o, frames.size());
  ASSERT_EQ(whole.size(), p.sources.size());
  for (const Source& src : p.sources) {
    const Target* t = nullptr;
    for (const Target& x : whole) {
      if ((x.position_enu - src.position_enu).norm() < 0.05) t = &x;
    }
    EXPECT_TRUE(t) << "no target within 5 cm of " << src.position_enu.transpose();
    if (t) {
      EXPECT_GT(t->dipolarity, 0.9);
    }
  }
  for (size_t block : {1, 7, 50}) {
    ExpectSame(whole, Live(frames, o, block), "blocks of " + std::to_string(block));
  }
  ExpectSame(whole, FindTargets(frames, o).targets, "FindTargets");
}

// The first frame of the straight line the rig last drove before frame k, and
// that line's last frame up to k (lines have a constant heading, turns not).
std::pair<size_t, size_t> LineBefore(const std::vector<Frame>& f, size_t k) {
  auto straight = [&](size_t i) {
    return i > 0 && f[i].heading_deg == f[i - 1].heading_deg;
  };
  size_t end = k;
  while (end > 0 && !straight(end)) --end;
  size_t begin = end;
  while (begin > 0 && straight(begin)) --begin;
  return {begin, end};
}

// What a live run reported, checked as it comes: one source per id, ids in the
// order of first report, more passes in each update, and how long after the rig
// passed the target (on the line it last drove) each report came.
struct Reports {
  Reports(const Plan& plan, const std::vector<Frame>& f) : p(plan), frames(f) {}
  const Plan& p;
  const std::vector<Frame>& frames;
  std::map<int, std::vector<Target>> by_id;
  std::map<int, size_t> source_of;  // id → the nearest source
  int64_t worst_ns = 0;
  size_t count = 0;

  size_t NearestSource(const Target& t) const {
    size_t nearest = 0;
    for (size_t s = 0; s < p.sources.size(); ++s) {
      if ((t.position_enu - p.sources[s].position_enu).norm() <
          (t.position_enu - p.sources[nearest].position_enu).norm())
        nearest = s;
    }
    return nearest;
  }
  // The targets that came out at frame k (frames.size(): at Finish).
  void Take(const std::vector<Target>& out, size_t k) {
    for (const Target& t : out) {
      ++count;
      if (!by_id.count(t.id)) {
        EXPECT_EQ(t.id, static_cast<int>(by_id.size()) + 1);
      } else {
        EXPECT_EQ(source_of[t.id], NearestSource(t)) << "id " << t.id;
        EXPECT_GT(t.passes, by_id[t.id].back().passes) << "id " << t.id;
      }
      source_of[t.id] = NearestSource(t);
      by_id[t.id].push_back(t);
      if (k < frames.size()) Delay(t, k);
    }
  }
  void Delay(const Target& t, size_t k) {
    const auto [begin, end] = LineBefore(frames, k);
    size_t closest = begin;
    for (size_t i = begin; i <= end; ++i) {
      if (HorizontalDistanceOf(frames[i], t) < HorizontalDistanceOf(frames[closest], t))
        closest = i;
    }
    const int64_t delay = frames[k].utc_ns - frames[closest].utc_ns;
    worst_ns = std::max(worst_ns, delay);
    EXPECT_LE(delay, static_cast<int64_t>((10 / p.speed_mps + 1) * 1e9))
        << "id " << t.id << " reported " << delay / 1e9 << " s after the rig passed it";
  }
};

// Each target comes out within (window_m/2)/speed + 1 s of the rig passing it,
// under one id, the ids in the order of first report; each later line through
// its window updates it with one pass more.
TEST(Live, ReportsATargetHalfAWindowPastItAndUpdatesItOnLaterLines) {
  const Plan p = NeighboursPlan(71, 5);
  const Options o = OptionsFor(p);
  ASSERT_EQ(o.window_m, 20);  // Reports::Delay's window_m/2
  const std::vector<Frame> frames = synthetic::Simulate(p, 71);
  LiveLocator live(o);
  Reports r(p, frames);
  for (size_t k = 0; k < frames.size(); k += 7) {
    const size_t n = std::min<size_t>(7, frames.size() - k);
    r.Take(live.Add(std::span<const Frame>(frames).subspan(k, n)), k + n - 1);
  }
  r.Take(live.Finish(), frames.size());
  std::printf("%zu reports of %zu targets, the last at most %.2f s after passing it\n",
              r.count, r.by_id.size(), static_cast<double>(r.worst_ns) / 1e9);
  EXPECT_EQ(r.by_id.size(), p.sources.size());
  for (const auto& [id, reports] : r.by_id) {
    EXPECT_GE(reports.size(), 3u) << "id " << id << ": five lines 2 m apart";
    EXPECT_GE(reports.back().passes, 3) << "id " << id;
    const Vec3& truth = p.sources[r.source_of[id]].position_enu;
    EXPECT_LT((reports.back().position_enu - truth).norm(), 0.05) << "id " << id;
  }
}

// A stretch driven over twenty times: the engine keeps the bins of its last
// eight passes, and the target is still fitted with all of them.
TEST(Live, AStretchDrivenOverAgainAndAgainKeepsOnlyItsLastPasses) {
  std::mt19937_64 rng(72);
  Plan p = SurveyPlan(rng);
  p.lines = 20;
  p.spacing_m = 0;  // back and forth over the same line
  p.length_m = 40;
  p.sources = {{Vec3(0.8, 20, -0.9), Vec3(0.5, -0.4, -1)}};
  const Options o = OptionsFor(p);
  const std::vector<Frame> frames = synthetic::Simulate(p, 72);
  LiveLocator live(o);
  live.Add(frames);
  live.Finish();
  const Background bg = RemoveBackground(frames, o);
  ASSERT_EQ(bg.segments, p.lines);
  size_t last_eight = 0;
  for (const AnomalyFrame& f : bg.frames) last_eight += f.segment >= p.lines - 8;
  EXPECT_EQ(live.counters().bins_stored, last_eight);
  const std::vector<Target> targets = live.targets();  // a copy, not a view
  ASSERT_EQ(targets.size(), 1u);
  const Target& t = targets[0];
  EXPECT_EQ(t.passes, 8);
  EXPECT_LT((t.position_enu - p.sources[0].position_enu).norm(), 0.01);
}

}  // namespace
}  // namespace tensorcal::locate
