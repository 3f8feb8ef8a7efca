// The gradient tensor of SPEC §5 from four calibrated vectors.
#pragma once

#include <array>

#include "calib/model.h"

namespace tensorcal::calib {

// The six measured components (SPEC §5; the paper's Tables 2 and 5), nT/m.
struct TensorComponents {
  double bxx = 0, bxy = 0, bxz = 0, byx = 0, byy = 0, byz = 0;
  std::array<double, 6> ToArray() const { return {bxx, bxy, bxz, byx, byy, byz}; }
};
inline constexpr std::array<const char*, 6> kTensorNames = {"Bxx", "Bxy", "Bxz",
                                                            "Byx", "Byy", "Byz"};

struct Tensor {
  TensorComponents measured;
  Mat3 g = Mat3::Zero();       // symmetric, trace-free: row i = ∂Bi/∂(x, y, z), nT/m
  double bzz = 0;              // −(Bxx + Byy)
  Vec3 centre = Vec3::Zero();  // b̂o = mean of the four vectors, nT
  double tmi = 0;              // ‖b̂o‖, nT
};

// b: calibrated vectors of sensors 1..4 in the output frame, nT; baseline in m.
Tensor ComputeTensor(const std::array<Vec3, kSensors>& b, double baseline_m);

}  // namespace tensorcal::calib
