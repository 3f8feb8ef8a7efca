// Stage 4: one dipole plus a constant ENU background fitted (Ceres, analytic
// Jacobians) to the four sensors' anomaly vectors of every bin within window_m/2
// of the first estimate, from every pass there.
//
// Weights 1/(σ_n·noise_scale) make the cost the negative log-likelihood of white
// noise, so the covariance is the inverse Fisher information at the solution.
// Without the sensors' σ, a first fit with unit weights gives residuals whose
// per-sensor 1.4826·median|r| (robust: bins far from the target, most of the
// window, are pure noise even if the source is not a dipole) weights the next.
//
// Stage 1's background, blind to the target, follows a little of its slow 1/r³
// tails (more the deeper the target), which a fit with a constant background
// reads as a shallower source. So after each fit the background of the passes
// around the window is estimated again from the measured vectors less the
// fitted dipole, and the fit repeated, until the position moves by less than a
// quarter of its σ.
//
// Dipolarity: with E0 the weighted residual energy of the background alone (its
// best constant) and E1 that of the fit, and their noise expectations ν0 = N − 3,
// ν1 = N − 9 (N values), the signal energy is E0 − ν0 and the part a dipole
// leaves unexplained E1 − ν1: dipolarity = 1 − (E1 − ν1)/(E0 − ν0), clamped 0..1.
#include <ceres/ceres.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <set>

#include "calib/ceres_util.h"
#include "locate/internal.h"
#include "locate/locate.h"

namespace tensorcal::locate {
namespace {

class FrameCost final : public ceres::SizedCostFunction<12, 3, 3, 3> {
 public:
  FrameCost(const AnomalyFrame* f, double baseline_m, const std::array<double, 4>& noise)
      : f_(f), baseline_m_(baseline_m) {
    for (int n = 0; n < 4; ++n) w_[n] = 1.0 / (noise[n] * f->noise_scale);
  }
  bool Evaluate(double const* const* x, double* res, double** jac) const override {
    const Vec3 p(x[0]), m(x[1]), c(x[2]);
    detail::Vec12 b;
    detail::Mat12x6 j;
    detail::DipoleFrame(*f_, baseline_m_, p, m, &b, jac ? &j : nullptr);
    for (int n = 0; n < 4; ++n) {
      for (int i = 0; i < 3; ++i) {
        const int row = 3 * n + i;
        res[row] = w_[n] * (b(row) + c(i) - f_->db[n](i));
        if (!jac) continue;
        for (int k = 0; k < 3; ++k) {
          if (jac[0]) jac[0][3 * row + k] = w_[n] * j(row, k);
          if (jac[1]) jac[1][3 * row + k] = w_[n] * j(row, 3 + k);
          if (jac[2]) jac[2][3 * row + k] = k == i ? w_[n] : 0.0;
        }
      }
    }
    return b.allFinite();
  }

