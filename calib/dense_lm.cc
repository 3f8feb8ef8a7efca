// Levenberg–Marquardt over caller-formed normal equations (see dense_lm.h).
#include "calib/dense_lm.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

namespace tensorcal::calib::detail {
namespace {

using namespace lm_step;  // NOLINT: Ceres' step control
// LmOptions' tolerances (ceres_util.cc).
constexpr double kFunctionTolerance = 1e-14;
constexpr double kGradientTolerance = 1e-14;
constexpr double kParameterTolerance = 1e-12;

// The damped step and its predicted decrease; false when not definite.
bool Step(const NormalEquations& ne, double lambda, Eigen::VectorXd* dx,
          double* predicted) {
  Eigen::MatrixXd a = ne.h;
  const Eigen::VectorXd d =
      ne.h.diagonal().cwiseMax(kMinDiagonal).cwiseMin(kMaxDiagonal) * lambda;
  a.diagonal() += d;
  const Eigen::LLT<Eigen::MatrixXd> llt(a);
  if (llt.info() != Eigen::Success) return false;
  *dx = -llt.solve(ne.g);
  if (!dx->allFinite()) return false;
  // −gᵀδ − ½δᵀHδ, with Hδ = −g − D·δ: −½·gᵀδ + ½·δᵀDδ.
  *predicted = -0.5 * ne.g.dot(*dx) + 0.5 * dx->dot(d.cwiseProduct(*dx));
  return true;
}

}  // namespace

DenseLmResult SolveDenseLm(const NormalEquationsFn& f, Eigen::VectorXd x0,
                           int max_iterations) {
  DenseLmResult res;
  res.x = std::move(x0);
  if (!f(res.x, &res.at_x)) {
    res.at_x.residuals = 0;
    return res;
  }
  double lambda = kInitialLambda, nu = 2;
  NormalEquations trial;
  Eigen::VectorXd dx;
  while (res.iterations < max_iterations) {
    if (res.at_x.g.lpNorm<Eigen::Infinity>() <= kGradientTolerance) break;
    ++res.iterations;
    double predicted = 0;
    const bool ok = Step(res.at_x, lambda, &dx, &predicted) && f(res.x + dx, &trial) &&
                    std::isfinite(trial.cost);
    const double cost = res.at_x.cost, actual = ok ? cost - trial.cost : 0;
    const double rho = ok && predicted > 0 ? actual / predicted : -1;
    // As Ceres, the tolerances are tested on every trial: at the optimum of many
    // residuals the predicted decrease is below the rounding of the cost's sum.
    const bool done =
        ok && (std::abs(actual) <= kFunctionTolerance * cost ||
               predicted <= kFunctionTolerance * cost ||
               dx.norm() <= kParameterTolerance * (res.x.norm() + kParameterTolerance));
    if (rho > kMinRelativeDecrease) {
      res.x += dx;
      std::swap(res.at_x, trial);
      lambda =
          std::max(kMinLambda, lambda * std::max(1.0 / 3, 1 - std::pow(2 * rho - 1, 3)));
      nu = 2;
    } else if (!done) {
      lambda *= nu;
      nu *= 2;
      if (lambda > kMaxLambda) return res;
      continue;
    }
    if (done) {
      res.converged = true;
      return res;
    }
  }
  res.converged = res.at_x.g.lpNorm<Eigen::Infinity>() <= kGradientTolerance;
  return res;
}

std::optional<Eigen::MatrixXd> DenseCovariance(const NormalEquations& ne) {
  const int n = static_cast<int>(ne.h.rows());
  const int dof = ne.residuals - n;
  const double sigma2 = dof > 0 ? 2.0 * ne.cost / dof : 0.0;
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(ne.h);
  const Eigen::VectorXd& l = es.eigenvalues();
  if (n == 0 || !(l(0) > 1e-14 * l(n - 1))) return std::nullopt;
  return Eigen::MatrixXd(sigma2 * es.eigenvectors() * l.cwiseInverse().asDiagonal() *
                         es.eigenvectors().transpose());
}

}  // namespace tensorcal::calib::detail
