// Ceres residual functors: the two fits of the paper's method (a posture chunk per
// residual block) and the joint maximum-likelihood fit (one posture per block).
//
// The chunked functors hold a chunk of postures (pointers into arrays the caller
// keeps alive for the Problem's lifetime) and write one residual per posture and
// component. Chunking keeps Ceres' per-block overhead small at 100 000 postures.
// The joint fit's functors each touch one posture's field vector, because the
// Schur elimination of those vectors needs every residual block to hold at most
// one of them. Both joint solvers use the analytic cost functions of
// calib/joint_costs.h instead; these functors state the model once more, by
// autodiff, as the oracle of those Jacobians (tests/residuals_test.cc).
#pragma once

#include <cmath>
#include <span>

#include "calib/model.h"

namespace tensorcal::calib {

// ‖Mo·(ro_k − io)‖ − F_k for the scalar (reference) fit
// (docs/spec.md#the-artificial-reference). Parameters q[9]: Mo's upper triangle (m00,
// m01, m02, m11, m12, m22), then io.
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

// T·M·(u_k − s_k·i) − c_k for the 12-parameter fit (docs/spec.md#the-12-parameter-fit).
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

// The 12-parameter fit with the sensor's temperature coefficients, for a
// posture chunk: T·M·((r_k − i − k_i·dT_k) ⊘ (1 + k_c·dT_k)) − c_k, i.e. the
// reading taken back to T₀ and corrected as in VectorResidual. Parameters p[18]:
// SensorParams::ToArray order, then k_c x, y, z in ppm/°C (so that every column of
// the Jacobian has a similar size) and k_i x, y, z in nT/°C.
struct TemperatureVectorResidual {
  TemperatureVectorResidual(std::span<const Vec3> raw, std::span<const double> dt,
                            std::span<const Vec3> c)
      : raw_(raw), dt_(dt), c_(c) {}

  template <typename T>
  bool operator()(const T* p, T* residuals) const {
    T g[9];
    CalibrationMatrixT(p, g);
    for (size_t k = 0; k < raw_.size(); ++k) {
      const T dt(dt_[k]);
      T d[3];
      for (int a = 0; a < 3; ++a) {
        d[a] = (T(raw_[k][a]) - p[6 + a] - p[15 + a] * dt) /
               (T(1) + p[12 + a] * T(1e-6) * dt);
      }
      for (int a = 0; a < 3; ++a) {
        residuals[3 * k + a] =
            g[3 * a] * d[0] + g[3 * a + 1] * d[1] + g[3 * a + 2] * d[2] - T(c_[k][a]);
      }
    }
    return true;
  }

  const std::span<const Vec3> raw_;
  const std::span<const double> dt_;  // T − T₀ per posture, °C
  const std::span<const Vec3> c_;
};

// The scalar (reference) fit with temperature coefficients of the virtual centre
// sensor: ‖Mo·((ro_k − io − k_i·dT_k) ⊘ (1 + k_c·dT_k))‖ − F_k. q[9] as in
// ScalarResidual; t[6]: k_c in ppm/°C, then k_i in nT/°C. The sensors' common
// drift shows only here: the vector fits against this reference cannot see it.
struct TemperatureScalarResidual {
  TemperatureScalarResidual(std::span<const Vec3> raw, std::span<const double> dt,
                            std::span<const double> tmi)
      : raw_(raw), dt_(dt), tmi_(tmi) {}

  template <typename T>
  bool operator()(const T* q, const T* t, T* residuals) const {
    for (size_t k = 0; k < raw_.size(); ++k) {
      const T dt(dt_[k]);
      T d[3];
      for (int a = 0; a < 3; ++a) {
        d[a] = (T(raw_[k][a]) - q[6 + a] - t[3 + a] * dt) / (T(1) + t[a] * T(1e-6) * dt);
      }
      const T u0 = q[0] * d[0] + q[1] * d[1] + q[2] * d[2];
      const T u1 = q[3] * d[1] + q[4] * d[2];
      const T u2 = q[5] * d[2];
      using std::sqrt;
      residuals[k] = sqrt(u0 * u0 + u1 * u1 + u2 * u2) - T(tmi_[k]);
    }
    return true;
  }

