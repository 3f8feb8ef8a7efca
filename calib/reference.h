// Scalar calibration of one triaxial sensor against the total field
// (docs/spec.md#the-artificial-reference).
//
// Used for the artificial reference (the virtual centre sensor, ro = mean of the
// four raw vectors), and by the baseline methods that scalar-calibrate each
// sensor on its own. The linear 10-unknown fit gives a start; Ceres refines the
// 9 parameters on the geometric residual ‖Mo(r − io)‖ − F.
//
//   ScalarFitOptions opt;                      // defaults: refine + covariance
//   Result<ScalarFit> fit = FitScalar(ro, tmi, {}, opt);
//   Vec3 b_ref = fit->Apply(ro[k]);           // reference vector of posture k
//
// The reference frame this defines is the centre sensor's ideal orthogonal frame,
// not P: it differs from P by a fixed rotation that no scalar method can observe.
#pragma once

#include <array>
#include <span>

#include "calib/model.h"
#include "common/result.h"

namespace tensorcal::calib {

struct ScalarFitOptions {
  // Refine the linear solution by Levenberg–Marquardt
  // (docs/spec.md#the-artificial-reference, step 4).
  bool refine = true;
  // Estimate the 9 parameters' standard deviations (Ceres covariance).
  bool covariance = true;
  // LM iteration cap.
  int max_iterations = 50;
  // Directions of the linear system beyond this equilibrated condition number are
  // not determined by the postures: they keep the ideal sensor's values (unit
  // sphere, no bias) and the fit is flagged rank_deficient.
  double max_condition = 100;

  bool IsValid(std::string* error) const;
};

struct ScalarFit {
  Mat3 mo = Mat3::Identity();  // upper triangular, positive diagonal
  Vec3 io = Vec3::Zero();      // bias, nT
  SensorParams params;         // θ, φ, ψ, c, i of Mo, io (misalignment zero)
  // Standard deviations of params' θ..iz (rad, 1, nT) when computed.
  std::optional<std::array<double, 9>> stddev;
  double condition = 0.0;  // of the equilibrated linear system
  bool rank_deficient = false;
  bool converged = true;
  int iterations = 0;

  Vec3 Apply(const Vec3& r) const { return mo * (r - io); }
};

// Fits ‖Mo(raw_k − io)‖ = tmi_k. weights (optional, empty = all 1) scale each
// posture in the linear fit only; the refinement runs unweighted on postures with
// a positive weight.
Result<ScalarFit> FitScalar(std::span<const Vec3> raw, std::span<const double> tmi,
                            std::span<const double> weights,
                            const ScalarFitOptions& options);

// Linear scalar fit with the model linearised to first order (Zhang et al.):
// ‖r‖² + 2 rᵀE r − 2 iᵀr = F², E upper triangular, second-order terms dropped.
Result<ScalarFit> FitScalarFirstOrder(std::span<const Vec3> raw,
                                      std::span<const double> tmi);

}  // namespace tensorcal::calib
