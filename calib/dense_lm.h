// Levenberg–Marquardt for the small dense fits whose normal equations one pass
// over the data forms (internal): the temperature fits of temperature.h.
//
// Ceres' LM builds a Jacobian of 3 rows per posture and forms JᵀJ from it; with
// its autodiff over 18 parameters that was 5 s of a 100 000-posture calibration.
// Here the caller forms JᵀJ and Jᵀr itself from moments of the data, once per
// trial point (the trial's equations serve the next step when it is accepted), and
// this runs Ceres' step control: Jacobi-scaled damping, the trust region's
// updates, and the tolerances of ceres_util.h's LmOptions.
//
//   NormalEquationsFn f = [&](const Eigen::VectorXd& x, NormalEquations* ne) {...};
//   DenseLmResult r = SolveDenseLm(f, x0, 50);
//   std::optional<Eigen::MatrixXd> cov = DenseCovariance(r.at_x);
#pragma once

#include <Eigen/Core>
#include <functional>
#include <optional>

namespace tensorcal::calib::detail {

// Ceres' LM step control (Solver::Options defaults), which the own LMs of the
// joint and temperature fits follow, so that they step as Ceres would; their
// stopping tolerances are their own.
namespace lm_step {
constexpr double kInitialLambda = 1e-4;  // 1 / initial_trust_region_radius
constexpr double kMinLambda = 1e-16;     // 1 / max_trust_region_radius
constexpr double kMaxLambda = 1e32;      // 1 / min_trust_region_radius
constexpr double kMinDiagonal = 1e-6, kMaxDiagonal = 1e32;
constexpr double kMinRelativeDecrease = 1e-3;
}  // namespace lm_step

struct NormalEquations {
  double cost = 0;    // ½·Σ r²
  Eigen::MatrixXd h;  // JᵀJ
  Eigen::VectorXd g;  // Jᵀr
  int residuals = 0;  // rows of J
};

// Forms the normal equations at x; false when the model cannot be evaluated
// there (the step is then rejected).
using NormalEquationsFn = std::function<bool(const Eigen::VectorXd& x, NormalEquations*)>;

struct DenseLmResult {
  Eigen::VectorXd x;
  NormalEquations at_x;  // at the solution
  bool converged = false;
  int iterations = 0;  // accepted and rejected steps
};

// LM from x0, at most max_iterations steps; at_x.residuals is 0 when x0 cannot
// be evaluated.
DenseLmResult SolveDenseLm(const NormalEquationsFn& f, Eigen::VectorXd x0,
                           int max_iterations);

// σ²·(JᵀJ)⁻¹ with σ² = 2·cost/(m − n); nullopt when JᵀJ is rank deficient (its
// least eigenvalue ≤ 1e-14 of the largest, Ceres' dense-SVD test).
std::optional<Eigen::MatrixXd> DenseCovariance(const NormalEquations& ne);

}  // namespace tensorcal::calib::detail
