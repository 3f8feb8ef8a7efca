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

namespace {

// DipoleFrame with its derivatives, for K nodes a sensor (1, or 2 at ±spread):
// the scalars of all the nodes at once, two to an SSE2 instruction, each entry
// written once. The arithmetic is that of the per-node expressions of the field
// alone below, in the same order, so both give the same values to the bit.
template <int K>
void DipoleNodes(const std::array<Vec3, 4>& at, const Vec3& spread, const Vec3& p,
                 const Vec3& m, Vec12* b, Mat12x6* J) {
  using Nodes = Eigen::Array<double, 4 * K, 1>;  // node q: sensor q % 4, ± q / 4
  using Four = Eigen::Array4d;
  constexpr double w = 1.0 / K, wk = w * kDipoleNt;
  std::array<Nodes, 3> d;
  for (int q = 0; q < 4 * K; ++q) {
    for (int i = 0; i < 3; ++i)
      d[i](q) = (at[q % 4](i) - p(i)) + (q < 4 ? spread(i) : -spread(i));
  }
  const Nodes d2 = (d[0] * d[0] + d[1] * d[1]) + d[2] * d[2];
  const Nodes inv3 = 1.0 / (d2 * d2.sqrt());
  const Nodes inv5 = inv3 / d2;
  const Nodes dm = (d[0] * m(0) + d[1] * m(1)) + d[2] * m(2);
  const Nodes c3 = 3.0 * inv5, cg = (3.0 * kDipoleNt) * inv5, c5 = 5.0 * dm / d2;
  // The sum over a sensor's nodes, in order from zero, of sign × v.
  auto sum = [](const Nodes& v, double sign) {
    Four s = Four::Zero() + sign * v.template head<4>();
    if constexpr (K == 2) s += sign * v.template tail<4>();
    return s;
  };
  for (int i = 0; i < 3; ++i) {
    const Four v = sum(wk * (c3 * dm * d[i] - inv3 * m(i)), 1.0);
    for (int n = 0; n < 4; ++n) (*b)(3 * n + i) = v(n);
  }
  for (int j = 0; j < 3; ++j) {
    for (int i = 0; i < 3; ++i) {
      // ∂B/∂m, and ∂B/∂r, negated: B depends on r − p, so ∂B/∂p = −∂B/∂r.
      Nodes mm = c3 * d[i] * d[j], g = d[i] * m(j) + m(i) * d[j];
      mm -= i == j ? inv3 : Nodes::Zero();
      g += i == j ? dm : Nodes::Zero();
      const Four jm = sum(w * (kDipoleNt * mm), 1.0);
      const Four jp = sum(w * (cg * (g - c5 * d[i] * d[j])), -1.0);
      for (int n = 0; n < 4; ++n) {
        (*J)(3 * n + i, j) = jp(n);
        (*J)(3 * n + i, 3 + j) = jm(n);
      }
    }
  }
}

}  // namespace

void DipoleFrame(const std::array<Vec3, 4>& at, const Vec3& spread, const Vec3& p,
                 const Vec3& m, Vec12* b, Mat12x6* J) {
  // The bin averages frames spread along the track: two Gauss points at ±spread
  // integrate the field exactly up to its third derivative along the track.
  const bool two = spread.squaredNorm() > 0;
  if (J)
    return two ? DipoleNodes<2>(at, spread, p, m, b, J)
               : DipoleNodes<1>(at, spread, p, m, b, J);
  const int nodes = two ? 2 : 1;
  const double w = 1.0 / nodes;
  b->setZero();
  for (int n = 0; n < 4; ++n) {
    for (int k = 0; k < nodes; ++k) {
      const Vec3 d = at[n] - p + (k == 0 ? spread : Vec3(-spread));
      const double d2 = d.squaredNorm();
      const double inv3 = 1.0 / (d2 * std::sqrt(d2));
      const double inv5 = inv3 / d2;
      const double dm = d.dot(m);
      // B = μ0/4π (3 d (d·m)/|d|⁵ − m/|d|³): linear in the moment.
      b->segment<3>(3 * n) += (w * kDipoleNt) * (3.0 * inv5 * dm * d - inv3 * m);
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
