// Internals shared by the stages of locate/ (not part of its API): the forward
// model that both the fit and the bound differentiate, the rig's tensor in ENU,
// and small robust statistics.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

#include "locate/locate.h"

namespace tensorcal::locate::detail {

using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12x6 = Eigen::Matrix<double, 12, 6>;

// One bin as the fit sees it: where the rig was and what its sensors measured,
// ENU, nT (stage 1's background not taken off: the fit estimates its own).
struct FitBin {
  uint64_t seq = 0;  // the bin's place in the survey: consecutive within a pass
  int64_t utc_ns = 0;
  int segment = 0;
  double along_m = 0;
  size_t count = 1;  // input frames averaged
  Vec3 centre_enu = Vec3::Zero();
  Vec3 spread_enu = Vec3::Zero();  // as AnomalyFrame::spread_enu
  Mat3 platform_to_enu = Mat3::Identity();
  std::array<Vec3, 4> b = Zeros4();
  double noise_scale() const { return 1.0 / std::sqrt(static_cast<double>(count)); }
};
// A stage 1 bin as the fit sees it: its measured vectors are db + background.
FitBin ToFitBin(const AnomalyFrame& f, uint64_t seq);

// The four sensors' ENU positions for a rig centre and attitude.
std::array<Vec3, 4> SensorPositions(const Vec3& centre, const Mat3& platform_to_enu,
                                    double baseline_m);
inline std::array<Vec3, 4> SensorPositions(const AnomalyFrame& f, double baseline_m) {
  return SensorPositions(f.centre_enu, f.platform_to_enu, baseline_m);
}

// The dipole's field averaged over a bin at each of the four sensors (at, 12
// values, sensor by sensor) and, when J is given, its derivatives with respect to
// the position p and the moment m.
void DipoleFrame(const std::array<Vec3, 4>& at, const Vec3& spread, const Vec3& p,
                 const Vec3& m, Vec12* b, Mat12x6* J);

// The ENU gradient tensor that four ENU vectors at a frame's sensors make, built
// exactly as the rig builds it in P (finite differences, symmetrised, trace-free)
// and rotated back: G_enu = R·G_P·Rᵀ.
Mat3 TensorEnu(const std::array<Vec3, 4>& b_enu, const Mat3& platform_to_enu,
               double baseline_m);

// Median; reorders v. NaN for an empty v.
double Median(std::vector<double>& v);
// The weighted median of (value, weight) pairs; reorders them.
double WeightedMedian(std::vector<std::pair<double, double>>& vw);

inline double HorizontalDistance(const Vec3& a, const Vec3& b) {
  return std::hypot(a.x() - b.x(), a.y() - b.y());
}

// Stage 3 on the bins around a peak (star.cc): the STAR point of each bin and
// its weight μ, and the moment that best explains the bins' anomaly from p.
using StarPoints = std::vector<std::pair<Vec3, double>>;
void AddStarPoints(const std::vector<const AnomalyFrame*>& around, double max_range_m,
                   StarPoints* out);
// The μ-weighted median of each coordinate; nullopt without points.
std::optional<Vec3> StarPosition(const StarPoints& points);
std::optional<Vec3> MomentAt(const std::vector<const AnomalyFrame*>& used, const Vec3& p,
                             double baseline_m);

}  // namespace tensorcal::locate::detail
