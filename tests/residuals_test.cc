// The residual functors' values and Jacobians against finite differences.
#include "calib/residuals.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <random>

#include "calib/joint_costs.h"
#include "calib/model.h"
#include "sim/scenario.h"

namespace tensorcal::calib {
namespace {

// Jacobians of a cost function with several parameter blocks at x (autodiff)
// against central differences, block by block.
void CheckJacobians(const ceres::CostFunction& cost, std::vector<std::vector<double>> x,
                    double rel_tol) {
  const int m = cost.num_residuals();
  std::vector<double> r(m);
  std::vector<std::vector<double>> jac(x.size());
  std::vector<const double*> params;
  std::vector<double*> jacs;
  for (size_t b = 0; b < x.size(); ++b) {
    jac[b].resize(m * x[b].size());
    params.push_back(x[b].data());
    jacs.push_back(jac[b].data());
  }
  ASSERT_TRUE(cost.Evaluate(params.data(), r.data(), jacs.data()));
  for (size_t b = 0; b < x.size(); ++b) {
    const int size = static_cast<int>(x[b].size());
    for (int j = 0; j < size; ++j) {
      const double keep = x[b][j];
      const double h = 1e-6 * std::max(1.0, std::abs(keep));
      std::vector<double> rp(m), rm(m);
      x[b][j] = keep + h;
      ASSERT_TRUE(cost.Evaluate(params.data(), rp.data(), nullptr));
      x[b][j] = keep - h;
      ASSERT_TRUE(cost.Evaluate(params.data(), rm.data(), nullptr));
      x[b][j] = keep;
      for (int i = 0; i < m; ++i) {
        const double fd = (rp[i] - rm[i]) / (2 * h);
        EXPECT_NEAR(jac[b][i * size + j], fd, rel_tol * std::max(1.0, std::abs(fd)))
            << "block " << b << ", residual " << i << ", parameter " << j;
      }
    }
  }
}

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

// The temperature functors: zero at the truth for readings made at other
// temperatures (the model of AtTemperature), and autodiff Jacobians.
TEST(Residuals, TemperatureVectorResidualIsZeroAtTheTruthAndItsJacobianMatches) {
  SensorParams p = sim::PaperPresets()[1];
  p.temp.scale_per_C = Vec3(20e-6, -35e-6, 8e-6);
  p.temp.bias_nT_per_C = Vec3(0.4, -0.9, 0.2);
  const std::vector<Vec3> b = {{21000, -3000, 47000}, {-5000, 40000, 20000}};
  const std::vector<double> dt = {-12.5, 17.0};
  std::vector<Vec3> raw;
  for (size_t k = 0; k < b.size(); ++k)
    raw.push_back(Forward(AtTemperature(p, dt[k]), b[k]));
  ceres::AutoDiffCostFunction<TemperatureVectorResidual, 6, 18> cost(
      new TemperatureVectorResidual(raw, dt, b));
  std::array<double, 18> x{};
  const auto p12 = p.ToArray();
  std::copy(p12.begin(), p12.end(), x.begin());
  for (int a = 0; a < 3; ++a) {
    x[12 + a] = p.temp.scale_per_C[a] * 1e6;
    x[15 + a] = p.temp.bias_nT_per_C[a];
  }
  double r[6];
  const double* params[] = {x.data()};
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  for (double v : r) EXPECT_NEAR(v, 0, 1e-7);
  CheckJacobian<18>(cost, x, 1e-5);
}

TEST(Residuals, TemperatureScalarResidualIsZeroAtTheTruthAndItsJacobianMatches) {
  SensorParams p = sim::PaperPresets()[0];
  p.alpha = p.beta = p.gamma = 0;  // the scalar model has no misalignment
  p.temp.scale_per_C = Vec3(-15e-6, 30e-6, 12e-6);
  p.temp.bias_nT_per_C = Vec3(-0.3, 0.7, 0.5);
  const std::vector<Vec3> b = {{21000, -3000, 47000}, {-5000, 40000, 20000}};
  const std::vector<double> dt = {-9.0, 14.0};
  std::vector<Vec3> raw;
  std::vector<double> tmi;
  for (size_t k = 0; k < b.size(); ++k) {
    raw.push_back(Forward(AtTemperature(p, dt[k]), b[k]));
    tmi.push_back(b[k].norm());
  }
  const Mat3 m = CorrectionMatrix(p);
  std::vector<double> q = {m(0, 0), m(0, 1), m(0, 2), m(1, 1), m(1, 2),
                           m(2, 2), p.i.x(), p.i.y(), p.i.z()};
  std::vector<double> t = {p.temp.scale_per_C.x() * 1e6, p.temp.scale_per_C.y() * 1e6,
                           p.temp.scale_per_C.z() * 1e6, p.temp.bias_nT_per_C.x(),
                           p.temp.bias_nT_per_C.y(),     p.temp.bias_nT_per_C.z()};
  ceres::AutoDiffCostFunction<TemperatureScalarResidual, 2, 9, 6> cost(
      new TemperatureScalarResidual(raw, dt, tmi));
  double r[2];
  const double* params[] = {q.data(), t.data()};
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  for (double v : r) EXPECT_NEAR(v, 0, 1e-7);
  CheckJacobians(cost, {q, t}, 1e-5);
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

// A forward-map block (K row-major, i) of the joint fit from a preset.
std::vector<double> ForwardBlock(const SensorParams& p) {
  const Mat3 k = CalibrationMatrix(p).inverse();
  std::vector<double> out;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) out.push_back(k(r, c));
  }
  for (int a = 0; a < 3; ++a) out.push_back(p.i[a]);
  return out;
}

TEST(Residuals, JointSensorResidualIsTheRawReadingMinusTheForwardModel) {
  const SensorParams p = sim::PaperPresets()[1];
  const Mat3 rot = AttitudeMatrix(0.3, -0.7, 2.1);
  const Vec3 pos(-0.25, 0, 0);
  const double g[5] = {12, -7, 30, -20, 5};  // Gzz = 8
  Mat3 gl;
  gl << 12, -7, 30, -7, -20, 5, 30, 5, 8;
  const Vec3 b(21000, -3000, 47000);
  const Vec3 raw(23000, -2500, 41000);
  const double inv_sigma = 1 / 0.7;
  ceres::AutoDiffCostFunction<JointSensorResidual, 3, 12, 5, 3> cost(
      new JointSensorResidual(raw, rot, pos, &inv_sigma));
  const std::vector<double> k = ForwardBlock(p);
  const double* params[] = {k.data(), g, b.data()};
  double r[3];
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  // The field at the sensor: b plus the gradient across its lever, turned into P.
  const Vec3 at_sensor = b + rot.transpose() * gl * rot * pos;
  const Vec3 want = (raw - Forward(p, at_sensor)) * inv_sigma;
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[a], want[a], 1e-7);
  CheckJacobians(cost, {k, {g, g + 5}, {b.x(), b.y(), b.z()}}, 1e-6);
}

