// Small linear-algebra helpers shared by the fits (internal to calib/).
#pragma once

#include <Eigen/Core>
#include <vector>

namespace tensorcal::calib::detail {

// Solves the normal equations N·x = rhs after equilibrating N to unit diagonal.
// The `drop` smallest eigen-directions are always left out (a null direction the
// caller knows of), and so is any below λmax/max_condition² (truncated
// pseudo-inverse). Left-out directions keep the value of `prior` (the minimum-
// norm deviation from it; an empty prior is 0). condition receives the
// equilibrated design matrix's condition number (sqrt of N's) over the
// directions not dropped on purpose; truncated says whether any further ones
// were left out.
Eigen::VectorXd SolveNormal(const Eigen::MatrixXd& n, const Eigen::VectorXd& rhs,
                            double max_condition, double* condition, bool* truncated,
                            int drop = 0, const Eigen::VectorXd& prior = {});

// Median of v (copied; v may be empty → 0).
double Median(std::vector<double> v);

}  // namespace tensorcal::calib::detail
