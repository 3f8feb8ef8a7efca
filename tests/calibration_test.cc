// Calibrate(): quality gates, outlier listing, wiring faults and method needs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "calib/calibrate.h"
#include "calib/frame_alignment.h"
#include "calib/method_table.h"
#include "sim/scenario.h"

namespace tensorcal::calib {
namespace {

using ::testing::HasSubstr;

std::string Joined(const Quality& q) {
  std::string s;
  for (const std::string& r : q.reasons) s += r + "\n";
  return s;
}

TEST(Calibration, PostureSetAboutOneAxisFailsWithAReasonThatSaysSo) {
  sim::Scenario s;
  s.plan = {{sim::PlanStep::Kind::kSweep, 'z', 10, 36, Vec3::Zero()}};
  const sim::SimulatedSet set = sim::Simulate(s, 1);
  const Result<Calibration> c = Calibrate(set.postures, CalibrationOptions());
  ASSERT_TRUE(c) << c.error();
  EXPECT_FALSE(c->quality.pass);
  ASSERT_FALSE(c->quality.reasons.empty());
  EXPECT_THAT(c->quality.reasons.front(), HasSubstr("do not span the sphere"));
  EXPECT_THAT(c->quality.reasons.front(), HasSubstr("rotations about one axis"));
  EXPECT_THAT(Joined(c->quality), HasSubstr("ill-conditioned"));
  EXPECT_LT(c->quality.coverage, 0.001);
}

TEST(Calibration, PaperSetPassesEveryGate) {
  const sim::SimulatedSet set = sim::Simulate(sim::Scenario(), 2);
  const Result<Calibration> c = Calibrate(set.postures, CalibrationOptions());
  ASSERT_TRUE(c);
  EXPECT_TRUE(c->quality.pass) << Joined(c->quality);
  EXPECT_GT(c->quality.coverage, 0.1);
  EXPECT_LT(c->quality.condition, 10);
  EXPECT_TRUE(c->fit.converged);
  EXPECT_GT(c->fit.solve_ms, 0);
}

TEST(Calibration, GatesAreConfigurable) {
  const sim::SimulatedSet set = sim::Simulate(sim::Scenario(), 3);
  CalibrationOptions o;
  o.gates.max_tmi_rmse_nT = 0.5;  // tighter than the 1 nT noise allows
  o.gates.max_scale = 1.3;        // sensor 2's cz is 1.315
  const Result<Calibration> c = Calibrate(set.postures, o);
  ASSERT_TRUE(c);
  EXPECT_FALSE(c->quality.pass);
  EXPECT_THAT(Joined(c->quality), HasSubstr("TMI RMSE"));
  EXPECT_THAT(Joined(c->quality), HasSubstr("sensor 2: scale factor 1.31"));
  o.gates.min_scale = 2;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("min_scale"));
}

TEST(Calibration, OutlierPosturesAreListedByNumberAndExcluded) {
  sim::Scenario s;
  s.outlier_fraction = 0.05;
  const sim::SimulatedSet set = sim::Simulate(s, 4);
  ASSERT_FALSE(set.outliers.empty());
  const Result<Calibration> c = Calibrate(set.postures, CalibrationOptions());
  ASSERT_TRUE(c);
  std::vector<int> found = c->outliers;
  std::sort(found.begin(), found.end());
  EXPECT_EQ(found, set.outliers);
  EXPECT_TRUE(c->quality.pass) << Joined(c->quality);
  // Without the robust search, nothing is excluded and the fit degrades.
  CalibrationOptions plain;
  plain.robust = false;
  const Result<Calibration> p = Calibrate(set.postures, plain);
  ASSERT_TRUE(p);
  EXPECT_TRUE(p->outliers.empty());
  EXPECT_GT(p->fit.tmi_rmse_nT[0], 5 * c->fit.tmi_rmse_nT[0]);
}

TEST(Calibration, RobustSearchCostsNothingOnCleanData) {
  const sim::SimulatedSet set = sim::Simulate(sim::Scenario(), 5);
  CalibrationOptions robust, plain;
  plain.robust = false;
  const Result<Calibration> a = Calibrate(set.postures, robust);
  const Result<Calibration> b = Calibrate(set.postures, plain);
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(a->outliers.empty());
  for (int n = 0; n < kSensors; ++n) {
    const auto x = a->sensors[n].params.ToArray(), y = b->sensors[n].params.ToArray();
    for (int j = 0; j < kSensorParams; ++j) EXPECT_DOUBLE_EQ(x[j], y[j]);
  }
}

TEST(Calibration, AReversedAxisIsReportedAsAWiringFaultNamingTheSensor) {
  sim::SimulatedSet set = sim::Simulate(sim::Scenario(), 6);
  for (Posture& p : set.postures) p.raw[2].z() = -p.raw[2].z();
  const Result<Calibration> c = Calibrate(set.postures, CalibrationOptions());
  ASSERT_FALSE(c);
  EXPECT_THAT(c.error(), HasSubstr("sensor 3"));
  EXPECT_THAT(c.error(), HasSubstr("wrong sign"));
}

TEST(Calibration, VectorMethodNeedsAReference) {
  sim::Scenario s;
  s.write_reference = false;
  const sim::SimulatedSet set = sim::Simulate(s, 7);
  CalibrationOptions o;
  o.method = Method::kVector;
  Result<Calibration> c = Calibrate(set.postures, o);
  ASSERT_FALSE(c);
  EXPECT_THAT(c.error(), HasSubstr("posture 1 has no ref_x/y/z"));
  // With platform angles and the known field it works.
  o.known_field_L =
      EarthField(s.total_nT, s.inclination_deg * kDeg, s.declination_deg * kDeg);
  c = Calibrate(set.postures, o);
  ASSERT_TRUE(c) << c.error();
  EXPECT_GE(MinPmea(c->sensors[0].params.ToArray(), s.sensors[0].ToArray()).value, 99.8);
}

TEST(Calibration, TooFewPosturesIsAnError) {
  sim::Scenario s;
  s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 9, Vec3::Zero()}};
  const Result<Calibration> c =
      Calibrate(sim::Simulate(s, 8).postures, CalibrationOptions());
  ASSERT_FALSE(c);
  EXPECT_THAT(c.error(), HasSubstr("at least 10 postures"));
}

