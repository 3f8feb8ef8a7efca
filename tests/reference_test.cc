// The scalar (reference) fit and the 12-parameter fit
// (docs/spec.md#the-artificial-reference, docs/spec.md#the-12-parameter-fit).
#include "calib/reference.h"

#include <ceres/ceres.h>
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "calib/residuals.h"
#include "calib/sensor_fit.h"
#include "sim/scenario.h"

namespace tensorcal::calib {
namespace {

struct Data {
  std::vector<Vec3> centre, raw1, ref;
  std::vector<double> tmi;
};

Data Make(double noise, uint64_t seed, int random_postures = 183) {
  sim::Scenario s;
  s.sensor_noise_nT = noise;
  s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, random_postures, Vec3::Zero()}};
  const sim::SimulatedSet set = sim::Simulate(s, seed);
  Data d;
  for (const Posture& p : set.postures) {
    d.centre.push_back(CentreReading(p));
    d.raw1.push_back(p.raw[0]);
    d.ref.push_back(*p.ref);
    d.tmi.push_back(p.tmi);
  }
  return d;
}

TEST(ScalarFit, NoiselessDataGiveTheCentreSensorExactly) {
  const Data d = Make(0.0, 1);
  const Result<ScalarFit> fit = FitScalar(d.centre, d.tmi, {}, ScalarFitOptions());
  ASSERT_TRUE(fit) << fit.error();
  for (size_t k = 0; k < d.centre.size(); ++k) {
    EXPECT_NEAR(fit->Apply(d.centre[k]).norm(), d.tmi[k], 1e-6);
  }
  // Without noise the linear solution alone is already exact.
  ScalarFitOptions linear;
  linear.refine = false;
  const Result<ScalarFit> lin = FitScalar(d.centre, d.tmi, {}, linear);
  ASSERT_TRUE(lin);
  EXPECT_LT((lin->mo - fit->mo).norm(), 1e-9);
  EXPECT_LT((lin->io - fit->io).norm(), 1e-6);
  EXPECT_LT(fit->condition, 10);
  EXPECT_FALSE(fit->rank_deficient);
}

TEST(ScalarFit, RejectsTooFewPostures) {
  const Data d = Make(1.0, 1, 9);
  const Result<ScalarFit> fit = FitScalar(d.centre, d.tmi, {}, ScalarFitOptions());
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().find("at least 10 postures"), std::string::npos);
}

TEST(ScalarFit, StandardDeviationsMatchTheSpreadOverNoiseRealisations) {
  std::vector<std::array<double, 9>> est;
  std::array<double, 9> predicted{};
  const int runs = 40;
  for (int r = 0; r < runs; ++r) {
    const Data d = Make(1.0, 100 + r);
    const Result<ScalarFit> fit = FitScalar(d.centre, d.tmi, {}, ScalarFitOptions());
    ASSERT_TRUE(fit && fit->stddev);
    const SensorParams& p = fit->params;
    est.push_back(
        {p.theta, p.phi, p.psi, p.c.x(), p.c.y(), p.c.z(), p.i.x(), p.i.y(), p.i.z()});
    for (int j = 0; j < 9; ++j) predicted[j] += (*fit->stddev)[j] / runs;
  }
  for (int j = 0; j < 9; ++j) {
    double mean = 0, var = 0;
    for (const auto& e : est) mean += e[j] / runs;
    for (const auto& e : est) var += (e[j] - mean) * (e[j] - mean) / (runs - 1);
    // 40 runs estimate a standard deviation to about ±11 % (1σ).
    EXPECT_NEAR(std::sqrt(var) / predicted[j], 1.0, 0.4) << kParamNames[j];
  }
}