  const std::span<const Vec3> raw_;
  const std::span<const double> dt_;  // T − T₀ per posture, °C
  const std::span<const double> tmi_;
};

// The site gradient in L from its 5 free parameters (symmetric, trace-free):
// g = (Gxx, Gxy, Gxz, Gyy, Gyz), Gzz = −Gxx − Gyy. Row-major out[9], nT/m.
template <typename T>
void GradientFromParams(const T* g, T* out) {
  out[0] = g[0];
  out[1] = g[1];
  out[2] = g[2];
  out[3] = g[1];
  out[4] = g[3];
  out[5] = g[4];
  out[6] = g[2];
  out[7] = g[4];
  out[8] = -g[0] - g[3];
}

// One sensor's raw reading in one posture of the joint fit, in raw units:
//   (r − K·(b + Rᵀ·G·R·x) − i) / σ
// The sensor block k[12] is the forward map K = C·A·Tᵀ (row-major, 9) and the bias
// i (3): the model is bilinear in them, so no trigonometry runs per posture, and
// K ↦ (θ, φ, ψ, c, α, β, γ) is a bijection onto det K > 0 (sensor_fit.cc), so the
// optimum is that of the 12 physical parameters. g[5]: the site gradient in L
// (GradientFromParams); b[3]: the field at the array centre in P. R (P → L) and x
// (the sensor's position in P, m) are the posture's and the layout's; σ is read
// through a pointer so the noise can be re-estimated between solves.
struct JointSensorResidual {
  JointSensorResidual(const Vec3& raw, const Mat3& rot, const Vec3& pos,
                      const double* inv_sigma)
      : raw_(raw), rot_(rot), lever_(rot * pos), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* k, const T* g, const T* b, T* residuals) const {
    T gl[9];
    GradientFromParams(g, gl);
    T dl[3];  // G·(R·x): the field difference at the sensor, in L
    for (int a = 0; a < 3; ++a) {
      dl[a] = gl[3 * a] * lever_.x() + gl[3 * a + 1] * lever_.y() +
              gl[3 * a + 2] * lever_.z();
    }
    T bs[3];  // b + Rᵀ·dl: the field at the sensor, in P
    for (int a = 0; a < 3; ++a) {
      bs[a] = b[a] + rot_(0, a) * dl[0] + rot_(1, a) * dl[1] + rot_(2, a) * dl[2];
    }
    const T w(*inv_sigma_);
    for (int a = 0; a < 3; ++a) {
      const T pred =
          k[3 * a] * bs[0] + k[3 * a + 1] * bs[1] + k[3 * a + 2] * bs[2] + k[9 + a];
      residuals[a] = (T(raw_[a]) - pred) * w;
    }
    return true;
  }

  const Vec3 raw_;
  const Mat3 rot_;    // R, P → L
  const Vec3 lever_;  // R·x, m
  const double* const inv_sigma_;
};

// The magnetometer's TMI against the field at the array centre: (‖b‖ − F)/σ.
struct TmiResidual {
  TmiResidual(double tmi, double inv_sigma) : tmi_(tmi), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* b, T* residuals) const {
    using std::sqrt;
    residuals[0] =
        (sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2]) - T(tmi_)) * T(inv_sigma_);
    return true;
  }

  const double tmi_;
  const double inv_sigma_;
};

// The joint fit's gauge with platform angles: a loose prior tying the centre field
// to the platform angles times one constant field vector f (in L),
// (b − Rᵀ·f)/σ. With σ of tens of nT it fixes the output frame's rotation (which
// no other residual does in a uniform field) without forcing the angles' noise
// onto the fit.
struct AttitudePriorResidual {
  AttitudePriorResidual(const Mat3& rot, double inv_sigma)
      : rot_(rot), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* f, const T* b, T* residuals) const {
    for (int a = 0; a < 3; ++a) {
      const T pred = rot_(0, a) * f[0] + rot_(1, a) * f[1] + rot_(2, a) * f[2];
      residuals[a] = (b[a] - pred) * T(inv_sigma_);
    }
    return true;
  }

  const Mat3 rot_;  // R, P → L
  const double inv_sigma_;
};

// The gauge without platform angles: a loose prior (b − b_ref)/σ towards a given
// vector (the artificial reference), which fixes the frame to that reference's.
struct VectorPriorResidual {
  VectorPriorResidual(const Vec3& target, double inv_sigma)
      : target_(target), inv_sigma_(inv_sigma) {}

  template <typename T>
  bool operator()(const T* b, T* residuals) const {
    for (int a = 0; a < 3; ++a) residuals[a] = (b[a] - T(target_[a])) * T(inv_sigma_);
    return true;
  }

  const Vec3 target_;
  const double inv_sigma_;
};

}  // namespace tensorcal::calib
