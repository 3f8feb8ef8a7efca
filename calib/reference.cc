// Scalar calibration of one triaxial sensor against the total field
// (docs/spec.md#the-artificial-reference).
#include "calib/reference.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <vector>

#include "calib/ceres_util.h"
#include "calib/linalg.h"
#include "calib/residuals.h"

namespace tensorcal::calib {
namespace {

constexpr size_t kChunk = 128;  // postures per residual block

std::array<double, 9> PackQ(const Mat3& mo, const Vec3& io) {
  return {mo(0, 0), mo(0, 1), mo(0, 2), mo(1, 1), mo(1, 2),
          mo(2, 2), io.x(),   io.y(),   io.z()};
}

void UnpackQ(const double* q, Mat3* mo, Vec3* io) {
  *mo << q[0], q[1], q[2], 0, q[3], q[4], 0, 0, q[5];
  *io = Vec3(q[6], q[7], q[8]);
}

// Named-parameter vector (θ, φ, ψ, cx, cy, cz, ix, iy, iz) of packed q.
Eigen::Matrix<double, 9, 1> NamedFromQ(const double* q) {
  Mat3 mo;
  Vec3 io;
  UnpackQ(q, &mo, &io);
  const SensorParams p = IntrinsicsFromM(mo);
  Eigen::Matrix<double, 9, 1> v;
  v << p.theta, p.phi, p.psi, p.c.x(), p.c.y(), p.c.z(), io.x(), io.y(), io.z();
  return v;
}

// Propagates the covariance of packed q to the named parameters through the
// finite-difference Jacobian of NamedFromQ (smooth, and cheap: 9 evaluations).
std::array<double, 9> NamedStddev(const std::array<double, 9>& q,
                                  const std::vector<double>& cov_q) {
  Eigen::Matrix<double, 9, 9> jac;
  for (int j = 0; j < 9; ++j) {
    std::array<double, 9> qp = q, qm = q;
    const double h = 1e-6 * std::max(1.0, std::abs(q[j]));
    qp[j] += h;
    qm[j] -= h;
    jac.col(j) = (NamedFromQ(qp.data()) - NamedFromQ(qm.data())) / (2 * h);
  }
  const Eigen::Map<const Eigen::Matrix<double, 9, 9, Eigen::RowMajor>> c(cov_q.data());
  const Eigen::Matrix<double, 9, 9> cn = jac * c * jac.transpose();
  std::array<double, 9> sd;
  for (int j = 0; j < 9; ++j) sd[j] = std::sqrt(std::max(0.0, cn(j, j)));
  return sd;
}

Status CheckInputs(std::span<const Vec3> raw, std::span<const double> tmi,
                   std::span<const double> weights) {
  if (raw.size() != tmi.size()) return Error("scalar fit: raw and TMI counts differ");
  if (!weights.empty() && weights.size() != raw.size()) {
    return Error("scalar fit: weight count differs from posture count");
  }
  size_t used = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    if (weights.empty() || weights[k] > 0) ++used;
  }
  if (used < 10) {
    return Error("scalar fit needs at least 10 postures spanning the sphere, got " +
                 std::to_string(used));
  }
  return Status::Ok();
}

// From the linear solution v (normalised units) to Mo, io
// (docs/spec.md#the-artificial-reference, step 4).
Result<ScalarFit> Extract(const Eigen::Matrix<double, 10, 1>& v, double scale,
                          double mean_f2) {
  Mat3 q;
  q << v(0), v(3), v(4), v(3), v(1), v(5), v(4), v(5), v(2);
  const Vec3 b(v(6), v(7), v(8));
  const double c = v(9);
  const Eigen::FullPivLU<Mat3> lu(q);
  if (!lu.isInvertible()) {
    return Error(
        "scalar fit: the quadratic form is singular; the postures do not "
        "span the sphere");
  }
  const Vec3 io = -0.5 * lu.solve(b);
  const double k = 1.0 + (io.dot(q * io) - c) / mean_f2;
  if (!(k > 0)) return Error("scalar fit: the fitted quadric is not an ellipsoid");
  q /= k;
  const Eigen::LLT<Mat3> llt(q);
  if (llt.info() != Eigen::Success) {
    return Error(
        "scalar fit: the fitted quadric is not an ellipsoid (Q is not "
        "positive definite); the postures do not span the sphere");
  }
  ScalarFit fit;
  fit.mo = llt.matrixU();
  fit.io = io * scale;
  return fit;
}

// The linear 10-unknown solution (normalised units) as a start. With F nearly
// constant, v and the family (λQ, λb, F̄² − λ(F̄² − c)) fit the data equally well:
// the scale of Q is not determined by the linear system (it is what the rescaling
// of step 4 restores). That direction is dropped, so the solution is the
// minimum-norm member of the family, whose λ lies in (0, 1).
//
// Postures that do not span the sphere can leave a poorly determined direction
// far enough astray that the quadric is no ellipsoid: such directions are then
// held at the unit sphere's by ever tighter truncation (the last holds them all,
// which is the unit sphere itself), and the fit is rank-deficient.
Result<ScalarFit> SolveLinear(const Eigen::Matrix<double, 10, 10>& n,
                              const Eigen::Matrix<double, 10, 1>& rhs,
                              double max_condition, double scale, double mean_f2) {
  Eigen::VectorXd ideal = Eigen::VectorXd::Zero(10);
  ideal.head<3>().setOnes();  // Q = I, b = 0, c = 0: the unit sphere
  double condition = 0;
  bool truncated = false;
  Result<ScalarFit> fit = Error("no solve");
  for (double mc : {max_condition, 30.0, 10.0, 3.0, 1.0}) {
    double c = 0;
    bool t = false;
    const Eigen::VectorXd v = detail::SolveNormal(n, rhs, mc, &c, &t, /*drop=*/1, ideal);
    if (mc == max_condition) condition = c;
    truncated = truncated || t || mc != max_condition;
    fit = Extract(v, scale, mean_f2);
    if (fit) break;
  }
  if (!fit) return fit;
  fit->condition = condition;
  fit->rank_deficient = truncated;
  return fit;
}

}  // namespace

