// How well a method's 48 parameters match the true ones, for `tensorcal
// compare` (the paper's Table 3): a scalar reference cannot observe the one
// rotation U between its output frame and the platform's, so the misalignments
// are compared after removing the best U (orthogonal Procrustes over the four
// sensors' misalignment matrices).
//
//   const calib::Mat3 u = calib::FrameRotation(estimated, truth);
//   calib::ParameterAccuracy a = calib::CompareParameters(estimated, truth);
//   // a.pmea_aligned: PMEA of all 48 once U is taken out
#pragma once

#include <array>

#include "calib/model.h"

namespace tensorcal::calib {

using SensorSet = std::array<SensorParams, kSensors>;

// U = argmax Σ_n tr(T_nᵀ·U·T̂_n): the rotation that takes the estimated
// misalignments T̂_n closest to the true T_n.
Mat3 FrameRotation(const SensorSet& estimated, const SensorSet& truth);

// The estimated parameters with U applied to each sensor's misalignment.
SensorSet AlignFrame(const SensorSet& estimated, const Mat3& u);

struct ParameterAccuracy {
  double pmea_all = 100;        // PMEA over all 48 parameters, %
  double pmea_aligned = 100;    // ... after removing FrameRotation, %
  double pmea_intrinsic = 100;  // over the 36 intrinsic ones (θ, φ, ψ, c, i), %
  double relative_misalignment_deg = 0;  // worst pair of sensors' relative error
};
ParameterAccuracy CompareParameters(const SensorSet& estimated, const SensorSet& truth);

}  // namespace tensorcal::calib
