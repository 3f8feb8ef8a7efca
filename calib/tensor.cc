// The gradient tensor of SPEC §5.
#include "calib/tensor.h"

namespace tensorcal::calib {

Tensor ComputeTensor(const std::array<Vec3, kSensors>& b, double baseline_m) {
  Tensor t;
  const Vec3 dx = (b[0] - b[1]) / baseline_m;  // sensor 2 → 1 along x
  const Vec3 dy = (b[2] - b[3]) / baseline_m;  // sensor 4 → 3 along y
  t.measured = {dx.x(), dy.x(), dx.z(), dx.y(), dy.y(), dy.z()};
  t.bzz = -(dx.x() + dy.y());
  const double bxy = (dy.x() + dx.y()) / 2.0;
  t.g << dx.x(), bxy, dx.z(), bxy, dy.y(), dy.z(), dx.z(), dy.z(), t.bzz;
  t.centre = (b[0] + b[1] + b[2] + b[3]) / 4.0;
  t.tmi = t.centre.norm();
  return t;
}

}  // namespace tensorcal::calib
