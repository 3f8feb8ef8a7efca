// Ceres plumbing shared by the fits.
#include "calib/ceres_util.h"

#include <Eigen/Eigenvalues>

namespace tensorcal::calib::detail {

ceres::Solver::Options LmOptions(int max_iterations) {
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // Jacobi-scaled normal equations: the blocks are ≤ 12 parameters, and forming
  // JᵀJ is several times cheaper than a QR of a 100 000-row Jacobian.
  o.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  o.max_num_iterations = max_iterations;
  o.function_tolerance = 1e-14;
  o.gradient_tolerance = 1e-14;
  o.parameter_tolerance = 1e-12;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  return o;
}

std::optional<std::vector<double>> BlockCovariance(ceres::Problem* problem, double* block,
                                                   int size, double final_cost,
                                                   int residuals) {
  const int dof = residuals - size;
  const double sigma2 = dof > 0 ? 2.0 * final_cost / dof : 0.0;
  std::vector<double> c(static_cast<size_t>(size * size));
  if (residuals <= kDenseCovarianceResiduals) {
    ceres::Covariance::Options co;
    co.algorithm_type = ceres::DENSE_SVD;
    co.num_threads = 1;
    co.null_space_rank = 0;
    ceres::Covariance cov(co);
    std::vector<std::pair<const double*, const double*>> blocks = {{block, block}};
    if (!cov.Compute(blocks, problem)) return std::nullopt;
    if (!cov.GetCovarianceBlock(block, block, c.data())) return std::nullopt;
  } else {
    ceres::CRSMatrix j;
    if (!problem->Evaluate(ceres::Problem::EvaluateOptions(), nullptr, nullptr, nullptr,
                           &j)) {
      return std::nullopt;
    }
    Eigen::MatrixXd jtj = Eigen::MatrixXd::Zero(size, size);
    Eigen::VectorXd row(size);
    for (int r = 0; r < j.num_rows; ++r) {
      row.setZero();
      for (int k = j.rows[r]; k < j.rows[r + 1]; ++k) row(j.cols[k]) = j.values[k];
      jtj.selfadjointView<Eigen::Lower>().rankUpdate(row);
    }
    jtj = jtj.selfadjointView<Eigen::Lower>();
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(jtj);
    const Eigen::VectorXd& l = es.eigenvalues();
    // Ceres' default min_reciprocal_condition_number for dense SVD is 1e-14.
    if (!(l(0) > 1e-14 * l(size - 1))) return std::nullopt;
    const Eigen::MatrixXd inv =
        es.eigenvectors() * l.cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        c.data(), size, size) = inv;
  }
  for (double& v : c) v *= sigma2;
  return c;
}

}  // namespace tensorcal::calib::detail
