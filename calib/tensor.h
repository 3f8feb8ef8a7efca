// The gradient tensor (docs/spec.md#the-tensor) from four calibrated vectors.
#pragma once

#include <array>

#include "calib/model.h"

namespace tensorcal::calib {

// The six measured components (docs/spec.md#the-tensor; the paper's Tables 2 and 5),
// nT/m.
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
// Inline: it is the per-frame step of the processing path (rig/processor.cc),
// where the compiler can then overlap its square root with the next frame's work.
inline Tensor ComputeTensor(const std::array<Vec3, kSensors>& b, double baseline_m) {
  Tensor t;
  const double per_m = 1.0 / baseline_m;  // one division, not six
  const Vec3 dx = (b[0] - b[1]) * per_m;  // sensor 2 → 1 along x
  const Vec3 dy = (b[2] - b[3]) * per_m;  // sensor 4 → 3 along y
  t.measured = {dx.x(), dy.x(), dx.z(), dx.y(), dy.y(), dy.z()};
  t.bzz = -(dx.x() + dy.y());
  const double bxy = (dy.x() + dx.y()) / 2.0;
  t.g << dx.x(), bxy, dx.z(), bxy, dy.y(), dy.z(), dx.z(), dy.z(), t.bzz;
  t.centre = (b[0] + b[1] + b[2] + b[3]) / 4.0;
  t.tmi = t.centre.norm();
  return t;
}

}  // namespace tensorcal::calib
