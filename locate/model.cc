// The forward model of one bin, the rig's tensor in ENU, robust statistics.
#include <algorithm>
#include <cmath>

#include "calib/tensor.h"
#include "locate/internal.h"

namespace tensorcal::locate::detail {

FitBin ToFitBin(const AnomalyFrame& f, uint64_t seq) {
  FitBin b;
  b.seq = seq;
  b.utc_ns = f.utc_ns;
  b.segment = f.segment;
  b.along_m = f.along_m;
  b.count = f.count > 0 ? f.count : 1;
  b.centre_enu = f.centre_enu;
  b.spread_enu = f.spread_enu;
  b.platform_to_enu = f.platform_to_enu;
  for (int n = 0; n < 4; ++n) b.b[n] = f.db[n] + f.background[n];
  return b;
}

std::array<Vec3, 4> SensorPositions(const Vec3& centre, const Mat3& platform_to_enu,
                                    double baseline_m) {
  std::array<Vec3, 4> r;
  for (int n = 0; n < 4; ++n)
    r[n] = centre + platform_to_enu * SensorOffset(n, baseline_m);
  return r;
}

void DipoleFrame(const std::array<Vec3, 4>& at, const Vec3& spread, const Vec3& p,
                 const Vec3& m, Vec12* b, Mat12x6* J) {
  // The bin averages frames spread along the track: two Gauss points at ±spread
  // integrate the field exactly up to its third derivative along the track.
  const bool two = spread.squaredNorm() > 0;
  const int nodes = two ? 2 : 1;
  const double w = 1.0 / nodes;
  b->setZero();
  if (J) J->setZero();
  for (int n = 0; n < 4; ++n) {
    for (int k = 0; k < nodes; ++k) {
      const Vec3 d = at[n] - p + (k == 0 ? spread : Vec3(-spread));
      const double d2 = d.squaredNorm();
      const double inv3 = 1.0 / (d2 * std::sqrt(d2));
      const double inv5 = inv3 / d2;
      const double dm = d.dot(m);
      // B = μ0/4π (3 d (d·m)/|d|⁵ − m/|d|³): linear in the moment.
      b->segment<3>(3 * n) += (w * kDipoleNt) * (3.0 * inv5 * dm * d - inv3 * m);
      if (!J) continue;
      const Mat3 mm =
          kDipoleNt * (3.0 * inv5 * d * d.transpose() - inv3 * Mat3::Identity());
      const Mat3 g = 3.0 * kDipoleNt * inv5 *
                     (d * m.transpose() + m * d.transpose() + dm * Mat3::Identity() -
                      5.0 * dm / d2 * d * d.transpose());
      // B depends on r − p, so ∂B/∂p = −∂B/∂r.
      J->block<3, 3>(3 * n, 0) -= w * g;
      J->block<3, 3>(3 * n, 3) += w * mm;
    }
  }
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
