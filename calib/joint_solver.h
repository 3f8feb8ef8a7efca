// The joint fit's own Levenberg–Marquardt solver: analytic Jacobians and the
// Schur complement of the posture fields, formed posture by posture (internal).
//
// The joint problem (calib/joint.h) has per posture five small residual blocks
// over one field vector b_k and at most 56 global parameters. Ceres' DENSE_SCHUR
// solves it from the same analytic Jacobians (calib/joint_costs.h), but with
// mixed residual block sizes (so none of its template-specialised Schur
// eliminators applies), a block-sparse Jacobian that stores the 3×12 sensor
// blocks of which 12 entries are non-zero (≈ 4 kB per posture, zeroed at every
// evaluation) and its problem rebuilt at every noise round, it spends ≈ 70 µs of
// CPU per posture at 100 000 (docs/performance.md). Here the reduced (Schur)
// system is accumulated with the posture terms batched into one rank update of
// the 56×56 matrix, and nothing is stored per posture but its field. The cost,
// steps and stopping rules are Ceres' LM ones (Jacobi-scaled damping, the same
// tolerances), so the optimum is the same.
//
//   JointModel m{...};  JointUnknowns x{k, g, f, b};
//   JointLmResult r = SolveJointLm(m, 50, x);
//
// A common mistake: m holds spans, not copies, so the postures, indices and
// attitudes must outlive it; its inv_sigma is a copy, so re-estimated noise
// levels must be copied in before the next call.
#pragma once

#include <Eigen/Core>
#include <array>
#include <span>
#include <vector>

#include "calib/joint_costs.h"
#include "calib/model.h"
#include "calib/posture.h"

namespace tensorcal::calib::detail {

// What the joint fit sees (the residuals of calib/joint_costs.h), one entry per
// fitted posture.
struct JointModel {
  std::span<const Posture> postures;      // the whole set
  std::span<const size_t> used;           // index into postures of each fitted one
  std::span<const Mat3> rot;              // R_k (P → L) of each fitted posture
  std::span<const Vec3> target;           // without angles: gauge target per posture
  std::array<Vec3, kSensors> position{};  // sensor positions in P, m
  bool angles = false;        // gauge b ≈ Rᵀ·f with f a parameter, else b ≈ target
  bool gradient = false;      // the gradient is a parameter (else held where it is)
  double inv_tmi_sigma = 10;  // 1/σ of the TMI tie, 1/nT
  double inv_gauge_sigma = 0.1;              // 1/σ of the gauge prior, 1/nT
  std::array<double, kSensors> inv_sigma{};  // each sensor's weight, 1/nT
  // The reduced fit of postures that do not determine every global parameter:
  // the steps are confined to these columns' span (global × r), and the other
  // directions stay where they start. Empty: every direction is free.
  Eigen::MatrixXd free;
};

// The unknowns, held by the caller and updated in place.
struct JointUnknowns {
  std::array<JointSensorBlock, kSensors>& k;  // forward maps (K row-major, i)
  std::array<double, kJointGradientParams>& g;
  Vec3& f;               // gauge field in L (with angles)
  std::vector<Vec3>& b;  // centre field of each fitted posture
};

// The reduced (Schur) system at a point, from one pass over the postures, and the
// sums the noise levels are re-estimated from.
struct JointSystem {
  Eigen::MatrixXd u, s;     // J_θᵀJ_θ and Σ_k W_k·V_k⁻¹·W_kᵀ (both whole)
  Eigen::VectorXd g, e;     // J_θᵀr and Σ_k W_k·V_k⁻¹·g_bk
  double cost = 0;          // ½·Σ r²
  double max_gradient = 0;  // of every parameter, fields included
  std::array<double, kSensors> rss{};  // Σ_k ‖raw − K·s − i‖² per sensor, unweighted
  Mat3 v_inv_sum = Mat3::Zero();  // Σ_k V_k⁻¹, for the sensors' leverages
  // JᵀJ of the global parameters with every posture field eliminated: U − S.
  Eigen::MatrixXd Information() const { return u - s; }
};

struct JointLmResult {
  bool converged = false;
  int iterations = 0;  // accepted and rejected steps
  double cost = 0;     // ½·Σ r² at the end
  JointSystem last;    // the system at the end point, with the model's weights
};

// The system at x.
JointSystem JointReduce(const JointModel& m, JointUnknowns x);

// Levenberg–Marquardt from x, at most max_iterations steps; `start`, when given,
// is JointReduce(m, x) already made (it is moved from).
JointLmResult SolveJointLm(const JointModel& m, int max_iterations, JointUnknowns x,
                           JointSystem* start = nullptr);

// Number of global parameters: 48 sensor ones, the gradient's 5 when it is a
// parameter, then f's 3 with angles (the column order of ReducedInformation).
int JointGlobalSize(const JointModel& m);

// JᵀJ of the global parameters with every posture field eliminated, at x.
Eigen::MatrixXd JointReducedInformation(const JointModel& m, JointUnknowns x);

}  // namespace tensorcal::calib::detail
