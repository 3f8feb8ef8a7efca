// The 12-parameter fit of one sensor against a vector reference
// (docs/spec.md#the-12-parameter-fit).
//
// The closed-form start solves b_ref = G·r + h by linear least squares and
// decomposes G = T·M (QR). Because (θ, φ, ψ, c, α, β, γ) ↦ T·M covers every G
// with det G > 0 exactly once, that start is already the unweighted least-squares
// optimum; Levenberg–Marquardt (Ceres) then confirms it in one or two iterations
// and yields the Jacobian for the covariance. Robust (re)weighting is done by
// iteratively reweighted closed-form fits, which is exact for the same reason.
//
//   VectorFitOptions opt;
//   Result<VectorFit> fit = FitSensor(raw, ref, {}, opt);
//   if (!fit) ...  // e.g. "det G < 0: an axis is wired with the wrong sign"
#pragma once

#include <array>
#include <optional>
#include <span>

#include "calib/model.h"
#include "calib/posture.h"
#include "common/result.h"

namespace tensorcal::calib {

// A left-handed affine fit (det G < 0) is reported as a wiring fault only when the
// postures determine it at least this well; beyond, FitSensor holds the poorly
// determined directions at the ideal sensor's until G is right-handed.
inline constexpr double kWiringMaxCondition = 30;

struct VectorFitOptions {
  // Run Levenberg–Marquardt from the closed-form start.
  bool refine = true;
  // Estimate the 12 parameters' standard deviations (Ceres covariance).
  bool covariance = true;
  // LM iteration cap.
  int max_iterations = 50;
  // A left-handed fit at most this well conditioned is an error (a wiring fault);
  // 0 when the reference itself is undetermined, whose own distortion can turn a
  // fit left-handed: every left-handed fit is then held (see FitSensor).
  double wiring_max_condition = kWiringMaxCondition;

  bool IsValid(std::string* error) const;
};

struct VectorFit {
  SensorParams params;
  std::optional<std::array<double, kSensorParams>> stddev;  // rad, 1, nT
  double condition = 0.0;       // of the equilibrated affine system
  bool rank_deficient = false;  // some directions held at the ideal sensor's
  double rms = 0.0;             // RMS residual per component, nT
  bool converged = true;
  int iterations = 0;
};

// Weighted second moments of z = [(r − r̄)/s; 1] and b_ref: all that the
// least-squares cost Σ w‖G·r + h − b‖² depends on.
struct AffineMoments {
  Vec3 mean = Vec3::Zero();                      // r̄
  double scale = 1.0;                            // s: RMS distance of r from r̄
  Eigen::Matrix4d zz = Eigen::Matrix4d::Zero();  // Σ w z zᵀ
  Eigen::Matrix<double, 4, 3> zb = Eigen::Matrix<double, 4, 3>::Zero();  // Σ w z bᵀ
  double count = 0;                                                      // Σ w
  size_t used = 0;  // postures with w > 0
};
AffineMoments Moments(std::span<const Vec3> raw, std::span<const Vec3> ref,
                      std::span<const double> weights);

// Closed-form weighted affine fit b_ref ≈ G·r + h. weights empty = all 1.
// Directions beyond max_condition (equilibrated) keep the ideal sensor's values
// (G = I, h = 0) and set rank_deficient.
inline constexpr double kAffineMaxCondition = 100;
struct AffineFit {
  Mat3 g = Mat3::Identity();
  Vec3 h = Vec3::Zero();
  double condition = 0.0;
  bool rank_deficient = false;
};
AffineFit FitAffine(const AffineMoments& m, double max_condition = kAffineMaxCondition);
AffineFit FitAffine(std::span<const Vec3> raw, std::span<const Vec3> ref,
                    std::span<const double> weights);

// Fits the 12 parameters. weights (empty = all 1) multiply each posture's squared
// residual; postures with weight 0 are left out. Postures that do not determine
// them (rotations about one axis, a head whose output is constant) give a
// rank-deficient fit, not an error; a left-handed fit from postures that do
// determine it (VectorFitOptions::wiring_max_condition) is one: a wiring fault.
Result<VectorFit> FitSensor(std::span<const Vec3> raw, std::span<const Vec3> ref,
                            std::span<const double> weights,
                            const VectorFitOptions& options);

// How much each sensor's readings vary over the postures with weight > 0 (empty:
// all) against the liveliest sensor's: per principal axis of the readings (least
// to most varying), the ratio of the spreads, and the least of the three. A dead
// head or axis (constant output) is near 0 while the others see the field turn;
// rotations about one axis give every sensor the same small least spread, so no
// sensor looks dead for them.
std::array<double, kSensors> OutputSpreadRatio(std::span<const Posture> postures,
                                               std::span<const double> weights);
// Below this ratio a sensor's output counts as constant: its parameters are not
// determined by the postures, whatever the plan.
inline constexpr double kDeadOutputRatio = 0.01;

// Rotation R minimising Σ‖R·a_k − b_k‖² (orthogonal Procrustes, det R = +1).
Mat3 FitRotation(std::span<const Vec3> a, std::span<const Vec3> b,
                 std::span<const double> weights);

}  // namespace tensorcal::calib