TEST(Residuals, TmiResidualValueAndJacobian) {
  ceres::AutoDiffCostFunction<TmiResidual, 1, 3> cost(new TmiResidual(54000, 1 / 0.1));
  const std::vector<double> b = {21000, -3000, 47000};
  const double* params[] = {b.data()};
  double r[1];
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  EXPECT_NEAR(r[0], (Vec3(b[0], b[1], b[2]).norm() - 54000) / 0.1, 1e-6);
  CheckJacobians(cost, {b}, 1e-6);
}

TEST(Residuals, GaugePriorsValueAndJacobian) {
  const Mat3 rot = AttitudeMatrix(-1.1, 0.4, 0.9);
  const Vec3 f = EarthField(55000, 60 * kDeg, -7 * kDeg);
  const std::vector<double> fv = {f.x(), f.y(), f.z()};
  const std::vector<double> b = {21000, -3000, 47000};
  ceres::AutoDiffCostFunction<AttitudePriorResidual, 3, 3, 3> att(
      new AttitudePriorResidual(rot, 1 / 30.0));
  const double* params[] = {fv.data(), b.data()};
  double r[3];
  ASSERT_TRUE(att.Evaluate(params, r, nullptr));
  const Vec3 want = (Vec3(b[0], b[1], b[2]) - rot.transpose() * f) / 30.0;
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[a], want[a], 1e-9);
  CheckJacobians(att, {fv, b}, 1e-6);

  const Vec3 target(20000, -2000, 46000);
  ceres::AutoDiffCostFunction<VectorPriorResidual, 3, 3> vec(
      new VectorPriorResidual(target, 1 / 30.0));
  const double* pb[] = {b.data()};
  ASSERT_TRUE(vec.Evaluate(pb, r, nullptr));
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[a], (b[a] - target[a]) / 30.0, 1e-9);
  CheckJacobians(vec, {b}, 1e-6);
}

