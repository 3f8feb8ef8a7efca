// The joint fit's residuals with their analytic Jacobians: one definition that
// both solvers use (calib/joint_solver.cc directly, Ceres through the cost
// functions below).
//
// The sensor residual r = w·(raw − K·(b + Rᵀ·G·R·x) − i) is linear in K, i and b:
// ∂r_a/∂K_ac = −w·z_c with z = (field at the sensor, 1), ∂r/∂b = −w·K and
// ∂r/∂g = −w·K·Rᵀ·E_p·R·x for the five basis tensors E_p of the gradient
// (GradientFromParams). The posture's tie joins the TMI, (‖b‖ − F)/σ_F, and the
// gauge prior, (b − Rᵀ·f)/σ_g with platform angles, else (b − target)/σ_g. The
// autodiff functors of calib/residuals.h state the same model and are the test's
// oracle for these Jacobians (tests/residuals_test.cc).
//
//   JointSensorCost cost(&posture.raw[n], &rot, SensorPosition(n, d), &inv_sigma[n]);
//   problem.AddResidualBlock(&cost, nullptr, k[n].data(), g.data(), b.data());
//
// A common mistake: the cost functions hold pointers (reading, attitude, σ), not
// copies, so those must outlive the Problem; σ is read at every evaluation, so
// re-estimated noise levels take effect at the next solve without rebuilding.
#pragma once

#include <ceres/sized_cost_function.h>

#include <Eigen/Core>
#include <array>

#include "calib/model.h"
#include "calib/residuals.h"

namespace tensorcal::calib::detail {

inline constexpr int kJointGradientParams = 5;
using JointSensorBlock = std::array<double, kSensorParams>;
using Mat35 = Eigen::Matrix<double, 3, kJointGradientParams>;
using RowMajor3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

// Index in a sensor block of K's row a, column c (c = 3: the bias i_a).
constexpr int BlockIndex(int a, int c) { return c < 3 ? 3 * a + c : 9 + a; }

inline Mat3 GradientMatrix(const double* g) {
  Mat3 gl;
  GradientFromParams(g, gl.data());  // symmetric: row/column order alike
  return gl;
}

// ∂(field at the sensor)/∂g: Rᵀ·E_p·(R·x) for the five basis tensors E_p.
inline Mat35 GradientLever(const Mat3& rot, const Vec3& lever) {
  Mat35 e;
  e.col(0) << lever.x(), 0, -lever.z();
  e.col(1) << lever.y(), lever.x(), 0;
  e.col(2) << lever.z(), 0, lever.x();
  e.col(3) << 0, lever.y(), -lever.z();
  e.col(4) << 0, lever.z(), lever.y();
  return rot.transpose() * e;
}

// One sensor's reading in one posture: R (P → L), the lever R·x in L, the
// reading and its weight w = 1/σ.
struct SensorSite {
  const Vec3& raw;
  const Mat3& rot;
  Vec3 lever;
  double w;
};

// The residual, and (field_at_sensor not null) b + Rᵀ·G·R·x.
inline Vec3 SensorResidual(const SensorSite& s, const double* k, const Mat3& gl,
                           const Vec3& b, Vec3* field_at_sensor = nullptr) {
  const Vec3 bs = b + s.rot.transpose() * (gl * s.lever);
  if (field_at_sensor) *field_at_sensor = bs;
  const Vec3 i(k[9], k[10], k[11]);
  return s.w * (s.raw - Eigen::Map<const RowMajor3>(k) * bs - i);
}

// The residual and its Jacobians (jg only when gradient is true).
struct SensorTerms {
  Vec3 r;
  Eigen::Vector4d z;  // (field at the sensor, 1): ∂r_a/∂k(a, c) = −w·z_c
  Mat3 jb;            // ∂r/∂b = −w·K
  Mat35 jg;           // ∂r/∂g
};

inline void EvaluateSensor(const SensorSite& s, const double* k, const Mat3& gl,
                           const Vec3& b, bool gradient, SensorTerms* t) {
  Vec3 bs;
  t->r = SensorResidual(s, k, gl, b, &bs);
  t->z << bs, 1.0;
  t->jb = -s.w * Eigen::Map<const RowMajor3>(k);
  if (gradient) t->jg = t->jb * GradientLever(s.rot, s.lever);
}

// The TMI tie: (‖b‖ − F)·w_F, and ∂/∂b = w_F·b/‖b‖.
inline double TmiTerm(const Vec3& b, double tmi, double w, Vec3* jacobian = nullptr) {
  const double norm = b.norm();
  if (jacobian) *jacobian = (w / norm) * b;
  return (norm - tmi) * w;
}

// The gauge prior: (b − to)·w_g with to = Rᵀ·f (angles) or the target; its
// Jacobians are w_g·I (b) and −w_g·Rᵀ (f).
inline Vec3 GaugeTerm(const Vec3& b, const Vec3& to, double w) { return w * (b - to); }

// One sensor in one posture for Ceres: blocks k (12), g (5), b (3).
class JointSensorCost final
    : public ceres::SizedCostFunction<3, kSensorParams, kJointGradientParams, 3> {
 public:
  JointSensorCost(const Vec3* raw, const Mat3* rot, const Vec3& position,
                  const double* inv_sigma)
      : raw_(raw), rot_(rot), lever_(*rot * position), inv_sigma_(inv_sigma) {}

  bool Evaluate(const double* const* p, double* residuals,
                double** jacobians) const override {
    const SensorSite s{*raw_, *rot_, lever_, *inv_sigma_};
    const Mat3 gl = GradientMatrix(p[1]);
    const Eigen::Map<const Vec3> b(p[2]);
    Eigen::Map<Vec3> r(residuals);
    if (!jacobians) {
      r = SensorResidual(s, p[0], gl, b);
      return true;
    }
    SensorTerms t;
    EvaluateSensor(s, p[0], gl, b, jacobians[1] != nullptr, &t);
    r = t.r;
    if (jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 3, kSensorParams, Eigen::RowMajor>> jk(
          jacobians[0]);
      jk.setZero();
      for (int a = 0; a < 3; ++a) {
        for (int c = 0; c < 4; ++c) jk(a, BlockIndex(a, c)) = -s.w * t.z(c);
      }
    }
    if (jacobians[1]) {
      Eigen::Map<Eigen::Matrix<double, 3, kJointGradientParams, Eigen::RowMajor>> jg(
          jacobians[1]);
      jg = t.jg;
    }
    if (jacobians[2]) {
      Eigen::Map<RowMajor3> jb(jacobians[2]);
      jb = t.jb;
    }
    return true;
  }

 private:
  const Vec3* const raw_;
  const Mat3* const rot_;  // R, P → L
  const Vec3 lever_;       // R·x, m
  const double* const inv_sigma_;
};

// A posture's tie with platform angles, for Ceres: the TMI (1 residual), then the
// gauge (3). Blocks f (3), b (3).
class JointTieCost final : public ceres::SizedCostFunction<4, 3, 3> {
 public:
  JointTieCost(double tmi, const Mat3* rot, double inv_tmi_sigma, double inv_gauge_sigma)
      : tmi_(tmi), rot_(rot), wt_(inv_tmi_sigma), wg_(inv_gauge_sigma) {}