 private:
  const AnomalyFrame* f_;
  double baseline_m_;
  std::array<double, 4> w_;
};

struct Solution {
  Vec3 p, m, c = Vec3::Zero();
  ceres::Solver::Summary summary;
};

constexpr int kMaxRebaseRounds = 10;

Solution Solve(const std::vector<const AnomalyFrame*>& frames, Solution seed,
               const std::array<double, 4>& noise, const Options& o) {
  ceres::Problem problem;
  // The dipole stays below the lowest sensor, off the field's pole.
  double top = std::numeric_limits<double>::infinity();
  for (const AnomalyFrame* f : frames) {
    problem.AddResidualBlock(new FrameCost(f, o.baseline_m, noise), nullptr,
                             seed.p.data(), seed.m.data(), seed.c.data());
    top = std::min(top, f->centre_enu.z());
  }
  problem.SetParameterUpperBound(seed.p.data(), 2, top - 0.05);
  seed.p.z() = std::min(seed.p.z(), top - 0.1);
  ceres::Solver::Options so = calib::detail::LmOptions(200);
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-10;
  so.gradient_tolerance = 1e-12;
  ceres::Solve(so, &problem, &seed.summary);
  return seed;
}

std::vector<const AnomalyFrame*> InWindow(const Background& bg, const Vec3& centre,
                                          const Options& o) {
  std::vector<const AnomalyFrame*> in;
  for (const AnomalyFrame& f : bg.frames) {
    if (detail::HorizontalDistance(f.centre_enu, centre) <= o.window_m / 2)
      in.push_back(&f);
  }
  return in;
}

// Per-sensor robust σ of the residuals, relative to noise_scale.
std::array<double, 4> NoiseFromResiduals(const std::vector<const AnomalyFrame*>& frames,
                                         const Solution& s, const Options& o) {
  std::array<std::vector<double>, 4> r;
  detail::Vec12 b;
  for (const AnomalyFrame* f : frames) {
    detail::DipoleFrame(*f, o.baseline_m, s.p, s.m, &b, nullptr);
    for (int n = 0; n < 4; ++n) {
      for (int i = 0; i < 3; ++i) {
        r[n].push_back(std::abs(b(3 * n + i) + s.c(i) - f->db[n](i)) / f->noise_scale);
      }
    }
  }
  std::array<double, 4> sigma;
  for (int n = 0; n < 4; ++n) sigma[n] = 1.4826 * detail::Median(r[n]);
  return sigma;
}

double Dipolarity(const std::vector<const AnomalyFrame*>& frames, double fit_cost,
                  const std::array<double, 4>& noise) {
  Vec3 sum = Vec3::Zero();
  double wsum = 0;
  for (const AnomalyFrame* f : frames) {
    for (int n = 0; n < 4; ++n) {
      const double w2 = 1.0 / std::pow(noise[n] * f->noise_scale, 2);
      sum += w2 * f->db[n];
      wsum += w2;
    }
  }
  const Vec3 c0 = sum / wsum;
  double e0 = 0;
  for (const AnomalyFrame* f : frames) {
    for (int n = 0; n < 4; ++n) {
      e0 += (f->db[n] - c0).squaredNorm() / std::pow(noise[n] * f->noise_scale, 2);
    }
  }
  const double values = 12.0 * static_cast<double>(frames.size());
  const double signal = e0 - (values - 3), unexplained = 2 * fit_cost - (values - 9);
  if (!(signal > 0)) return 0;
  return std::clamp(1 - unexplained / signal, 0.0, 1.0);
}

std::string Fmt(const char* format, double v) {
  char buf[160];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Why the fit is not a target, or "" when it is.
std::string Rejection(const Solution& s, const FirstGuess& g, const Options& o) {
  if (s.summary.termination_type != ceres::CONVERGENCE) {
    return "the fit did not converge: " + s.summary.message;
  }
  const double depth = -s.p.z();
  if (depth < 0) return Fmt("the fitted dipole is above the ground (%.2f m up)", -depth);
  if (depth > o.max_depth_m) {
    return Fmt("the fitted dipole is deeper than max_depth_m (%.2f m)", depth);
  }
  const double off = detail::HorizontalDistance(s.p, g.position_enu);
  if (off > o.window_m / 2) {
    return Fmt(
        "the fitted dipole is outside the fit window (%.2f m from the first "
        "estimate)",
        off);
  }
  return "";
}

// The frame of closest horizontal approach to p.
const AnomalyFrame* Closest(const std::vector<const AnomalyFrame*>& frames,
                            const Vec3& p) {
  return *std::min_element(frames.begin(), frames.end(), [&](auto* a, auto* b) {
    return detail::HorizontalDistance(a->centre_enu, p) <
           detail::HorizontalDistance(b->centre_enu, p);
  });
}

// ‖ΔG‖_F of the fitted dipole as the rig would measure it at the closest
// approach, over 3·σ_G of one frame (‖ΔG‖_F of pure noise is about 3·σ_G): a
// property of the target and the rig, not of the binning.
double Snr(const AnomalyFrame& f, const Solution& s, const std::array<double, 4>& noise,
           const Options& o) {
  const std::array<Vec3, 4> r = detail::SensorPositions(f, o.baseline_m);
  std::array<Vec3, 4> b;
  for (int n = 0; n < 4; ++n) b[n] = DipoleField(r[n], s.p, s.m);
  const Mat3 g = detail::TensorEnu(b, f.platform_to_enu, o.baseline_m);
  return g.norm() / (3 * TensorNoise(noise, o.baseline_m));
}

// The passes with bins in the fit window, each copied with its background
// re-estimated from the measured vectors less the dipole: stage 1's running
// background follows a little of a target's slow 1/r³ tails, which a fit with a
// constant background would read as a shallower source; without the dipole in
// them, the background has nothing of the target to follow.
struct Rebased {
  std::vector<std::vector<AnomalyFrame>> passes;
  std::vector<const AnomalyFrame*> frames;  // those in the window, into passes
};

// Copies the part of each pass that the fit window's background depends on: the
// bins within window_m/2 of the window, which is where the running background of
// the window's bins draws its blocks from.
void CopyNearPasses(const Background& bg, const Vec3& centre, const Options& o,
                    Rebased* r) {
  r->passes.clear();
  for (size_t a = 0; a < bg.frames.size();) {
    size_t e = a, lo = bg.frames.size(), hi = 0;
    bool near = false;
    while (e < bg.frames.size() && bg.frames[e].segment == bg.frames[a].segment) {
      const double d = detail::HorizontalDistance(bg.frames[e].centre_enu, centre);
      near |= d <= o.window_m / 2;
      if (d <= o.window_m + 1) lo = std::min(lo, e), hi = std::max(hi, e + 1);
      ++e;
    }
    if (near) {
      r->passes.emplace_back(bg.frames.begin() + static_cast<std::ptrdiff_t>(lo),
                             bg.frames.begin() + static_cast<std::ptrdiff_t>(hi));
    }
    a = e;
  }
}

void Rebase(const Background& bg, const Vec3& centre, const Solution& s, const Options& o,
            Rebased* r) {
  CopyNearPasses(bg, centre, o, r);
  r->frames.clear();
  detail::Vec12 b;
  for (std::vector<AnomalyFrame>& pass : r->passes) {
    for (AnomalyFrame& f : pass) {
      detail::DipoleFrame(f, o.baseline_m, s.p, s.m, &b, nullptr);
      for (int n = 0; n < 4; ++n) f.db[n] += f.background[n] - b.segment<3>(3 * n);
    }
    detail::RemovePassBackground(pass, o);
    for (AnomalyFrame& f : pass) {
      detail::DipoleFrame(f, o.baseline_m, s.p, s.m, &b, nullptr);
      for (int n = 0; n < 4; ++n) f.db[n] += b.segment<3>(3 * n);
      if (detail::HorizontalDistance(f.centre_enu, centre) <= o.window_m / 2) {
        r->frames.push_back(&f);
      }
    }
  }
}

struct Fitted {
  Solution s;
  std::array<double, 4> noise;
  Rebased rebased;
  std::vector<const AnomalyFrame*> frames;
};

// Whether a rebased fit moved the dipole by less than a quarter of its σ: the
// rebasing converges geometrically (each round leaves a fifth or so of the
// last step), slowest for deep targets' broad anomalies.
bool Settled(const Fitted& fit, const Vec3& before, const Options& o) {
  const std::optional<detail::Mat9> cov = detail::InverseFisher(
      detail::Fisher(fit.frames, fit.s.p, fit.s.m, fit.noise, o.baseline_m));
  if (!cov) return true;
  const double sigma = cov->diagonal().head<3>().cwiseSqrt().minCoeff();
  return (fit.s.p - before).norm() < 0.25 * sigma;
}

// Fit, then background re-estimated without the dipole and fit again until the
// position settles; without the sensors' noise, its estimate from the residuals
// weights each next fit.
std::string Fit(const Background& bg, const FirstGuess& g, const Options& o,
                Fitted* fit) {
  fit->frames = InWindow(bg, g.position_enu, o);
  if (fit->frames.size() < 10) return "too few frames in the fit window";
  Solution& s = fit->s;
  s.p = g.position_enu;
  s.m = g.moment_enu;
  if (!s.m.allFinite() || s.m.isZero(0)) s.m = Vec3(0, 0, -1);
  fit->noise = o.noise_nT.value_or(std::array<double, 4>{1, 1, 1, 1});
  for (int round = 0; round <= kMaxRebaseRounds; ++round) {
    const Vec3 before = s.p;
    if (round > 0) {
      Rebase(bg, g.position_enu, s, o, &fit->rebased);
      fit->frames = fit->rebased.frames;
    }
    s = Solve(fit->frames, s, fit->noise, o);
    if (s.summary.termination_type != ceres::CONVERGENCE) return "";
    if (!o.noise_nT) {
      fit->noise = NoiseFromResiduals(fit->frames, s, o);
      if (!(*std::min_element(fit->noise.begin(), fit->noise.end()) > 0)) {
        return "the residuals give no noise estimate";
      }
    }
    if (round > 0 && Settled(*fit, before, o)) break;
  }
  return "";
}

}  // namespace

FitResult FitDipole(const Background& bg, const Candidate& c, const FirstGuess& g,
                    const Options& o) {
  FitResult out;
  if (!g.ok) return {std::nullopt, "no first estimate (STAR found no position)"};
  Fitted fit;
  if (std::string why = Fit(bg, g, o, &fit); !why.empty()) return {std::nullopt, why};
  const Solution& s = fit.s;
  if (std::string why = Rejection(s, g, o); !why.empty()) return {std::nullopt, why};
  const std::optional<detail::Mat9> cov = detail::InverseFisher(
      detail::Fisher(fit.frames, s.p, s.m, fit.noise, o.baseline_m));
  if (!cov) return {std::nullopt, "the fit's covariance is singular"};
  Target t;
  const AnomalyFrame* closest = Closest(fit.frames, s.p);
  t.utc_ns = closest->utc_ns;
  t.position_enu = s.p;
  t.moment_enu = s.m;
  t.sigma_enu = cov->diagonal().head<3>().cwiseSqrt();
  t.sigma_moment = cov->diagonal().segment<3>(3).cwiseSqrt();
  t.first_guess_enu = g.position_enu;
  t.snr = Snr(*closest, s, fit.noise, o);
  t.dipolarity = Dipolarity(fit.frames, s.summary.final_cost, fit.noise);
  t.frames_used = fit.frames.size();
  std::set<int> passes;
  if (c.frame < bg.frames.size()) passes.insert(bg.frames[c.frame].segment);
  for (size_t k : c.peaks) {
    if (k < bg.frames.size()) passes.insert(bg.frames[k].segment);
  }
  t.passes = static_cast<int>(passes.size());
  out.target = t;
  return out;
}

}  // namespace tensorcal::locate
