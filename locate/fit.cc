// Stage 4: the dipoles of a window fitted jointly (joint.h) to the four sensors'
// measured vectors of every bin within window_m/2 of the target's estimate, from
// every pass there; each pass's background is a line per sensor axis along the
// track, estimated with every dipole of the window taken off. Stage 1's running
// background, blind to the targets, follows a little of their slow 1/r³ tails
// and reads a neighbour's skirt as background; a line fitted together with all
// of them does neither, and a window that reaches a line's end needs nothing
// from beyond it.
//
// Weights 1/(σ_n·noise_scale) make the cost the negative log-likelihood of white
// noise, so the covariance is the inverse Fisher information at the solution.
// Without the sensors' σ, a first fit with unit weights gives residuals whose
// per-sensor 1.4826·median|r| (robust: most of the window is pure noise even if
// a source is not a dipole) weights the next.
//
// Bins far from every dipole carry the background, and little else: runs of them
// are averaged into one (as long as a tenth of their distance from the nearest
// dipole), which the two-point rule of the model still integrates exactly to the
// third derivative, so a fit costs what the bins near the dipoles cost.
//
// Dipolarity: with E0 the weighted residual energy of the backgrounds alone and
// E1 that with the target's dipole too, the fields of the neighbours resolved
// from it taken off both, and their noise expectations ν0 = N − nb and
// ν1 = N − nb − 6K (N values, nb background unknowns, K dipoles taken off), the
// target's signal energy is E0 − ν0 and the part its dipole leaves unexplained
// E1 − ν1: dipolarity = 1 − (E1 − ν1)/(E0 − ν0), clamped 0..1.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "locate/fit_window.h"
#include "locate/joint.h"