  bool Evaluate(const double* const* p, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Vec3> f(p[0]), b(p[1]);
    Vec3 jt;
    residuals[0] = TmiTerm(b, tmi_, wt_, &jt);
    Eigen::Map<Vec3>(residuals + 1) = GaugeTerm(b, rot_->transpose() * f, wg_);
    using Jac = Eigen::Map<Eigen::Matrix<double, 4, 3, Eigen::RowMajor>>;
    if (jacobians && jacobians[0]) {
      Jac jf(jacobians[0]);
      jf.row(0).setZero();
      jf.bottomRows<3>() = -wg_ * rot_->transpose();
    }
    if (jacobians && jacobians[1]) {
      Jac jb(jacobians[1]);
      jb.row(0) = jt.transpose();
      jb.bottomRows<3>() = wg_ * Mat3::Identity();
    }
    return true;
  }

 private:
  const double tmi_;
  const Mat3* const rot_;
  const double wt_, wg_;
};

// The same without platform angles: the gauge pulls b towards a target. Block b.
class JointTargetTieCost final : public ceres::SizedCostFunction<4, 3> {
 public:
  JointTargetTieCost(double tmi, const Vec3* target, double inv_tmi_sigma,
                     double inv_gauge_sigma)
      : tmi_(tmi), target_(target), wt_(inv_tmi_sigma), wg_(inv_gauge_sigma) {}

  bool Evaluate(const double* const* p, double* residuals,
                double** jacobians) const override {
    const Eigen::Map<const Vec3> b(p[0]);
    Vec3 jt;
    residuals[0] = TmiTerm(b, tmi_, wt_, &jt);
    Eigen::Map<Vec3>(residuals + 1) = GaugeTerm(b, *target_, wg_);
    if (jacobians && jacobians[0]) {
      Eigen::Map<Eigen::Matrix<double, 4, 3, Eigen::RowMajor>> jb(jacobians[0]);
      jb.row(0) = jt.transpose();
      jb.bottomRows<3>() = wg_ * Mat3::Identity();
    }
    return true;
  }

 private:
  const double tmi_;
  const Vec3* const target_;
  const double wt_, wg_;
};

}  // namespace tensorcal::calib::detail
