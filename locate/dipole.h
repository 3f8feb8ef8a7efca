// The field of a buried magnetic dipole, and the frames a target is located in
// (docs/targets.md): east-north-up (ENU) with the origin on the ground surface,
// the level frame L (north, east, down) and the platform frame P.
//
//   Vec3 b = DipoleField(r, p, m);   // nT at r from a moment m (A·m²) at p, ENU
//   Mat3 R = PlatformToEnu(heading_deg, roll_deg, pitch_deg);
//   Vec3 s1 = centre + R * SensorOffset(0, 0.5);
#pragma once

#include <array>

#include "calib/model.h"

namespace tensorcal::locate {

using calib::Mat3;
using calib::Vec3;

// Four zero vectors (an Eigen vector is not zeroed by value-initialisation).
inline std::array<Vec3, 4> Zeros4() {
  return {Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), Vec3::Zero()};
}

// μ0/(4π) in T·m/A, times 1e9 for nT.
inline constexpr double kDipoleNt = 1e-7 * 1e9;

// B = μ0/(4π) · (3 d (d·m)/|d|⁵ − m/|d|³), d = r − p; r, p in m, m in A·m², nT.
// Any right-handed frame, as long as r, p and m are in the same one.
inline Vec3 DipoleField(const Vec3& r, const Vec3& p, const Vec3& m) {
  const Vec3 d = r - p;
  const double d2 = d.squaredNorm();
  const double inv = 1.0 / std::sqrt(d2);
  const double inv3 = inv * inv * inv;
  return kDipoleNt * (3.0 * d * d.dot(m) * inv3 / d2 - m * inv3);
}

// The gradient tensor of DipoleField at r, nT/m, row i = ∂Bi/∂(x, y, z):
// symmetric and trace-free.
inline Mat3 DipoleGradient(const Vec3& r, const Vec3& p, const Vec3& m) {
  const Vec3 d = r - p;
  const double d2 = d.squaredNorm();
  const double inv5 = 1.0 / (d2 * d2 * std::sqrt(d2));
  const double dm = d.dot(m);
  Mat3 g = (d * m.transpose() + m * d.transpose() + dm * Mat3::Identity() -
            5.0 * dm / d2 * d * d.transpose());
  return 3.0 * kDipoleNt * inv5 * g;
}

// L = (north, east, down) to ENU, and back (the same matrix).
inline Mat3 LevelToEnu() {
  Mat3 t;
  t << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  return t;
}

// The rotation from the platform frame P to ENU for an attitude: heading is the
// azimuth of the platform x axis from north, clockwise; roll and pitch as in the
// level frame's R = Rz(heading)·Ry(pitch)·Rx(roll), degrees.
inline Mat3 PlatformToEnu(double heading_deg, double roll_deg = 0, double pitch_deg = 0) {
  return LevelToEnu() * calib::Rz(heading_deg * calib::kDeg) *
         calib::Ry(pitch_deg * calib::kDeg) * calib::Rx(roll_deg * calib::kDeg);
}

// Sensor n's (0-based) position in P for the planar cross of baseline d, m.
inline Vec3 SensorOffset(int n, double baseline_m) {
  const double h = baseline_m / 2;
  static constexpr std::array<std::array<double, 2>, 4> kXY = {
      {{1, 0}, {-1, 0}, {0, 1}, {0, -1}}};
  return Vec3(kXY[n][0] * h, kXY[n][1] * h, 0);
}

}  // namespace tensorcal::locate
