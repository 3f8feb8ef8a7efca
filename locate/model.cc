// The forward model of one binned frame, its Fisher information, the rig's tensor
// in ENU, robust statistics.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "calib/tensor.h"
#include "locate/internal.h"

namespace tensorcal::locate::detail {

std::array<Vec3, 4> SensorPositions(const AnomalyFrame& f, double baseline_m) {
  std::array<Vec3, 4> r;
  for (int n = 0; n < 4; ++n) {
    r[n] = f.centre_enu + f.platform_to_enu * SensorOffset(n, baseline_m);
  }
  return r;
}

void DipoleFrame(const AnomalyFrame& f, double baseline_m, const Vec3& p, const Vec3& m,
                 Vec12* b, Mat12x6* J) {
  // The bin averages frames spread along the track: two Gauss points at ±spread
  // integrate the field exactly up to its third derivative along the track.
  const bool two = f.spread_enu.squaredNorm() > 0;
  const int nodes = two ? 2 : 1;
  const double w = 1.0 / nodes;
  const std::array<Vec3, 4> r = SensorPositions(f, baseline_m);
  b->setZero();
  if (J) J->setZero();
  for (int n = 0; n < 4; ++n) {
    for (int k = 0; k < nodes; ++k) {
      const Vec3 d =
          r[n] - p + (two ? (k == 0 ? f.spread_enu : Vec3(-f.spread_enu)) : Vec3::Zero());
      const double d2 = d.squaredNorm();
      const double inv3 = 1.0 / (d2 * std::sqrt(d2));
      const double inv5 = inv3 / d2;
      // B = Mm·m: the field is linear in the moment.
      const Mat3 mm =
          kDipoleNt * (3.0 * inv5 * d * d.transpose() - inv3 * Mat3::Identity());
      b->segment<3>(3 * n) += w * (mm * m);
      if (!J) continue;
      const double dm = d.dot(m);
      const Mat3 g = 3.0 * kDipoleNt * inv5 *
                     (d * m.transpose() + m * d.transpose() + dm * Mat3::Identity() -
                      5.0 * dm / d2 * d * d.transpose());
      // B depends on r − p, so ∂B/∂p = −∂B/∂r.
      J->block<3, 3>(3 * n, 0) -= w * g;
      J->block<3, 3>(3 * n, 3) += w * mm;
    }
  }
}

Mat9 Fisher(const std::vector<const AnomalyFrame*>& frames, const Vec3& p, const Vec3& m,
            const std::array<double, 4>& noise_nT, double baseline_m) {
  Mat9 info = Mat9::Zero();
  Vec12 b;
  Mat12x6 j;
  Eigen::Matrix<double, 12, 9> full;
  for (const AnomalyFrame* f : frames) {
    DipoleFrame(*f, baseline_m, p, m, &b, &j);
    full.leftCols<6>() = j;
    full.rightCols<3>().setZero();
    for (int n = 0; n < 4; ++n) {
      const double w = 1.0 / (noise_nT[n] * f->noise_scale);
      full.block<3, 3>(3 * n, 6).setIdentity();
      full.middleRows<3>(3 * n) *= w;
    }
    info.selfadjointView<Eigen::Lower>().rankUpdate(full.transpose());
  }
  return info.selfadjointView<Eigen::Lower>();
}

std::optional<Mat9> InverseFisher(const Mat9& f) {
  Eigen::Matrix<double, 9, 1> s = f.diagonal();
  if (!(s.minCoeff() > 0)) return std::nullopt;
  s = s.cwiseSqrt().cwiseInverse();
  const Mat9 scaled = s.asDiagonal() * f * s.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Mat9> es(scaled);
  const auto& l = es.eigenvalues();
  if (!(l(0) > 1e-12 * l(8))) return std::nullopt;
  const Mat9 inv =
      es.eigenvectors() * l.cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
  return s.asDiagonal() * inv * s.asDiagonal();
}

Mat3 TensorEnu(const std::array<Vec3, 4>& b_enu, const Mat3& platform_to_enu,
               double baseline_m) {
  std::array<Vec3, 4> bp;
  for (int n = 0; n < 4; ++n) bp[n] = platform_to_enu.transpose() * b_enu[n];
  const Mat3 g = calib::ComputeTensor(bp, baseline_m).g;
  return platform_to_enu * g * platform_to_enu.transpose();
}

double Median(std::vector<double>& v) {
  if (v.empty()) return kNaN;
  const size_t h = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h), v.end());
  if (v.size() % 2 == 1) return v[h];
  const double upper = v[h];
  return (upper +
          *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(h))) /
         2.0;
}

double WeightedMedian(std::vector<std::pair<double, double>>& vw) {
  if (vw.empty()) return kNaN;
  std::sort(vw.begin(), vw.end());
  double total = 0;
  for (const auto& [v, w] : vw) total += w;
  double run = 0;
  for (const auto& [v, w] : vw) {
    run += w;
    if (run >= total / 2) return v;
  }
  return vw.back().first;
}

}  // namespace tensorcal::locate::detail