// The analytic cost functions both joint solvers use (calib/joint_costs.h): the
// same residual as the autodiff functor, and Jacobians against central
// differences, with the gradient block free and held (its Jacobian not asked).
TEST(Residuals, JointSensorCostIsTheFunctorWithAnalyticJacobians) {
  const SensorParams p = sim::PaperPresets()[2];
  const Mat3 rot = AttitudeMatrix(-0.4, 0.9, -2.6);
  const Vec3 pos(0, 0.25, 0);
  const std::vector<double> g = {-15, 4, 22, 9, -31};
  const std::vector<double> b = {-18000, 9000, 44000};
  const Vec3 raw(-16500, 9800, 45000);
  const double inv_sigma = 1 / 0.4;
  const detail::JointSensorCost cost(&raw, &rot, pos, &inv_sigma);
  ceres::AutoDiffCostFunction<JointSensorResidual, 3, 12, 5, 3> functor(
      new JointSensorResidual(raw, rot, pos, &inv_sigma));
  const std::vector<double> k = ForwardBlock(p);
  const double* params[] = {k.data(), g.data(), b.data()};
  double r[3], want[3];
  ASSERT_TRUE(cost.Evaluate(params, r, nullptr));
  ASSERT_TRUE(functor.Evaluate(params, want, nullptr));
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[a], want[a], 1e-9 * std::abs(want[a]) + 1e-9);
  EXPECT_GT(std::abs(r[0]) + std::abs(r[1]) + std::abs(r[2]), 100);
  CheckJacobians(cost, {k, g, b}, 1e-6);
  std::vector<double> jk(36), jb(9), jk2(36), jg2(15), jb2(9);
  double* held[] = {jk.data(), nullptr, jb.data()};
  double* all[] = {jk2.data(), jg2.data(),
                   jb2.data()};  // a named vector: it outlives the call
  ASSERT_TRUE(cost.Evaluate(params, r, held));
  ASSERT_TRUE(functor.Evaluate(params, want, all));
  for (int i = 0; i < 36; ++i) EXPECT_NEAR(jk[i], jk2[i], 1e-9 * (1 + std::abs(jk2[i])));
  for (int i = 0; i < 9; ++i) EXPECT_NEAR(jb[i], jb2[i], 1e-12);
}

TEST(Residuals, JointTieCostsValueAndJacobian) {
  const Mat3 rot = AttitudeMatrix(0.8, -0.2, 1.7);
  const Vec3 fv = EarthField(54000, 65 * kDeg, 3 * kDeg);
  const std::vector<double> f = {fv.x(), fv.y(), fv.z()};
  const std::vector<double> b = {21000, -3000, 47000};
  const Vec3 bv(b[0], b[1], b[2]);
  const detail::JointTieCost tie(54000, &rot, 1 / 0.1, 1 / 30.0);
  const double* params[] = {f.data(), b.data()};
  double r[4];
  ASSERT_TRUE(tie.Evaluate(params, r, nullptr));
  EXPECT_NEAR(r[0], (bv.norm() - 54000) / 0.1, 1e-6);
  const Vec3 gauge = (bv - rot.transpose() * fv) / 30.0;
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[1 + a], gauge[a], 1e-9);
  CheckJacobians(tie, {f, b}, 1e-6);

  const Vec3 target(20000, -2000, 46000);
  const detail::JointTargetTieCost vec(53000, &target, 1 / 0.2, 1 / 20.0);
  const double* pb[] = {b.data()};
  ASSERT_TRUE(vec.Evaluate(pb, r, nullptr));
  EXPECT_NEAR(r[0], (bv.norm() - 53000) / 0.2, 1e-6);
  for (int a = 0; a < 3; ++a) EXPECT_NEAR(r[1 + a], (b[a] - target[a]) / 20.0, 1e-9);
  CheckJacobians(vec, {b}, 1e-6);
}

}  // namespace
}  // namespace tensorcal::calib
