// Internals shared by the stages of locate/ (not part of its API): the forward
// model that both the fit and the bound differentiate, the rig's tensor in ENU,
// and small robust statistics.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <optional>
#include <utility>
#include <vector>

#include "locate/locate.h"

namespace tensorcal::locate::detail {

using Vec12 = Eigen::Matrix<double, 12, 1>;
using Mat12x6 = Eigen::Matrix<double, 12, 6>;
using Mat9 = Eigen::Matrix<double, 9, 9>;

// The four sensors' ENU positions for a binned frame.
std::array<Vec3, 4> SensorPositions(const AnomalyFrame& f, double baseline_m);

// The dipole's field averaged over the bin at each of the four sensors (12
// values, sensor by sensor) and, when J is given, its derivatives with respect to
// the position p and the moment m. The constant background is the caller's.
void DipoleFrame(const AnomalyFrame& f, double baseline_m, const Vec3& p, const Vec3& m,
                 Vec12* b, Mat12x6* J);

// Fisher information of θ = (p, m, background) for white noise of σ_n·noise_scale
// on each axis of sensor n.
Mat9 Fisher(const std::vector<const AnomalyFrame*>& frames, const Vec3& p, const Vec3& m,
            const std::array<double, 4>& noise_nT, double baseline_m);
// The inverse of a Fisher matrix after Jacobi scaling (its parameters are metres,
// A·m² and nT); nullopt when it is numerically singular.
std::optional<Mat9> InverseFisher(const Mat9& f);

// The ENU gradient tensor that four ENU vectors at a frame's sensors make, built
// exactly as the rig builds it in P (finite differences, symmetrised, trace-free)
// and rotated back: G_enu = R·G_P·Rᵀ.
Mat3 TensorEnu(const std::array<Vec3, 4>& b_enu, const Mat3& platform_to_enu,
               double baseline_m);

// Replaces each sensor's raw ENU vectors db of one pass (in along-track order)
// by the anomaly, their robust running background removed; sets dB and dG.
void RemovePassBackground(std::vector<AnomalyFrame>& pass, const Options& o);

// Median; reorders v. NaN for an empty v.
double Median(std::vector<double>& v);
// The weighted median of (value, weight) pairs; reorders them.
double WeightedMedian(std::vector<std::pair<double, double>>& vw);

inline double HorizontalDistance(const Vec3& a, const Vec3& b) {
  return std::hypot(a.x() - b.x(), a.y() - b.y());
}

}  // namespace tensorcal::locate::detail
