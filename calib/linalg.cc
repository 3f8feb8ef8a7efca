// Small linear-algebra helpers shared by the fits.
#include "calib/linalg.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <vector>

namespace tensorcal::calib::detail {

Eigen::VectorXd SolveNormal(const Eigen::MatrixXd& n, const Eigen::VectorXd& rhs,
                            double max_condition, double* condition, bool* truncated,
                            int drop, const Eigen::VectorXd& prior) {
  const Eigen::Index dim = n.rows();
  Eigen::VectorXd d(dim);
  for (Eigen::Index j = 0; j < dim; ++j) {
    d(j) = n(j, j) > 0 ? 1.0 / std::sqrt(n(j, j)) : 1.0;
  }
  const Eigen::MatrixXd ne = d.asDiagonal() * n * d.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(ne);
  const Eigen::VectorXd& lambda = es.eigenvalues();  // ascending
  const double lmax = std::max(lambda(dim - 1), 0.0);
  const double lmin = std::max(lambda(drop), 0.0);
  *condition = lmin > 0 ? std::sqrt(lmax / lmin) : INFINITY;
  const double floor = lmax / (max_condition * max_condition);
  *truncated = false;
  Eigen::VectorXd inv(dim);
  for (Eigen::Index j = 0; j < dim; ++j) {
    if (j < drop) {
      inv(j) = 0.0;
    } else if (lambda(j) > floor && lambda(j) > 0) {
      inv(j) = 1.0 / lambda(j);
    } else {
      inv(j) = 0.0;
      *truncated = true;
    }
  }
  const Eigen::MatrixXd& v = es.eigenvectors();
  const Eigen::VectorXd x0 = prior.size() == dim ? prior : Eigen::VectorXd::Zero(dim);
  const Eigen::VectorXd r = rhs - n * x0;
  const Eigen::VectorXd y =
      v * (inv.asDiagonal() * (v.transpose() * (d.asDiagonal() * r)));
  return x0 + d.asDiagonal() * y;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  const double hi = *mid;
  const double lo = *std::max_element(v.begin(), mid);
  return (lo + hi) / 2.0;
}

}  // namespace tensorcal::calib::detail