// The moment compression of FitSensor must give the optimum, covariance and RMS of
// the plain per-posture problem.
TEST(SensorFit, CompressionMatchesThePerPostureProblem) {
  const Data d = Make(1.0, 7);
  const Result<VectorFit> fit = FitSensor(d.raw1, d.ref, {}, VectorFitOptions());
  ASSERT_TRUE(fit) << fit.error();
  ASSERT_TRUE(fit->stddev);

  std::array<double, kSensorParams> p = sim::PaperPresets()[0].ToArray();
  ceres::Problem problem;
  for (size_t k = 0; k < d.raw1.size(); ++k) {
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<VectorResidual, 3, kSensorParams>(
            new VectorResidual(std::span(d.raw1).subspan(k, 1), {},
                               std::span(d.ref).subspan(k, 1))),
        nullptr, p.data());
  }
  ceres::Solver::Options o;
  o.linear_solver_type = ceres::DENSE_QR;
  o.function_tolerance = 1e-15;
  o.parameter_tolerance = 1e-14;
  o.gradient_tolerance = 1e-15;
  o.max_num_iterations = 100;
  ceres::Solver::Summary summary;
  ceres::Solve(o, &problem, &summary);
  const auto q = fit->params.ToArray();
  for (int j = 0; j < kSensorParams; ++j) {
    EXPECT_NEAR(q[j], p[j], 1e-3 * (*fit->stddev)[j]) << kParamNames[j];
  }
  EXPECT_NEAR(fit->rms, std::sqrt(2 * summary.final_cost / (3.0 * d.raw1.size())), 1e-9);

  ceres::Covariance::Options co;
  co.algorithm_type = ceres::DENSE_SVD;
  ceres::Covariance cov(co);
  std::vector<std::pair<const double*, const double*>> blocks = {{p.data(), p.data()}};
  ASSERT_TRUE(cov.Compute(blocks, &problem));
  double c[kSensorParams * kSensorParams];
  ASSERT_TRUE(cov.GetCovarianceBlock(p.data(), p.data(), c));
  const double sigma2 = 2 * summary.final_cost / (3.0 * d.raw1.size() - kSensorParams);
  for (int j = 0; j < kSensorParams; ++j) {
    EXPECT_NEAR((*fit->stddev)[j], std::sqrt(c[j * kSensorParams + j] * sigma2),
                1e-6 * (*fit->stddev)[j])
        << kParamNames[j];
  }
}

TEST(SensorFit, TheClosedFormStartIsAlreadyTheOptimum) {
  const Data d = Make(1.0, 8);
  const Result<VectorFit> fit = FitSensor(d.raw1, d.ref, {}, VectorFitOptions());
  ASSERT_TRUE(fit);
  EXPECT_TRUE(fit->converged);
  EXPECT_LE(fit->iterations, 2);  // LM only confirms the QR decomposition
}

TEST(SensorFit, AReversedAxisIsAWiringFaultNotAFit) {
  Data d = Make(1.0, 9);
  for (Vec3& r : d.raw1) r.y() = -r.y();
  const Result<VectorFit> fit = FitSensor(d.raw1, d.ref, {}, VectorFitOptions());
  ASSERT_FALSE(fit);
  EXPECT_NE(fit.error().find("wrong sign"), std::string::npos) << fit.error();
}

TEST(SensorFit, LargeSetsUseTheSameCovarianceAsSmallOnes) {
  // Above kDenseCovarianceResiduals the reference fit forms (JᵀJ)⁻¹ itself: its
  // standard deviations must shrink as 1/√N from those of Ceres' dense SVD.
  const Data small = Make(1.0, 10, 1500);  // 1500 residuals: ceres::Covariance
  const Data large = Make(1.0, 11, 6000);  // 6000 residuals: Evaluate + JᵀJ
  const auto a = FitScalar(small.centre, small.tmi, {}, ScalarFitOptions());
  const auto b = FitScalar(large.centre, large.tmi, {}, ScalarFitOptions());
  ASSERT_TRUE(a && b && a->stddev && b->stddev);
  for (int j = 0; j < 9; ++j) {
    EXPECT_NEAR((*a->stddev)[j] / (*b->stddev)[j], 2.0, 0.25) << kParamNames[j];
  }
}

}  // namespace
}  // namespace tensorcal::calib