bool ScalarFitOptions::IsValid(std::string* error) const {
  if (max_iterations < 0) {
    *error = "max_iterations must be ≥ 0";
    return false;
  }
  if (!(max_condition > 1)) {
    *error = "max_condition must be > 1";
    return false;
  }
  return true;
}

namespace {

// The linear fit of the 10 coefficients, in units of the mean field so that the
// columns are all of order 1.
Result<ScalarFit> LinearScalarFit(std::span<const Vec3> raw, std::span<const double> tmi,
                                  std::span<const double> weights,
                                  const ScalarFitOptions& options) {
  double sum_w = 0, sum_f = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    sum_w += w;
    sum_f += w * tmi[k];
  }
  const double scale = sum_f / sum_w;
  Eigen::Matrix<double, 10, 10> n = Eigen::Matrix<double, 10, 10>::Zero();
  Eigen::Matrix<double, 10, 1> rhs = Eigen::Matrix<double, 10, 1>::Zero();
  double sum_f2 = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w <= 0) continue;
    const Vec3 x = raw[k] / scale;
    const double f = tmi[k] / scale;
    Eigen::Matrix<double, 10, 1> row;
    row << x.x() * x.x(), x.y() * x.y(), x.z() * x.z(), 2 * x.x() * x.y(),
        2 * x.x() * x.z(), 2 * x.y() * x.z(), x.x(), x.y(), x.z(), 1.0;
    n.selfadjointView<Eigen::Lower>().rankUpdate(row, w);
    rhs += w * f * f * row;
    sum_f2 += w * f * f;
  }
  n = n.selfadjointView<Eigen::Lower>();
  return SolveLinear(n, rhs, options.max_condition, scale, sum_f2 / sum_w);
}

// Levenberg–Marquardt from the linear fit on the postures of positive weight
// (options.refine), and the covariance of the 9 parameters (options.covariance).
Status RefineScalarFit(std::span<const Vec3> raw, std::span<const double> tmi,
                       std::span<const double> weights, const ScalarFitOptions& options,
                       ScalarFit* fit) {
  std::vector<Vec3> used_raw;
  std::vector<double> used_tmi;
  used_raw.reserve(raw.size());
  used_tmi.reserve(raw.size());
  for (size_t k = 0; k < raw.size(); ++k) {
    if (weights.empty() || weights[k] > 0) {
      used_raw.push_back(raw[k]);
      used_tmi.push_back(tmi[k]);
    }
  }
  std::array<double, 9> q = PackQ(fit->mo, fit->io);
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (size_t start = 0; start < used_raw.size(); start += kChunk) {
    const size_t len = std::min(kChunk, used_raw.size() - start);
    auto* functor = new ScalarResidual(std::span(used_raw).subspan(start, len),
                                       std::span(used_tmi).subspan(start, len));
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ScalarResidual, ceres::DYNAMIC, 9>(
            functor, static_cast<int>(len)),
        nullptr, q.data());
  }
  double final_cost = 0;
  if (options.refine) {
    ceres::Solver::Summary summary;
    ceres::Solve(detail::LmOptions(options.max_iterations), &problem, &summary);
    fit->converged = summary.termination_type == ceres::CONVERGENCE;
    fit->iterations = static_cast<int>(summary.iterations.size()) - 1;
    final_cost = summary.final_cost;
    if (!(q[0] > 0 && q[3] > 0 && q[5] > 0)) {
      return Error("scalar fit: refinement left Mo with a non-positive diagonal");
    }
    UnpackQ(q.data(), &fit->mo, &fit->io);
  } else {
    problem.Evaluate(ceres::Problem::EvaluateOptions(), &final_cost, nullptr, nullptr,
                     nullptr);
  }
  if (options.covariance) {
    const auto cov = detail::BlockCovariance(&problem, q.data(), 9, final_cost,
                                             static_cast<int>(used_raw.size()));
    if (cov) fit->stddev = NamedStddev(q, *cov);
  }
  return Status::Ok();
}

}  // namespace

