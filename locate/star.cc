// Stage 3: the STAR (Euler, structural index 3) position of a candidate and the
// moment that best explains the anomaly from there.
//
// A dipole's field is homogeneous of degree −3 in d = r − p, so G·d = −3·ΔB:
// each bin near a peak gives p = r + 3·G⁻¹·ΔB. G of a dipole is singular where
// the moment is perpendicular to d, but then d lies in G's range, so the
// pseudo-inverse (eigenvalues below 10⁻³ of the largest dropped) still gives d.
// The bins where μ exceeds half its peak (within window_m/8 of it) are combined
// by a μ-weighted median of each coordinate, which shrugs off the bins whose
// finite-difference tensor is poor (close to a shallow target, or near-singular
// in the noise).
#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "locate/internal.h"
#include "locate/locate.h"

namespace tensorcal::locate {
namespace detail {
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

}  // namespace

void AddStarPoints(const std::vector<const AnomalyFrame*>& around, double max_range_m,
                   StarPoints* out) {
  for (const AnomalyFrame* f : around) {
    if (const std::optional<Vec3> p = StarPoint(*f, max_range_m)) {
      out->emplace_back(*p, SourceStrength(f->dG));
    }
  }
}

std::optional<Vec3> StarPosition(const StarPoints& points) {
  if (points.empty()) return std::nullopt;
  Vec3 p;
  std::vector<std::pair<double, double>> c(points.size());
  for (int i = 0; i < 3; ++i) {
    for (size_t k = 0; k < points.size(); ++k)
      c[k] = {points[k].first(i), points[k].second};
    p(i) = WeightedMedian(c);
  }
  return p;
}

// Least squares of (m, background) for the sensors' anomaly vectors with the
// dipole at p: B is linear in both.
std::optional<Vec3> MomentAt(const std::vector<const AnomalyFrame*>& used, const Vec3& p,
                             double baseline_m) {
  Eigen::Matrix<double, 6, 6> n = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> rhs = Eigen::Matrix<double, 6, 1>::Zero();
  Eigen::Matrix<double, 3, 6> a;
  for (const AnomalyFrame* f : used) {
    const std::array<Vec3, 4> r = SensorPositions(*f, baseline_m);
    const double w = 1.0 / (f->noise_scale * f->noise_scale);
    for (int s = 0; s < 4; ++s) {
      const Vec3 d = r[s] - p;
      const double d2 = d.squaredNorm(), inv3 = 1.0 / (d2 * std::sqrt(d2));
      a.leftCols<3>() =
          kDipoleNt * (3.0 * inv3 / d2 * d * d.transpose() - inv3 * Mat3::Identity());
      a.rightCols<3>().setIdentity();
      n += w * a.transpose() * a;
      rhs += w * a.transpose() * f->db[s];
    }
  }
  const Eigen::LDLT<Eigen::Matrix<double, 6, 6>> ldlt(n);
  if (ldlt.info() != Eigen::Success || !(ldlt.rcond() > 1e-12)) return std::nullopt;
  const Eigen::Matrix<double, 6, 1> x = ldlt.solve(rhs);
  if (!x.allFinite()) return std::nullopt;
  return Vec3(x.head<3>());
}

}  // namespace detail

namespace {

// The bins around peak k (same pass, within window_m/8) where μ exceeds half
// the peak's: the same bins the detector takes (detect.cc).
std::vector<const AnomalyFrame*> AroundPeak(const Background& bg, size_t k,
                                            const Options& o) {
  const auto& f = bg.frames;
  const double reach = std::max(o.window_m / 8, o.min_separation_m);
  const double half = SourceStrength(f[k].dG) / 2;
  std::vector<const AnomalyFrame*> out{&f[k]};
  for (size_t j = k; j > 0 && f[j - 1].segment == f[k].segment &&
                     SourceStrength(f[j - 1].dG) > half &&
                     f[k].along_m - f[j - 1].along_m <= reach;) {
    out.push_back(&f[--j]);
  }
  for (size_t j = k + 1;
       j < f.size() && f[j].segment == f[k].segment && SourceStrength(f[j].dG) > half &&
       f[j].along_m - f[k].along_m <= reach;
       ++j) {
    out.push_back(&f[j]);
  }
  return out;
}

}  // namespace

FirstGuess FirstEstimate(const Background& bg, const Candidate& c, const Options& o) {
  FirstGuess g;
  if (c.frame >= bg.frames.size()) return g;
  const std::vector<size_t> peaks =
      c.peaks.empty() ? std::vector<size_t>{c.frame} : c.peaks;
  detail::StarPoints points;
  std::vector<const AnomalyFrame*> used;
  for (size_t k : peaks) {
    if (k >= bg.frames.size()) continue;
    const std::vector<const AnomalyFrame*> around = AroundPeak(bg, k, o);
    detail::AddStarPoints(around, o.window_m / 2, &points);
    used.insert(used.end(), around.begin(), around.end());
  }
  const std::optional<Vec3> p = detail::StarPosition(points);
  if (!p) return g;
  g.position_enu = *p;
  const std::optional<Vec3> m = detail::MomentAt(used, g.position_enu, o.baseline_m);
  if (!m) return g;
  g.moment_enu = *m;
  g.ok = true;
  return g;
}

}  // namespace tensorcal::locate
