// The 12-parameter fit of one sensor against a vector reference
// (docs/spec.md#the-12-parameter-fit).
//
// The cost Σ w‖T·M·(r − i) − b‖² is a quadratic in W = [G, h] (G = T·M,
// h = −G·i): with z = [r; 1] it equals tr(W·Szz·Wᵀ) − 2·tr(W·Szb) + Sbb. Writing
// Szz = L·Lᵀ (Cholesky) turns it into ‖W·L − C‖² + const, C = Szbᵀ·L⁻ᵀ: four
// "virtual postures" (the columns of L) carry exactly the cost, gradient and
// JᵀJ of all N postures. LM and covariance therefore run on 12 residuals
// whatever N is; only the moments and the final residual pass are O(N).
#include "calib/sensor_fit.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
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
  // A constant output (a dead head) has no spread but rounding's: its z is the
  // constant alone, lest the equilibration of FitAffine blow that rounding up into
  // directions, and its G is then the ideal sensor's.
  m.scale = std::sqrt(spread / m.count);
  const bool constant = !(m.scale > 1e-9 * (1 + m.mean.norm()));
  if (constant) m.scale = 1;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w <= 0) continue;
    Eigen::Vector4d z;
    z << (constant ? Vec3::Zero() : Vec3((raw[k] - m.mean) / m.scale)), 1.0;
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

