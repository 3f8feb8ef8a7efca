// Stage 3: the STAR (Euler, structural index 3) position of a candidate and the
// moment that best explains the anomaly from there.
//
// A dipole's field is homogeneous of degree −3 in d = r − p, so G·d = −3·ΔB:
// each bin near a peak gives p = r + 3·G⁻¹·ΔB. G of a dipole is singular where
// the moment is perpendicular to d, but then d lies in G's range, so the
// pseudo-inverse (eigenvalues below 10⁻³ of the largest dropped) still gives d.
// The bins where μ exceeds half its peak are combined by a μ-weighted median of
// each coordinate, which shrugs off the bins whose finite-difference tensor is
// poor (close to a shallow target, or near-singular in the noise).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "locate/internal.h"
#include "locate/locate.h"

namespace tensorcal::locate {
namespace {

std::optional<Vec3> StarPoint(const AnomalyFrame& f, double max_range_m) {
  Eigen::SelfAdjointEigenSolver<Mat3> es;
  es.computeDirect(f.dG);
  const Vec3& l = es.eigenvalues();
  const double big = l.cwiseAbs().maxCoeff();
  if (!(big > 0)) return std::nullopt;
  Vec3 u = es.eigenvectors().transpose() * f.dB;
  for (int i = 0; i < 3; ++i) u(i) = std::abs(l(i)) > 1e-3 * big ? u(i) / l(i) : 0.0;
  const Vec3 d = -3.0 * es.eigenvectors() * u;
  if (!(d.norm() < max_range_m)) return std::nullopt;
  return f.centre_enu - d;
}

// The bins around peak k (same pass) where μ exceeds half the peak's.
std::pair<size_t, size_t> AroundPeak(const Background& bg, size_t k) {
  const auto& f = bg.frames;
  const double half = SourceStrength(f[k].dG) / 2;
  size_t lo = k, hi = k + 1;
  while (lo > 0 && f[lo - 1].segment == f[k].segment &&
         SourceStrength(f[lo - 1].dG) > half) {
    --lo;
  }
  while (hi < f.size() && f[hi].segment == f[k].segment &&
         SourceStrength(f[hi].dG) > half) {
    ++hi;
  }
  return {lo, hi};
}

// Least squares of (m, background) for the sensors' anomaly vectors with the
// dipole at p: B is linear in both.
std::optional<Vec3> MomentAt(const Background& bg, const std::vector<size_t>& used,
                             const Vec3& p, const Options& o) {
  Eigen::Matrix<double, 6, 6> n = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 3, 6> a;
  for (size_t k : used) {
    const AnomalyFrame& f = bg.frames[k];
    const std::array<Vec3, 4> r = detail::SensorPositions(f, o.baseline_m);
    const double w = 1.0 / (f.noise_scale * f.noise_scale);
    for (int s = 0; s < 4; ++s) {
      const Vec3 d = r[s] - p;
      const double d2 = d.squaredNorm(), inv3 = 1.0 / (d2 * std::sqrt(d2));
      a.leftCols<3>() =
          kDipoleNt * (3.0 * inv3 / d2 * d * d.transpose() - inv3 * Mat3::Identity());
      a.rightCols<3>().setIdentity();
      n += w * a.transpose() * a;
      rhs += w * a.transpose() * f.db[s];
    }
  }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(n);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) return std::nullopt;
  const Eigen::Matrix<double, 6, 1> x = ldlt.solve(rhs);
  if (!x.allFinite()) return std::nullopt;
  return Vec3(x.head<3>());
}

}  // namespace

FirstGuess FirstEstimate(const Background& bg, const Candidate& c, const Options& o) {
  FirstGuess g;
  if (c.frame >= bg.frames.size()) return g;
  const std::vector<size_t> peaks =
      c.peaks.empty() ? std::vector<size_t>{c.frame} : c.peaks;
  std::array<std::vector<std::pair<double, double>>, 3> coords;
  std::vector<size_t> used;
  for (size_t k : peaks) {
    if (k >= bg.frames.size()) continue;
    const auto [lo, hi] = AroundPeak(bg, k);
    for (size_t j = lo; j < hi; ++j) {
      used.push_back(j);
      const std::optional<Vec3> p = StarPoint(bg.frames[j], o.window_m / 2);
      if (!p) continue;
      const double w = SourceStrength(bg.frames[j].dG);
      for (int i = 0; i < 3; ++i) coords[i].emplace_back((*p)(i), w);
    }
  }
  if (coords[0].empty()) return g;
  for (int i = 0; i < 3; ++i) g.position_enu(i) = detail::WeightedMedian(coords[i]);
  const std::optional<Vec3> m = MomentAt(bg, used, g.position_enu, o);
  if (!m) return g;
  g.moment_enu = *m;
  g.ok = true;
  return g;
}

}  // namespace tensorcal::locate
