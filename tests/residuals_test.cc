// The residual functors' values and Jacobians against finite differences.
#include "calib/residuals.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <random>

#include "calib/model.h"
#include "sim/scenario.h"

namespace tensorcal::calib {
namespace {

// Jacobian of a cost function at x (autodiff) and by central differences.
template <int kParams>
void CheckJacobian(const ceres::CostFunction& cost, std::array<double, kParams> x,
                   double rel_tol) {
  const int m = cost.num_residuals();
  std::vector<double> r(m), jac(m * kParams);
  const double* params[] = {x.data()};
  double* jacs[] = {jac.data()};
  ASSERT_TRUE(cost.Evaluate(params, r.data(), jacs));
  for (int j = 0; j < kParams; ++j) {
    std::array<double, kParams> xp = x, xm = x;
    const double h = 1e-6 * std::max(1.0, std::abs(x[j]));
    xp[j] += h;
    xm[j] -= h;
    std::vector<double> rp(m), rm(m);
    const double* pp[] = {xp.data()};
    const double* pm[] = {xm.data()};
    ASSERT_TRUE(cost.Evaluate(pp, rp.data(), nullptr));
    ASSERT_TRUE(cost.Evaluate(pm, rm.data(), nullptr));
    for (int i = 0; i < m; ++i) {
      const double fd = (rp[i] - rm[i]) / (2 * h);
      const double ad = jac[i * kParams + j];
      EXPECT_NEAR(ad, fd, rel_tol * std::max(1.0, std::abs(fd)))
          << "residual " << i << ", parameter " << j;
    }
  }
}

TEST(Residuals, VectorResidualValueIsCorrectMinusReference) {
  const SensorParams p = sim::PaperPresets()[2];
  const std::vector<Vec3> raw = {{21000, -3000, 47000}, {-5000, 40000, 20000}};
  const std::vector<Vec3> ref = {{20000, -2000, 46000}, {-4000, 39000, 21000}};
  ceres::AutoDiffCostFunction<VectorResidual, 6, kSensorParams> cost(
      new VectorResidual(raw, {}, ref));
  const auto x = p.ToArray();
  const double* params[] = {x.data()};
  double r[6];
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  for (int k = 0; k < 2; ++k) {
    const Vec3 want = Correct(p, raw[k]) - ref[k];
    for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[3 * k + a], want[a], 1e-8);
  }
}

TEST(Residuals, VectorResidualJacobianMatchesFiniteDifferences) {
  const std::vector<Vec3> raw = {{21000, -3000, 47000}, {-5000, 40000, 20000}};
  const std::vector<double> s = {1.0, 0.37};
  const std::vector<Vec3> ref = {{20000, -2000, 46000}, {-4000, 39000, 21000}};
  ceres::AutoDiffCostFunction<VectorResidual, 6, kSensorParams> cost(
      new VectorResidual(raw, s, ref));
  for (const SensorParams& p : sim::PaperPresets()) {
    CheckJacobian<kSensorParams>(cost, p.ToArray(), 1e-6);
  }
}

TEST(Residuals, ScalarResidualValueAndJacobian) {
  const std::vector<Vec3> raw = {
      {21000, -3000, 47000}, {-5000, 40000, 20000}, {100, -52000, -9000}};
  const std::vector<double> tmi = {52000, 54000, 53000};
  ceres::AutoDiffCostFunction<ScalarResidual, 3, 9> cost(new ScalarResidual(raw, tmi));
  const std::array<double, 9> q = {1.1, 0.02, -0.03, 0.95, 0.01, 1.05, 120, -80, 33};
  const double* params[] = {q.data()};
  double r[3];
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  Mat3 mo;
  mo << q[0], q[1], q[2], 0, q[3], q[4], 0, 0, q[5];
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(r[k], (mo * (raw[k] - Vec3(q[6], q[7], q[8]))).norm() - tmi[k], 1e-8);
  }
  CheckJacobian<9>(cost, q, 1e-6);
}

}  // namespace
}  // namespace tensorcal::calib
