// Ceres plumbing shared by the fits: solver options and covariance (internal).
#pragma once

#include <ceres/ceres.h>

#include <optional>
#include <vector>

namespace tensorcal::calib::detail {

// Quiet single-threaded LM options tuned for the tiny dense problems of calib/.
ceres::Solver::Options LmOptions(int max_iterations);

// Covariance of the problem's one parameter block, scaled by the residual
// variance σ² = 2·cost/(m − n); nullopt when it is rank deficient.
// Up to kDenseCovarianceResiduals residuals this is ceres::Covariance (dense
// SVD). Beyond, Ceres' dense SVD and sparse QR of the whole Jacobian cost far
// more than the fit itself, so the same (JᵀJ)⁻¹ is formed from the Jacobian that
// Problem::Evaluate returns and inverted by eigendecomposition, with the same
// rank test.
inline constexpr int kDenseCovarianceResiduals = 5000;
std::optional<std::vector<double>> BlockCovariance(ceres::Problem* problem, double* block,
                                                   int size, double final_cost,
                                                   int residuals);

}  // namespace tensorcal::calib::detail