Result<ScalarFit> FitScalar(std::span<const Vec3> raw, std::span<const double> tmi,
                            std::span<const double> weights,
                            const ScalarFitOptions& options) {
  if (Status s = CheckInputs(raw, tmi, weights); !s) return Error(s.error());
  Result<ScalarFit> linear = LinearScalarFit(raw, tmi, weights, options);
  if (!linear) return linear;
  ScalarFit fit = *linear;
  const bool truncated = fit.rank_deficient;

  // A rank-deficient start is left as it is: LM would wander along the directions
  // the data do not determine, and their covariance is unbounded.
  if ((options.refine || options.covariance) && !truncated) {
    if (Status s = RefineScalarFit(raw, tmi, weights, options, &fit); !s) {
      return Error(s.error());
    }
  }
  fit.params = IntrinsicsFromM(fit.mo);
  fit.params.i = fit.io;
  return fit;
}

Result<ScalarFit> FitScalarFirstOrder(std::span<const Vec3> raw,
                                      std::span<const double> tmi) {
  if (Status s = CheckInputs(raw, tmi, {}); !s) return Error(s.error());
  const double scale =
      std::accumulate(tmi.begin(), tmi.end(), 0.0) / static_cast<double>(tmi.size());
  // Unknowns: E00, E11, E22, E01, E02, E12, i (normalised): F² − ‖r‖² = 2rᵀEr − 2iᵀr.
  Eigen::Matrix<double, 9, 9> n = Eigen::Matrix<double, 9, 9>::Zero();
  Eigen::Matrix<double, 9, 1> rhs = Eigen::Matrix<double, 9, 1>::Zero();
  for (size_t k = 0; k < raw.size(); ++k) {
    const Vec3 x = raw[k] / scale;
    const double f = tmi[k] / scale;
    Eigen::Matrix<double, 9, 1> row;
    row << 2 * x.x() * x.x(), 2 * x.y() * x.y(), 2 * x.z() * x.z(), 2 * x.x() * x.y(),
        2 * x.x() * x.z(), 2 * x.y() * x.z(), -2 * x.x(), -2 * x.y(), -2 * x.z();
    n += row * row.transpose();
    rhs += (f * f - x.squaredNorm()) * row;
  }
  double condition = 0;
  bool truncated = false;
  ScalarFit fit;
  Eigen::VectorXd v;
  // Postures that do not span the sphere can drive a poorly determined scale
  // correction through zero: such directions are then held at the ideal sensor's
  // (E = 0, i = 0) by ever tighter truncation, and the fit is rank-deficient.
  for (double max_condition : {1e12, 100.0, 30.0, 10.0, 3.0, 1.0}) {
    double c = 0;
    bool t = false;
    v = detail::SolveNormal(n, rhs, max_condition, &c, &t);
    if (max_condition == 1e12) condition = c;
    truncated = truncated || t || max_condition < 1e12;
    fit.mo << 1 + v(0), v(3), v(4), 0, 1 + v(1), v(5), 0, 0, 1 + v(2);
    if (fit.mo(0, 0) > 0 && fit.mo(1, 1) > 0 && fit.mo(2, 2) > 0) break;
  }
  if (!(fit.mo(0, 0) > 0 && fit.mo(1, 1) > 0 && fit.mo(2, 2) > 0)) {
    return Error("first-order scalar fit: a scale correction came out non-positive");
  }
  fit.io = Vec3(v(6), v(7), v(8)) * scale;
  fit.condition = condition;
  fit.rank_deficient = truncated;
  fit.params = IntrinsicsFromM(fit.mo);
  fit.params.i = fit.io;
  return fit;
}

}  // namespace tensorcal::calib
