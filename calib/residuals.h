// Ceres residual functors for the two fits: a posture chunk per residual block.
//
// Each functor holds a chunk of postures (pointers into arrays the caller keeps
// alive for the Problem's lifetime) and writes one residual per posture and
// component. Chunking keeps Ceres' per-block overhead small at 100 000 postures.
#pragma once

#include <cmath>
#include <span>

#include "calib/model.h"

namespace tensorcal::calib {

// ‖Mo·(ro_k − io)‖ − F_k for the scalar (reference) fit of SPEC §3.
// Parameters q[9]: Mo's upper triangle (m00, m01, m02, m11, m12, m22), then io.
struct ScalarResidual {
  ScalarResidual(std::span<const Vec3> raw, std::span<const double> tmi)
      : raw_(raw), tmi_(tmi) {}

  template <typename T>
  bool operator()(const T* q, T* residuals) const {
    for (size_t k = 0; k < raw_.size(); ++k) {
      const T x = T(raw_[k].x()) - q[6];
      const T y = T(raw_[k].y()) - q[7];
      const T z = T(raw_[k].z()) - q[8];
      const T u0 = q[0] * x + q[1] * y + q[2] * z;
      const T u1 = q[3] * y + q[4] * z;
      const T u2 = q[5] * z;
      using std::sqrt;
      residuals[k] = sqrt(u0 * u0 + u1 * u1 + u2 * u2) - T(tmi_[k]);
    }
    return true;
  }

  const std::span<const Vec3> raw_;
  const std::span<const double> tmi_;
};

// T·M·(u_k − s_k·i) − c_k for the 12-parameter fit of SPEC §4.
// For a real posture u = r (raw), s = 1, c = b_ref. FitSensor instead passes the
// four "virtual postures" of the exact moment compression (sensor_fit.cc), for
// which s ≠ 1. Parameters p[12] in SensorParams::ToArray order (angles in rad).
struct VectorResidual {
  VectorResidual(std::span<const Vec3> u, std::span<const double> s,
                 std::span<const Vec3> c)
      : u_(u), s_(s), c_(c) {}

  template <typename T>
  bool operator()(const T* p, T* residuals) const {
    T g[9];
    CalibrationMatrixT(p, g);
    for (size_t k = 0; k < u_.size(); ++k) {
      const T sk = s_.empty() ? T(1) : T(s_[k]);
      const T x = T(u_[k].x()) - sk * p[6];
      const T y = T(u_[k].y()) - sk * p[7];
      const T z = T(u_[k].z()) - sk * p[8];
      residuals[3 * k + 0] = g[0] * x + g[1] * y + g[2] * z - T(c_[k].x());
      residuals[3 * k + 1] = g[3] * x + g[4] * y + g[5] * z - T(c_[k].y());
      residuals[3 * k + 2] = g[6] * x + g[7] * y + g[8] * z - T(c_[k].z());
    }
    return true;
  }

  const std::span<const Vec3> u_;
  const std::span<const double> s_;  // empty: all 1
  const std::span<const Vec3> c_;
};

}  // namespace tensorcal::calib