namespace {

// The affine fit as a decomposable start. A left-handed (or undecomposable) G from
// postures that determine it well is a wiring fault; from postures that do not,
// it is their poorly determined directions gone astray, so they are held at the
// ideal sensor's by ever tighter truncation (the fit is then rank-deficient).
Result<AffineFit> DecomposableAffine(const AffineMoments& mom, double wiring_condition,
                                     SensorParams* start) {
  AffineFit affine = FitAffine(mom);
  const double condition = affine.condition;
  // Ever tighter truncation; the last, 1, holds every direction: G = I.
  constexpr std::array<double, 4> kTighter = {30, 10, 3, 1};
  for (size_t step = 0;; ++step) {
    const double det = affine.g.determinant();
    const std::optional<SensorParams> p =
        det > 0 ? Decompose(affine.g, affine.h) : std::nullopt;
    if (p) {
      *start = *p;
      return affine;
    }
    const bool determined = !affine.rank_deficient && condition <= wiring_condition;
    if (determined || step == kTighter.size()) {
      return Error(det < 0 ? "det G < 0: the sensor's axes form a left-handed frame (an "
                             "axis is wired with the wrong sign); not fitted"
                           : "the affine fit cannot be decomposed into T·M");
    }
    affine = FitAffine(mom, kTighter[step]);
    affine.condition = condition;
    affine.rank_deficient = true;
  }
}

// The virtual postures of the file comment: column j of L in raw units is
// (u_j, s_j) with u_j = s·a_j + s_j·r̄ (undoing the centring and scaling of z).
// False when Σ w z zᵀ is singular.
bool VirtualPostures(const AffineMoments& mom, std::array<Vec3, 4>* u,
                     std::array<double, 4>* s, std::array<Vec3, 4>* c) {
  const Eigen::LLT<Eigen::Matrix4d> llt(mom.zz);
  if (llt.info() != Eigen::Success) return false;
  const Eigen::Matrix4d l = llt.matrixL();
  const Eigen::Matrix<double, 3, 4> cmat =
      l.triangularView<Eigen::Lower>().solve(mom.zb).transpose();
  for (int j = 0; j < 4; ++j) {
    (*s)[j] = l(3, j);
    (*u)[j] = mom.scale * l.col(j).head<3>() + (*s)[j] * mom.mean;
    (*c)[j] = cmat.col(j);
  }
  return true;
}

// The exact weighted cost Σ w‖G·(r − i) − b‖² of p, from the data (the compressed
// cost omits a constant).
double DataCost(const SensorParams& p, std::span<const Vec3> raw,
                std::span<const Vec3> ref, std::span<const double> weights) {
  const Mat3 g = CalibrationMatrix(p);
  double cost = 0;
  for (size_t k = 0; k < raw.size(); ++k) {
    const double w = weights.empty() ? 1.0 : weights[k];
    if (w > 0) cost += w * (g * (raw[k] - p.i) - ref[k]).squaredNorm();
  }
  return cost;
}

// LM from the closed-form start on the virtual postures, and the covariance at
// the optimum (whose cost is the data's).
void Refine(const AffineMoments& mom, std::span<const Vec3> raw,
            std::span<const Vec3> ref, std::span<const double> weights,
            const VectorFitOptions& options, VectorFit* fit) {
  std::array<Vec3, 4> u, c;
  std::array<double, 4> s;
  if (!VirtualPostures(mom, &u, &s, &c)) return;
  std::array<double, kSensorParams> p = fit->params.ToArray();
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  problem.AddResidualBlock(
      new ceres::AutoDiffCostFunction<VectorResidual, 12, kSensorParams>(
          new VectorResidual(u, s, c)),
      nullptr, p.data());
  if (options.refine) {
    ceres::Solver::Summary summary;
    ceres::Solve(detail::LmOptions(options.max_iterations), &problem, &summary);
    fit->converged = summary.termination_type == ceres::CONVERGENCE;
    fit->iterations = static_cast<int>(summary.iterations.size()) - 1;
    fit->params = SensorParams::FromArray(p.data());
  }
  if (!options.covariance) return;
  const double cost = DataCost(fit->params, raw, ref, weights);
  const auto cov = detail::BlockCovariance(&problem, p.data(), kSensorParams, cost / 2,
                                           static_cast<int>(3 * mom.used));
  if (!cov) return;
  std::array<double, kSensorParams> sd;
  for (int j = 0; j < kSensorParams; ++j) {
    sd[j] = std::sqrt(std::max(0.0, (*cov)[j * kSensorParams + j]));
  }
  fit->stddev = sd;
}

}  // namespace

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
  VectorFit fit;
  const Result<AffineFit> affine =
      DecomposableAffine(mom, options.wiring_max_condition, &fit.params);
  if (!affine) return Error(affine.error());
  fit.condition = affine->condition;
  fit.rank_deficient = affine->rank_deficient;
  // A rank-deficient start is left as it is (see FitScalar).
  if (!fit.rank_deficient) Refine(mom, raw, ref, weights, options, &fit);
  fit.rms = std::sqrt(DataCost(fit.params, raw, ref, weights) / (3.0 * mom.count));
  return fit;
}

std::array<double, kSensors> OutputSpreadRatio(std::span<const Posture> ps,
                                               std::span<const double> weights) {
  std::array<Vec3, kSensors> spread;  // √eigenvalues of each sensor's covariance
  for (int n = 0; n < kSensors; ++n) {
    Vec3 mean = Vec3::Zero();
    Mat3 s = Mat3::Zero();
    double count = 0;
    for (size_t k = 0; k < ps.size(); ++k) {
      if (!weights.empty() && !(weights[k] > 0)) continue;
      mean += ps[k].raw[n];
      s += ps[k].raw[n] * ps[k].raw[n].transpose();
      ++count;
    }
    mean /= std::max(count, 1.0);
    s = s / std::max(count, 1.0) - mean * mean.transpose();
    const Eigen::SelfAdjointEigenSolver<Mat3> es(s);
    spread[n] = es.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  }
  std::array<double, kSensors> ratio;
  for (int n = 0; n < kSensors; ++n) {
    ratio[n] = 1;
    for (int a = 0; a < 3; ++a) {
      double most = 0;
      for (const Vec3& s : spread) most = std::max(most, s(a));
      if (most > 0) ratio[n] = std::min(ratio[n], spread[n](a) / most);
    }
  }
  return ratio;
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