namespace tensorcal::locate {
namespace detail {
namespace {

// A run of bins is averaged into one while it is at most this fraction of its
// distance from the nearest dipole long.
constexpr double kCondense = 0.1;
constexpr int kCondenseRounds = 3;

double Nearest(const FitBin& b, const std::vector<Source>& src) {
  double d = std::numeric_limits<double>::infinity();
  for (const Source& s : src) d = std::min(d, (b.centre_enu - s.p).norm());
  return d;
}

FitBin Average(const std::vector<FitBin>& bins, size_t i, size_t j) {
  if (j == i + 1) return bins[i];
  FitBin a = bins[i];
  double n = 0, along = 0, dt = 0;
  Vec3 c = Vec3::Zero();
  std::array<Vec3, 4> b = Zeros4();
  for (size_t k = i; k < j; ++k) {
    const double w = static_cast<double>(bins[k].count);
    n += w;
    along += w * bins[k].along_m;
    dt += w * static_cast<double>(bins[k].utc_ns - bins[i].utc_ns);
    c += w * bins[k].centre_enu;
    for (int s = 0; s < 4; ++s) b[s] += w * bins[k].b[s];
  }
  a.count = static_cast<size_t>(n);
  a.along_m = along / n;
  a.utc_ns = bins[i].utc_ns + static_cast<int64_t>(std::llround(dt / n));
  a.centre_enu = c / n;
  for (int s = 0; s < 4; ++s) a.b[s] = b[s] / n;
  // The frames' RMS offset from the new centre, along the track.
  double var = 0;
  for (size_t k = i; k < j; ++k) {
    var += static_cast<double>(bins[k].count) *
           (bins[k].spread_enu.squaredNorm() +
            (bins[k].centre_enu - a.centre_enu).squaredNorm());
  }
  const Vec3 dir = (bins[j - 1].centre_enu - bins[i].centre_enu).normalized();
  a.spread_enu = dir * std::sqrt(var / n);
  return a;
}

// The window's bins with runs far from every dipole averaged; *ends: where each
// run ended (to tell whether another set of positions condenses alike).
std::vector<FitBin> Condense(const std::vector<FitBin>& bins,
                             const std::vector<Source>& src, const Options& o,
                             std::vector<size_t>* ends) {
  std::vector<FitBin> out;
  ends->clear();
  for (size_t i = 0; i < bins.size();) {
    double reach = kCondense * Nearest(bins[i], src);
    size_t j = i + 1;
    for (; j < bins.size(); ++j) {
      const FitBin& b = bins[j];
      if (b.segment != bins[i].segment || b.seq != bins[j - 1].seq + 1 ||
          (b.platform_to_enu - bins[i].platform_to_enu).norm() > 0.01)
        break;
      reach = std::min(reach, kCondense * Nearest(b, src));
      if (std::abs(b.along_m - bins[i].along_m) + o.bin_m > reach) break;
    }
    out.push_back(Average(bins, i, j));
    ends->push_back(j);
    i = j;
  }
  return out;
}

std::string Fmt(const char* format, double v) {
  char buf[160];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// Why the target's fit is not a target, or "" when it is.
std::string Rejection(const Source& s, const Vec3& centre, const Options& o) {
  const double depth = -s.p.z();
  if (depth < 0) return Fmt("the fitted dipole is above the ground (%.2f m up)", -depth);
  if (depth > o.max_depth_m) {
    return Fmt("the fitted dipole is deeper than max_depth_m (%.2f m)", depth);
  }
  const double off = HorizontalDistance(s.p, centre);
  if (off > o.window_m / 2) {
    return Fmt(
        "the fitted dipole is outside the fit window (%.2f m from the first "
        "estimate)",
        off);
  }
  return "";
}

// ‖ΔG‖_F of the fitted dipole as the rig would measure it at the closest
// approach, over 3·σ_G of one frame (‖ΔG‖_F of pure noise is about 3·σ_G): a
// property of the target and the rig, not of the binning.
double Snr(const FitBin& f, const Source& s, const std::array<double, 4>& noise,
           const Options& o) {
  const std::array<Vec3, 4> r =
      SensorPositions(f.centre_enu, f.platform_to_enu, o.baseline_m);
  std::array<Vec3, 4> b;
  for (int n = 0; n < 4; ++n) b[n] = DipoleField(r[n], s.p, s.m);
  const Mat3 g = TensorEnu(b, f.platform_to_enu, o.baseline_m);
  return g.norm() / (3 * TensorNoise(noise, o.baseline_m));
}

// Whether two dipoles' anomalies are apart: farther apart horizontally than the
// sum of their ranges below the sensors (an anomaly's half-width).
bool Resolved(const Source& a, const Source& b, double top_m) {
  return HorizontalDistance(a.p, b.p) > (top_m - a.p.z()) + (top_m - b.p.z());
}

// The share of the target's anomaly that its dipole explains, the fields of the
// neighbours resolved from it taken off; a neighbour too close to tell apart is
// part of the anomaly one dipole has to explain (a pipe fitted as a chain of
// dipoles is not dipolar).
double Dipolarity(const FitData& d, const JointSolution& sol,
                  const std::array<double, 4>& noise) {
  std::vector<Source> others;
  for (size_t k = 1; k < sol.src.size(); ++k) {
    if (Resolved(sol.src[0], sol.src[k], d.top_m)) others.push_back(sol.src[k]);
  }
  const double values = 12.0 * static_cast<double>(d.bins.size());
  const double nb = 24.0 * d.passes, k = static_cast<double>(others.size() + 1);
  const double e0 = BackgroundOnlyChi2(d, others, noise);
  others.push_back(sol.src[0]);
  const double e1 =
      others.size() == sol.src.size() ? sol.chi2 : BackgroundOnlyChi2(d, others, noise);
  const double signal = e0 - (values - nb), unexplained = e1 - (values - nb - 6 * k);
  if (!(signal > 0)) return 0;
  return std::clamp(1 - unexplained / signal, 0.0, 1.0);
}

struct Solved {
  FitData data;
  JointSolution sol;
  JointSetup setup;
};

// The joint solution, condensed about the seeds and again about the solution
// until the condensing no longer changes; the noise from the residuals first
// when it is not given.
std::string Solve(const std::vector<FitBin>& bins, const std::vector<Source>& seeds,
                  const Options& o, Solved* out) {
  JointSetup& setup = out->setup;
  setup.noise = o.noise_nT.value_or(std::array<double, 4>{1, 1, 1, 1});
  for (size_t k = 0; k < seeds.size(); ++k) {
    setup.anchor.push_back(seeds[k].p);
    setup.leash_m.push_back(k == 0 ? std::numeric_limits<double>::infinity()
                                   : o.window_m / 4);
  }
  std::vector<Source> src = seeds;
  std::vector<size_t> ends, again;
  for (int round = 0; round < kCondenseRounds; ++round) {
    out->data = MakeFitData(Condense(bins, src, o, &ends), o.baseline_m);
    out->sol = SolveJoint(out->data, src, setup);
    if (!out->sol.converged) return "the fit did not converge";
    if (!o.noise_nT && round == 0) {
      // From every bin: the averaged ones have fewer residuals than unknowns.
      setup.noise = NoiseFromResiduals(MakeFitData(bins, o.baseline_m), out->sol.src);
      if (!(*std::min_element(setup.noise.begin(), setup.noise.end()) > 0))
        return "the residuals give no noise estimate";
      out->sol = SolveJoint(out->data, out->sol.src, setup);
      if (!out->sol.converged) return "the fit did not converge";
    }
    src = out->sol.src;
    Condense(bins, src, o, &again);
    if (again == ends) break;
  }
  return "";
}

}  // namespace

WindowFit FitWindow(const std::vector<FitBin>& bins, const std::vector<Source>& seeds,
                    const Vec3& centre, const Vec3& first_guess, const Options& o) {
  WindowFit w;
  if (bins.size() < 10) {
    w.result.rejected = "too few frames in the fit window";
    return w;
  }
  Solved s;
  if (std::string why = Solve(bins, seeds, o, &s); !why.empty()) {
    w.result.rejected = why;
    return w;
  }
  const Source& t0 = s.sol.src[0];
  if (std::string why = Rejection(t0, centre, o); !why.empty()) {
    w.result.rejected = why;
    return w;
  }
  const auto cov = TargetCovariance(s.data, s.sol.src, s.setup.noise);
  if (!cov) {
    w.result.rejected = "the fit's covariance is singular";
    return w;
  }
  Target t;
  const FitBin& closest =
      *std::min_element(bins.begin(), bins.end(), [&](auto& a, auto& b) {
        return HorizontalDistance(a.centre_enu, t0.p) <
               HorizontalDistance(b.centre_enu, t0.p);
      });
  t.utc_ns = closest.utc_ns;
  t.position_enu = t0.p;
  t.moment_enu = t0.m;
  t.sigma_enu = cov->diagonal().head<3>().cwiseSqrt();
  t.sigma_moment = cov->diagonal().segment<3>(3).cwiseSqrt();
  t.first_guess_enu = first_guess;
  t.snr = Snr(closest, t0, s.setup.noise, o);
  t.dipolarity = Dipolarity(s.data, s.sol, s.setup.noise);
  t.frames_used = bins.size();
  t.passes = s.data.passes;
  w.result.target = t;
  w.fitted = s.sol.src;
  return w;
}

}  // namespace detail

FitResult FitDipole(const Background& bg, const Candidate&, const FirstGuess& g,
                    const Options& o) {
  if (!g.ok) return {std::nullopt, "no first estimate (STAR found no position)"};
  std::vector<detail::FitBin> bins;
  for (size_t k = 0; k < bg.frames.size(); ++k) {
    if (detail::HorizontalDistance(bg.frames[k].centre_enu, g.position_enu) <=
        o.window_m / 2)
      bins.push_back(detail::ToFitBin(bg.frames[k], k));
  }
  detail::WindowFit w = detail::FitWindow(bins, {{g.position_enu, g.moment_enu}},
                                          g.position_enu, g.position_enu, o);
  return w.result;
}

}  // namespace tensorcal::locate
