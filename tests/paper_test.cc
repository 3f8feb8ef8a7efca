// Reproduction of the paper's simulation (docs/spec.md#simulation-of-the-paper, Tables
// 1-3) and its baselines.
#include <gtest/gtest.h>

#include "calib/calibrate.h"
#include "sim/scenario.h"
#include "tests/sim_helpers.h"

namespace tensorcal::calib {
namespace {

using testing::ParamsOf;
using testing::ScoreOn;

class PaperTest : public ::testing::TestWithParam<uint64_t> {
 protected:
  sim::Scenario scenario_;  // the paper's: 55 000 nT, 60°, −7°, 0.5 m, 183 postures, 1 nT
  Calibration Run(Method m, const sim::SimulatedSet& set) {
    CalibrationOptions o;
    o.method = m;
    Result<Calibration> c = Calibrate(set.postures, o);
    EXPECT_TRUE(c) << c.error();
    return *c;
  }
};

TEST_P(PaperTest, VectorMethodEstimatesAll48ParametersToPmea999) {
  const sim::SimulatedSet set = sim::Simulate(scenario_, GetParam());
  ASSERT_EQ(set.postures.size(), 183u);
  const Calibration c = Run(Method::kVector, set);
  for (int n = 0; n < kSensors; ++n) {
    const auto e = c.sensors[n].params.ToArray(), p = scenario_.sensors[n].ToArray();
    const Pmea pm = MinPmea(e, p);
    EXPECT_GE(pm.value, 99.9) << "sensor " << n + 1 << " " << kParamNames[pm.worst];
  }
  EXPECT_TRUE(c.quality.pass);
}

TEST_P(PaperTest, ArtificialMethodMatchesIntrinsicsAndRelativeAlignment) {
  const sim::SimulatedSet set = sim::Simulate(scenario_, GetParam());
  const Calibration c = Run(Method::kArtificial, set);
  EXPECT_TRUE(c.quality.pass);
  EXPECT_TRUE(c.outliers.empty());
  for (int n = 0; n < kSensors; ++n) {
    const auto e = c.sensors[n].params.ToArray(), p = scenario_.sensors[n].ToArray();
    const Pmea pm = MinPmea(std::span(e).first(9), std::span(p).first(9));
    EXPECT_GE(pm.value, 99.5) << "sensor " << n + 1 << " " << kParamNames[pm.worst];
    for (int m = 0; m < kSensors; ++m) {
      const Mat3 est = Misalignment(c.sensors[n].params).transpose() *
                       Misalignment(c.sensors[m].params);
      const Mat3 tru = Misalignment(scenario_.sensors[n]).transpose() *
                       Misalignment(scenario_.sensors[m]);
      EXPECT_LE(RotationAngle(est, tru) / kDeg, 0.01)
          << "sensors " << n + 1 << ", " << m + 1;
    }
  }
  // TMI and tensor RMSE within 5 % of the oracle (true parameters, same noisy data).
  RmseAccumulator oracle(scenario_.baseline_m);
  const Corrector truth(scenario_.sensors);
  for (const Posture& p : set.postures) oracle.Add(truth(p), p.tmi);
  for (int n = 0; n < kSensors; ++n) {
    EXPECT_NEAR(c.fit.tmi_rmse_nT[n] / oracle.Tmi()[n], 1.0, 0.05) << "sensor " << n + 1;
  }
  for (int j = 0; j < 6; ++j) {
    EXPECT_NEAR(c.fit.tensor_rmse_nT_per_m[j] / oracle.Tensor()[j], 1.0, 0.05)
        << kTensorNames[j];
  }
  // Every standard deviation is reported, positive and of a sensible size.
  for (const SensorCalibration& s : c.sensors) {
    ASSERT_TRUE(s.stddev);
    for (int j = 0; j < kSensorParams; ++j) {
      EXPECT_GT((*s.stddev)[j], 0);
      EXPECT_LT((*s.stddev)[j], j >= 6 && j < 9 ? 1.0 : 1e-3) << kParamNames[j];
    }
  }
  ASSERT_TRUE(c.reference && c.reference->stddev);
}

TEST_P(PaperTest, FirstOrderBaselineIsFarWorse) {
  const sim::SimulatedSet set = sim::Simulate(scenario_, GetParam());
  const Calibration art = Run(Method::kArtificial, set);
  const Calibration first = Run(Method::kFirstOrder, set);
  for (int n = 0; n < kSensors; ++n) {
    // The paper's Table 1: ~1000 nT against ~0.6 nT.
    EXPECT_GT(first.fit.tmi_rmse_nT[n], 100 * art.fit.tmi_rmse_nT[n]);
  }
  EXPECT_FALSE(first.quality.pass);
}

TEST_P(PaperTest, WithoutDriftTwoStepAndSingleSensorMatchArtificialOnTmi) {
  const sim::SimulatedSet set = sim::Simulate(scenario_, GetParam());
  const Calibration art = Run(Method::kArtificial, set);
  for (Method m : {Method::kTwoStep, Method::kSingleSensor}) {
    const Calibration c = Run(m, set);
    for (int n = 0; n < kSensors; ++n) {
      EXPECT_NEAR(c.fit.tmi_rmse_nT[n] / art.fit.tmi_rmse_nT[n], 1.0, 0.1)
          << MethodName(m) << " sensor " << n + 1;
    }
  }
}

TEST_P(PaperTest, TwoStepIsWorseWhenTheTmiDrifts) {
  sim::Scenario s = scenario_;
  s.drift_nT_per_h = 60;  // 30 nT over the half-hour session, plus diurnal motion
  s.diurnal_amplitude_nT = 20;
  s.diurnal_period_h = 3;
  const sim::SimulatedSet set = sim::Simulate(s, GetParam());
  const Calibration art = Run(Method::kArtificial, set);
  const Calibration two = Run(Method::kTwoStep, set);
  const sim::SimulatedSet fresh = sim::Simulate(scenario_, 1000 + GetParam());
  const auto a = ScoreOn(ParamsOf(art), fresh, s.baseline_m);
  const auto t = ScoreOn(ParamsOf(two), fresh, s.baseline_m);
  for (int n = 0; n < kSensors; ++n) {
    EXPECT_GT(two.fit.tmi_rmse_nT[n], 3 * art.fit.tmi_rmse_nT[n]) << "sensor " << n + 1;
  }
  EXPECT_GT(t.tmi, 1.5 * a.tmi);
}

INSTANTIATE_TEST_SUITE_P(Seeds, PaperTest, ::testing::Values(1, 2, 3, 4, 5));

}  // namespace
}  // namespace tensorcal::calib
