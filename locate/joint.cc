// The joint fit of joint.h: Levenberg–Marquardt over the dipoles' positions and
// moments with the per-pass line backgrounds eliminated at every step.
//
// Residual of bin i, sensor n, axis j in pass q: w·(Σ_k B_k + a + b·s − y) with
// w = 1/(σ_n·noise_scale). The background of a channel (q, n, j) touches only
// its own residuals, so its normal block is 2×2, and the step for the 6K dipole
// unknowns is that of the Schur complement S = D − Σ C·B⁻¹·Cᵀ. The covariance of
// the dipoles is S⁻¹ at the solution: the backgrounds' uncertainty is in it.
#include "locate/joint.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

namespace tensorcal::locate::detail {
namespace {

constexpr int kMaxIterations = 100;
// Converged when an accepted step lowers χ² by less than this fraction of it, or
// moves no dipole by more than kStepM.
constexpr double kRelativeChi2 = 1e-12;
constexpr double kStepM = 1e-8;
// The smallest depth below the lowest sensor a dipole may take, m.
constexpr double kBelowTopM = 0.05;

struct Normal {
  Eigen::MatrixXd D, C;  // 6K × 6K; 6K × 2 per channel
  Eigen::VectorXd gd, gb;
  std::vector<Eigen::Matrix2d> B;
  double chi2 = 0;
};

// One bin's weighted Jacobian of source k into jw (rows weighted by w), and its
// share of the coupling to the bin's 24 background unknowns, at rows `at` of Ct
// (Cᵀ: the column of one dipole unknown is contiguous in its channels).
void AddJacobian(const Mat12x6& j, int k, const std::array<double, 12>& w, double s,
                 int at, Eigen::MatrixXd* jw, Eigen::MatrixXd* ct) {
  for (int c = 0; c < 6; ++c) {
    const int col = 6 * k + c;
    double* dst = &(*ct)(at, col);
    for (int row = 0; row < 12; ++row) {
      const double v = j(row, c) * w[row];
      (*jw)(row, col) = v;
      dst[2 * row] += w[row] * v;
      dst[2 * row + 1] += (w[row] * s) * v;
    }
  }
}

// The normal equations (or, without jacobian, χ² and the background blocks).
void Accumulate(const FitData& d, const std::vector<Source>& src,
                const Eigen::VectorXd& bg, const std::array<double, 4>& noise,
                bool jacobian, Normal* n) {
  const int k6 = 6 * static_cast<int>(src.size());
  const int channels = 12 * d.passes;
  n->chi2 = 0;
  n->B.assign(channels, Eigen::Matrix2d::Zero());
  n->gb.setZero(2 * channels);
  Eigen::MatrixXd ct;
  if (jacobian) {
    n->D.setZero(k6, k6);
    ct.setZero(2 * channels, k6);
    n->gd.setZero(k6);
  }
  Eigen::MatrixXd jw(12, k6);
  Eigen::VectorXd rw(12);
  Vec12 b, model;
  Mat12x6 j;
  std::array<double, 12> w;
  for (size_t i = 0; i < d.bins.size(); ++i) {
    const FitBin& f = d.bins[i];
    const double s = d.s[i], ns = f.noise_scale();
    for (int row = 0; row < 12; ++row) w[row] = 1.0 / (noise[row / 3] * ns);
    model.setZero();
    for (size_t k = 0; k < src.size(); ++k) {
      DipoleFrame(d.at[i], f.spread_enu, src[k].p, src[k].m, &b, jacobian ? &j : nullptr);
      model += b;
      if (jacobian) AddJacobian(j, static_cast<int>(k), w, s, 24 * d.pass[i], &jw, &ct);
    }
    for (int row = 0; row < 12; ++row) {
      const int ch = 12 * d.pass[i] + row;
      const double w2 = w[row] * w[row];
      const double r =
          model(row) + bg(2 * ch) + bg(2 * ch + 1) * s - f.b[row / 3](row % 3);
      n->chi2 += w2 * r * r;
      Eigen::Matrix2d& bb = n->B[ch];
      bb(0, 0) += w2;
      bb(0, 1) += w2 * s;
      bb(1, 1) += w2 * s * s;
      n->gb(2 * ch) += w2 * r;
      n->gb(2 * ch + 1) += w2 * s * r;
      rw(row) = w[row] * r;
    }
    if (!jacobian) continue;
    n->D.selfadjointView<Eigen::Lower>().rankUpdate(jw.transpose());
    n->gd += jw.transpose() * rw;
  }
  for (Eigen::Matrix2d& bb : n->B) bb(1, 0) = bb(0, 1);
  if (!jacobian) return;
  n->D = n->D.selfadjointView<Eigen::Lower>();
  n->C = ct.transpose();
}

// A channel's background block, damped, and regularised for a pass whose bins
// all lie at one along-track position (its slope then means nothing).
Eigen::Matrix2d Inverse(Eigen::Matrix2d b, double lambda) {
  b.diagonal() *= 1 + lambda;
  b(1, 1) += 1e-9 * b(0, 0);
  return b.inverse();
}

// The damped step of every unknown; frozen dipole unknowns stay put.
bool Step(const Normal& n, double lambda, const std::vector<bool>& frozen,
          Eigen::VectorXd* dd, Eigen::VectorXd* db) {
  const int k6 = static_cast<int>(n.D.rows());
  Eigen::MatrixXd s = n.D, c = n.C;
  s.diagonal() += lambda * n.D.diagonal();
  Eigen::VectorXd rhs = -n.gd;
  for (int i = 0; i < k6; ++i) {
    if (!frozen[i]) continue;
    s.row(i).setZero();
    s.col(i).setZero();
    s(i, i) = 1;
    rhs(i) = 0;
    c.row(i).setZero();
  }
  std::vector<Eigen::Matrix2d> inv(n.B.size());
  for (size_t ch = 0; ch < n.B.size(); ++ch) {
    inv[ch] = Inverse(n.B[ch], lambda);
    const auto cc = c.middleCols<2>(2 * static_cast<int>(ch));
    s.noalias() -= cc * inv[ch] * cc.transpose();
    rhs.noalias() += cc * (inv[ch] * n.gb.segment<2>(2 * static_cast<int>(ch)));
  }
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(s);
  if (ldlt.info() != Eigen::Success) return false;
  *dd = ldlt.solve(rhs);
  db->resize(n.gb.size());
  for (size_t ch = 0; ch < n.B.size(); ++ch) {
    const int at = 2 * static_cast<int>(ch);
    db->segment<2>(at) =
        -inv[ch] * (n.gb.segment<2>(at) + c.middleCols<2>(at).transpose() * *dd);
  }
  return dd->allFinite() && db->allFinite();
}

// Applies a step, keeping each dipole below the sensors and on its leash.
std::vector<Source> Moved(const std::vector<Source>& src, const Eigen::VectorXd& dd,
                          const FitData& d, const JointSetup& setup) {
  std::vector<Source> out = src;
  for (size_t k = 0; k < src.size(); ++k) {
    out[k].p += dd.segment<3>(6 * static_cast<int>(k));
    out[k].m += dd.segment<3>(6 * static_cast<int>(k) + 3);
    out[k].p.z() = std::min(out[k].p.z(), d.top_m - kBelowTopM);
    if (k >= setup.anchor.size() || !std::isfinite(setup.leash_m[k])) continue;
    Eigen::Vector2d off = (out[k].p - setup.anchor[k]).head<2>();
    if (off.norm() > setup.leash_m[k]) off *= setup.leash_m[k] / off.norm();
    out[k].p.head<2>() = setup.anchor[k].head<2>() + off;
  }
  return out;
}

double Chi2(const FitData& d, const std::vector<Source>& src, const Eigen::VectorXd& bg,
            const std::array<double, 4>& noise) {
  Normal n;
  Accumulate(d, src, bg, noise, false, &n);
  return n.chi2;
}

// The moments and backgrounds for the seed positions: a linear problem.
void LinearStart(const FitData& d, const JointSetup& setup, JointSolution* sol) {
  const int k6 = 6 * static_cast<int>(sol->src.size());
  std::vector<bool> frozen(k6, false);
  for (int i = 0; i < k6; ++i) frozen[i] = i % 6 < 3;
  for (Source& s : sol->src) s.m.setZero();
  Normal n;
  Accumulate(d, sol->src, sol->bg, setup.noise, true, &n);
  Eigen::VectorXd dd, db;
  if (!Step(n, 0, frozen, &dd, &db)) return;
  sol->src = Moved(sol->src, dd, d, setup);
  sol->bg += db;
}

// The inverse of a Fisher matrix after Jacobi scaling (its unknowns are metres
// and A·m²). Eigenvalues below 10⁻¹² of the largest make it singular (nullopt),
// or with `pseudo` are dropped.
std::optional<Eigen::MatrixXd> ScaledInverse(const Eigen::MatrixXd& f, bool pseudo) {
  Eigen::VectorXd scale = f.diagonal();
  if (!pseudo && !(scale.minCoeff() > 0)) return std::nullopt;
  for (int i = 0; i < scale.size(); ++i)
    scale(i) = scale(i) > 0 ? 1 / std::sqrt(scale(i)) : 0;
  const Eigen::MatrixXd scaled = scale.asDiagonal() * f * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(scaled);
  Eigen::VectorXd l = es.eigenvalues();
  const double floor = 1e-12 * l.cwiseAbs().maxCoeff();
  if (!pseudo && !(l(0) > floor)) return std::nullopt;
  for (int i = 0; i < l.size(); ++i) l(i) = l(i) > floor ? 1 / l(i) : 0;
  return Eigen::MatrixXd(scale.asDiagonal() * es.eigenvectors() * l.asDiagonal() *
                         es.eigenvectors().transpose() * scale.asDiagonal());
}

}  // namespace

FitData MakeFitData(std::vector<FitBin> bins, double baseline_m) {
  FitData d;
  d.bins = std::move(bins);
  std::map<int, int> pass_of;  // segment → pass
  std::vector<double> sum, weight;
  d.top_m = std::numeric_limits<double>::infinity();
  for (const FitBin& f : d.bins) {
    auto [it, fresh] = pass_of.emplace(f.segment, d.passes);
    if (fresh) ++d.passes, sum.push_back(0), weight.push_back(0);
    d.pass.push_back(it->second);
    sum[it->second] += f.along_m;
    weight[it->second] += 1;
    d.at.push_back(SensorPositions(f.centre_enu, f.platform_to_enu, baseline_m));
    d.top_m = std::min(d.top_m, f.centre_enu.z());
  }
  for (size_t i = 0; i < d.bins.size(); ++i) {
    d.s.push_back(d.bins[i].along_m - sum[d.pass[i]] / weight[d.pass[i]]);
  }
  return d;
}

JointSolution SolveJoint(const FitData& d, const std::vector<Source>& seeds,
                         const JointSetup& setup) {
  JointSolution sol;
  sol.src = seeds;
  for (Source& s : sol.src) s.p.z() = std::min(s.p.z(), d.top_m - 2 * kBelowTopM);
  sol.bg.setZero(24 * d.passes);
  LinearStart(d, setup, &sol);
  sol.chi2 = Chi2(d, sol.src, sol.bg, setup.noise);
  const std::vector<bool> none(6 * sol.src.size(), false);
  double lambda = 1e-4;
  Normal n;
  Eigen::VectorXd dd, db;
  for (sol.iterations = 0; sol.iterations < kMaxIterations; ++sol.iterations) {
    Accumulate(d, sol.src, sol.bg, setup.noise, true, &n);
    while (true) {
      if (lambda > 1e10) {  // no step lowers χ²: at its minimum to precision
        sol.converged = true;
        return sol;
      }
      if (Step(n, lambda, none, &dd, &db)) {
        const std::vector<Source> next = Moved(sol.src, dd, d, setup);
        const Eigen::VectorXd bg = sol.bg + db;
        const double chi2 = Chi2(d, next, bg, setup.noise);
        if (chi2 < sol.chi2) {
          double moved = 0;
          for (size_t k = 0; k < next.size(); ++k)
            moved = std::max(moved, (next[k].p - sol.src[k].p).norm());
          const bool done = sol.chi2 - chi2 < kRelativeChi2 * chi2 || moved < kStepM;
          sol.src = next, sol.bg = bg, sol.chi2 = chi2;
          lambda = std::max(lambda / 10, 1e-12);
          if (done) {
            sol.converged = true;
            return sol;
          }
          break;
        }
      }
      lambda *= 10;
    }
  }
  return sol;
}

std::optional<Mat6> TargetCovariance(const FitData& d, const std::vector<Source>& src,
                                     const std::array<double, 4>& noise) {
  Normal n;
  Accumulate(d, src, Eigen::VectorXd::Zero(24 * d.passes), noise, true, &n);
  Eigen::MatrixXd s = n.D;
  for (size_t ch = 0; ch < n.B.size(); ++ch) {
    const auto cc = n.C.middleCols<2>(2 * static_cast<int>(ch));
    s.noalias() -= cc * Inverse(n.B[ch], 0) * cc.transpose();
  }
  Mat6 target = s.topLeftCorner<6, 6>();
  const int rest = static_cast<int>(s.rows()) - 6;
  if (rest > 0) {
    const Eigen::MatrixXd cross = s.topRightCorner(6, rest);
    const auto others = ScaledInverse(s.bottomRightCorner(rest, rest), true);
    if (others) target -= cross * *others * cross.transpose();
  }
  const auto inv = ScaledInverse(target, false);
  if (!inv) return std::nullopt;
  return Mat6(*inv);
}

double BackgroundOnlyChi2(const FitData& d, const std::vector<Source>& src,
                          const std::array<double, 4>& noise) {
  Normal n;
  Accumulate(d, src, Eigen::VectorXd::Zero(24 * d.passes), noise, false, &n);
  double chi2 = n.chi2;
  for (size_t ch = 0; ch < n.B.size(); ++ch) {
    const Eigen::Vector2d g = n.gb.segment<2>(2 * static_cast<int>(ch));
    chi2 -= g.dot(Inverse(n.B[ch], 0) * g);
  }
  return chi2;
}

std::array<double, 4> NoiseFromResiduals(const FitData& d,
                                         const std::vector<Source>& src) {
  const std::array<double, 4> unit{1, 1, 1, 1};
  Normal n;
  Accumulate(d, src, Eigen::VectorXd::Zero(24 * d.passes), unit, false, &n);
  Eigen::VectorXd bg(n.gb.size());
  for (size_t ch = 0; ch < n.B.size(); ++ch) {
    const int at = 2 * static_cast<int>(ch);
    bg.segment<2>(at) = -Inverse(n.B[ch], 0) * n.gb.segment<2>(at);
  }
  std::array<std::vector<double>, 4> r;
  Vec12 b, model;
  for (size_t i = 0; i < d.bins.size(); ++i) {
    model.setZero();
    for (const Source& s : src) {
      DipoleFrame(d.at[i], d.bins[i].spread_enu, s.p, s.m, &b, nullptr);
      model += b;
    }
    for (int row = 0; row < 12; ++row) {
      const int ch = 12 * d.pass[i] + row;
      const double fit = model(row) + bg(2 * ch) + bg(2 * ch + 1) * d.s[i];
      r[row / 3].push_back(std::abs(fit - d.bins[i].b[row / 3](row % 3)) /
                           d.bins[i].noise_scale());
    }
  }
  std::array<double, 4> sigma;
  for (int k = 0; k < 4; ++k) sigma[k] = 1.4826 * Median(r[k]);
  return sigma;
}

}  // namespace tensorcal::locate::detail
