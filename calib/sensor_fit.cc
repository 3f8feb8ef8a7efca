// The 12-parameter fit of one sensor against a vector reference (SPEC §4).
//
// The cost Σ w‖T·M·(r − i) − b‖² is a quadratic in W = [G, h] (G = T·M,
// h = −G·i): with z = [r; 1] it equals tr(W·Szz·Wᵀ) − 2·tr(W·Szb) + Sbb. Writing
// Szz = L·Lᵀ (Cholesky) turns it into ‖W·L − C‖² + const, C = Szbᵀ·L⁻ᵀ: four
// "virtual postures" (the columns of L) carry exactly the cost, gradient and
// JᵀJ of all N postures. LM and covariance therefore run on 12 residuals
// whatever N is; only the moments and the final residual pass are O(N).
#include "calib/sensor_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <vector>

#include "calib/ceres_util.h"
#include "calib/linalg.h"
#include "calib/residuals.h"

namespace tensorcal::calib {

bool VectorFitOptions::IsValid(std::string* error) const {
  if (max_iterations < 0) {
    *error = "max_iterations must be ≥ 0";
    return false;
  }
  return true;
}

AffineMoments Moments(std::span<const Vec3> raw, std::span<const Vec3> ref,
                      std::span<const double> weights) {
  AffineMoments m;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w <= 0) continue;
    m.mean += w * raw[k];
    m.count += w;
    ++m.used;
  }
  if (m.count <= 0) return m;
  m.mean /= m.count;
  double spread = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w > 0) spread += w * (raw[k] - m.mean).squaredNorm();
  }
  m.scale = std::sqrt(spread / m.count) + 1e-300;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w <= 0) continue;
    Eigen::Vector4d z;
    z << (raw[k] - m.mean) / m.scale, 1.0;
    m.zz.selfadjointView<Eigen::Lower>().rankUpdate(z, w);
    m.zb.noalias() += w * z * ref[k].transpose();
  }
  m.zz = m.zz.selfadjointView<Eigen::Lower>();
  return m;
}

AffineFit FitAffine(const AffineMoments& m, double max_condition) {
  AffineFit fit;
  Eigen::Matrix<double, 4, 3> x;
  for (int c = 0; c < 3; ++c) {
    // The ideal sensor G = I, h = 0 in the units of z: G' = s·I, h' = r̄.
    Eigen::VectorXd ideal = Eigen::VectorXd::Zero(4);
    ideal(c) = m.scale;
    ideal(3) = m.mean(c);
    bool truncated = false;
    x.col(c) = detail::SolveNormal(m.zz, m.zb.col(c), max_condition, &fit.condition,
                                   &truncated, 0, ideal);
    fit.rank_deficient = fit.rank_deficient || truncated;
  }
  // b = G'·z_r + h' with z_r = (r − r̄)/s: G = G'/s, h = h' − G·r̄.
  fit.g = x.topRows<3>().transpose() / m.scale;
  fit.h = x.row(3).transpose() - fit.g * m.mean;
  return fit;
}

AffineFit FitAffine(std::span<const Vec3> raw, std::span<const Vec3> ref,
                    std::span<const double> weights) {
  return FitAffine(Moments(raw, ref, weights));
}

Result<VectorFit> FitSensor(std::span<const Vec3> raw, std::span<const Vec3> ref,
                            std::span<const double> weights,
                            const VectorFitOptions& options) {
  if (raw.size() != ref.size())
    return Error("sensor fit: raw and reference counts differ");
  if (!weights.empty() && weights.size() != raw.size()) {
    return Error("sensor fit: weight count differs from posture count");
  }
  const AffineMoments mom = Moments(raw, ref, weights);
  if (mom.used < 5) {
    return Error(
        "sensor fit needs at least 5 postures (12 parameters, 3 equations "
        "each), got " +
        std::to_string(mom.used));
  }
  const AffineFit affine = FitAffine(mom);
  const double det = affine.g.determinant();
  if (!(det > 0)) {
    return Error(det < 0 ? "det G < 0: the sensor's axes form a left-handed frame (an "
                           "axis is wired with the wrong sign); not fitted"
                         : "the affine fit is singular: the postures do not determine "
                           "the sensor's parameters");
  }
  const std::optional<SensorParams> start = Decompose(affine.g, affine.h);
  if (!start) return Error("the affine fit cannot be decomposed into T·M");

  VectorFit fit;
  fit.params = *start;
  fit.condition = affine.condition;
  fit.rank_deficient = affine.rank_deficient;
  std::array<double, kSensorParams> p = start->ToArray();
  const Eigen::LLT<Eigen::Matrix4d> llt(mom.zz);
  if (llt.info() != Eigen::Success) {
    return Error(
        "the affine fit is singular: the postures do not determine the "
        "sensor's parameters");
  }
  // Virtual postures: column j of L in raw units is (u_j, s_j) with
  // u_j = s·a_j + s_j·r̄ (undoing the centring and scaling of z).
  const Eigen::Matrix4d l = llt.matrixL();
  const Eigen::Matrix<double, 3, 4> cmat =
      l.triangularView<Eigen::Lower>().solve(mom.zb).transpose();
  std::array<Vec3, 4> u, c;
  std::array<double, 4> s;
  for (int j = 0; j < 4; ++j) {
    s[j] = l(3, j);
    u[j] = mom.scale * l.col(j).head<3>() + s[j] * mom.mean;
    c[j] = cmat.col(j);
  }
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<VectorResidual, 12, kSensorParams>(
          new VectorResidual(u, s, c)),
      nullptr, p.data());
  // A rank-deficient start is left as it is (see FitScalar).
  const bool determined = !affine.rank_deficient;
  if (options.refine && determined) {
    ceres::Solver::Summary summary;
    ceres::Solve(detail::LmOptions(options.max_iterations), &problem, &summary);
    fit.converged = summary.termination_type == ceres::CONVERGENCE;
    fit.iterations = static_cast<int>(summary.iterations.size()) - 1;
    fit.params = SensorParams::FromArray(p.data());
  }
  // The exact weighted cost, from the data (the compressed cost omits a constant).
  const Mat3 g = CalibrationMatrix(fit.params);
  double cost = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w > 0) cost += w * (g * (raw[k] - fit.params.i) - ref[k]).squaredNorm();
  }
  fit.rms = std::sqrt(cost / (3.0 * mom.count));
  if (options.covariance && determined) {
    const auto cov = detail::BlockCovariance(&problem, p.data(), kSensorParams, cost / 2,
                                             static_cast<int>(3 * mom.used));
    if (cov) {
      std::array<double, kSensorParams> sd;
      for (int j = 0; j < kSensorParams; ++j) {
        sd[j] = std::sqrt(std::max(0.0, (*cov)[j * kSensorParams + j]));
      }
      fit.stddev = sd;
    }
  }
  return fit;
}

Mat3 FitRotation(std::span<const Vec3> a, std::span<const Vec3> b,
                 std::span<const double> weights) {
  Mat3 h = Mat3::Zero();
  for (size_t k = 0; k < a.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    h += w * b[k] * a[k].transpose();
  }
  const Eigen::JacobiSVD<Mat3> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 d = Mat3::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

}  // namespace tensorcal::calib