TEST(Calibration, MethodNamesRoundTrip) {
  for (Method m : AllMethods()) EXPECT_EQ(ParseMethod(MethodName(m)), m);
  EXPECT_FALSE(ParseMethod("magic"));
}

// Every method's facts come from its row: the name parses back to it, the row
// names a fit, and the daemon's and the CLI's allowed values list every name.
TEST(Calibration, EveryMethodHasOneRowWithAFit) {
  const std::string names = MethodNames(" | ");
  for (const MethodRow& row : Methods()) {
    EXPECT_EQ(ParseMethod(row.name), row.method) << row.name;
    EXPECT_EQ(&RowOf(row.method), &row) << row.name;
    EXPECT_NE(row.fit, nullptr) << row.name;
    EXPECT_GT(row.min_postures, 0) << row.name;
    EXPECT_THAT(names, HasSubstr(std::string(row.name)));
  }
  EXPECT_EQ(Methods().front().method, DefaultMethod());
}

// A known rotation of the output frame: estimates whose misalignments are those
// of the truth seen from a frame rotated by U give U back, and once it is taken
// out they match the truth; the relative misalignment never depended on it.
TEST(FrameAlignment, RecoversAKnownFrameRotation) {
  SensorSet truth;
  for (int n = 0; n < kSensors; ++n) {
    truth[n].theta = (0.3 + n) * kDeg;
    truth[n].phi = -0.4 * kDeg;
    truth[n].psi = 0.2 * (n + 1) * kDeg;
    truth[n].c = Vec3(1.01, 0.99, 1.02);
    truth[n].i = Vec3(10.0 * (n + 1), -5, 7);
    truth[n].alpha = (1 + 0.5 * n) * kDeg;
    truth[n].beta = (-0.7 + 0.2 * n) * kDeg;
    truth[n].gamma = (2.5 - n) * kDeg;
  }
  const Mat3 u = AttitudeMatrix(3 * kDeg, -2 * kDeg, 25 * kDeg);
  SensorSet estimated = truth;
  for (int n = 0; n < kSensors; ++n) {
    const Vec3 a = AttitudeAngles(u.transpose() * Misalignment(truth[n]));
    estimated[n].alpha = a.x();
    estimated[n].beta = a.y();
    estimated[n].gamma = a.z();
  }
  const Mat3 found = FrameRotation(estimated, truth);
  EXPECT_LT(RotationAngle(found, u), 1e-9);
  const SensorSet aligned = AlignFrame(estimated, found);
  for (int n = 0; n < kSensors; ++n) {
    EXPECT_NEAR(aligned[n].alpha, truth[n].alpha, 1e-9);
    EXPECT_NEAR(aligned[n].gamma, truth[n].gamma, 1e-9);
  }
  const ParameterAccuracy a = CompareParameters(estimated, truth);
  EXPECT_NEAR(a.pmea_aligned, 100, 1e-6);
  EXPECT_NEAR(a.pmea_intrinsic, 100, 1e-9);
  EXPECT_LT(a.pmea_all, 50);  // the 25° yaw swamps every misalignment angle
  EXPECT_LT(a.relative_misalignment_deg, 1e-6);
}

TEST(Tensor, LinearGradientIsRecoveredExactly) {
  // b(x) = b0 + G·x with a symmetric trace-free G, sampled at the cross.
  Mat3 g;
  g << 12, -3, 5, -3, -4, 7, 5, 7, -8;
  const Vec3 b0(20000, 1000, 45000);
  const double d = 0.5;
  const Vec3 pos[4] = {{d / 2, 0, 0}, {-d / 2, 0, 0}, {0, d / 2, 0}, {0, -d / 2, 0}};
  PostureVectors b;
  for (int n = 0; n < 4; ++n) b[n] = b0 + g * pos[n];
  const Tensor t = ComputeTensor(b, d);
  EXPECT_LT((t.g - g).norm(), 1e-9);
  EXPECT_NEAR(t.measured.bxy, g(0, 1), 1e-9);
  EXPECT_NEAR(t.measured.byx, g(1, 0), 1e-9);
  EXPECT_NEAR(t.bzz, g(2, 2), 1e-9);
  EXPECT_LT((t.centre - b0).norm(), 1e-9);
  EXPECT_NEAR(t.tmi, b0.norm(), 1e-9);
}

}  // namespace
}  // namespace tensorcal::calib
