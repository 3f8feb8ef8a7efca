// The joint in-situ calibration: one maximum-likelihood fit of all 48 sensor
// parameters, the field at the array centre for every posture and the site
// gradient, with each sensor weighted by its own noise level.
//
// The paper's method assumes the four sensors see one field and averages them
// with equal weight. FitJoint models instead what each sensor reads,
//   r_nk = K_n·(b_k + R_kᵀ·G·R_k·x_n) + i_n + noise (σ_n),
// with b_k the centre field (tied to the magnetometer's TMI through its σ), G the
// site gradient (symmetric, trace-free, constant in the level frame L), R_k the
// platform attitude (P → L) and x_n the sensor's position on the planar cross.
// The posture vectors b_k are eliminated by the Schur complement (the joint
// solver of joint_solver.h), so cost and memory are linear in the number of
// postures.
//
//   JointStart start{artificial_sensors, artificial_reference};
//   JointFitOptions opt;
//   opt.baseline_m = 0.5;
//   Result<JointFit> fit = FitJoint(postures, weights, start, opt);
//
// The gradient is only estimated when every posture has platform angles; without
// them it is held at zero (gradient_estimated false) and FitJoint says whether the
// residuals show a gradient it could not model. A common mistake is to read the
// output frame as P: it is the artificial method's frame (the virtual centre
// sensor's ideal orthogonal frame), and frame_to_platform_deg says how far from P.
#pragma once

#include <array>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "calib/model.h"
#include "calib/posture.h"
#include "common/result.h"

namespace tensorcal::calib {

struct JointFitOptions {
  // Baseline d between opposite sensors, m (the sensors sit at ±d/2 on x and y).
  double baseline_m = 0.5;
  // Standard deviation of the magnetometer's TMI, nT: the weight of the tie
  // between each posture's centre field and its TMI.
  double tmi_sigma_nT = 0.1;
  // Standard deviation of the gauge prior, nT (see method.md): loose enough that
  // 1° of platform-angle noise does not bias the fit, tight enough to fix the
  // frame's rotation.
  double gauge_sigma_nT = 30.0;
  // Estimate the site gradient when every posture has platform angles.
  bool estimate_gradient = true;
  // Solves with the noise levels re-estimated in between, at the most.
  int noise_rounds = 4;
  // LM iteration cap of each solve.
  int max_iterations = 50;
  // Standard deviations of the parameters and the gradient's identifiability.
  bool covariance = true;
  // Solve with Ceres (DENSE_SCHUR over five residual blocks per posture with
  // the analytic Jacobians of calib/joint_costs.h) instead of the joint fit's
  // own LM (calib/joint_solver.h): the same cost and stopping rules, 2.5–5×
  // slower and ≈ 4 kB per posture (docs/performance.md); kept as the test's
  // oracle and the benches' baseline.
  bool ceres_solver = false;

  bool IsValid(std::string* error) const;
};

// Where the fit starts: the artificial method's solution, in its frame.
struct JointStart {
  std::array<SensorParams, kSensors> sensors;
  std::vector<Vec3> field;  // reference vector of every posture (unused ones too)
};

struct JointFit {
  std::array<SensorParams, kSensors> sensors;  // in the output frame
  std::optional<std::array<std::array<double, kSensorParams>, kSensors>> stddev;
  std::array<double, kSensors> noise_nT{};  // each sensor's noise per axis, raw
  bool gradient_estimated = false;
  Mat3 gradient_L = Mat3::Zero();   // nT/m, row i = ∂Bi/∂(x, y, z) in L
  std::optional<Mat3> gradient_sd;  // standard deviations of gradient_L
  double gradient_correlation = 0;  // largest |ρ| of a component and a sensor's
  std::string gradient_confounded;  // ... parameter, e.g. "Gzz with sensor 3 iz"
  // Without platform angles: the gradient the residuals of opposite sensors
  // show (nT/m) and its significance (standard errors; > 4 is a finding).
  double unmodelled_gradient_nT_per_m = 0;
  double unmodelled_z = 0;
  double frame_to_platform_deg = 0;            // rotation of the output frame from P
  Mat3 platform_to_output = Mat3::Identity();  // b_out = this·b_P (with angles)
  std::vector<Vec3> field;                     // centre field per posture, output frame
  // The parameters the postures do not determine, in words, one entry per sensor
  // (e.g. "sensor 1 cz, iz"), the gradient or the gauge field: the fit left them
  // where the start had them. Empty when the postures determine every parameter.
  std::vector<std::string> undetermined;
  bool converged = true;
  int iterations = 0;  // LM iterations over all solves
  int solves = 0;      // LM solves: one per noise round
  // Wall time of the fit's parts, ms (Calibrate's SolvePhases quotes them).
  double identify_ms = 0, lm_ms = 0, noise_ms = 0, covariance_ms = 0;
};

// Fits the postures with weights > 0 (weights empty: all). Where the postures do
// not determine every parameter (rotations about one axis, a small cone, a head
// whose output is constant) it runs the reduced fit: the undetermined directions,
// found from the information at the start, and a dead head's whole forward map
// stay at the start's values, and JointFit::undetermined names them. Errors when
// a sensor's forward map turns singular all the same (and, with ceres_solver, the
// oracle fits the full problem as it is).
Result<JointFit> FitJoint(std::span<const Posture> postures,
                          std::span<const double> weights, const JointStart& start,
                          const JointFitOptions& options);

}  // namespace tensorcal::calib
