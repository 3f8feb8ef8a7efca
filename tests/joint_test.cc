// The joint method against the paper's method and the oracle where the paper's
// assumptions break: site gradients, drift, one noisy head (the table of
// docs/accuracy.md#where-the-papers-assumptions-break-joint).
//
// Every case runs over several seeds, each a different random rig, and scores on
// fresh validation postures from the same rig and site: each sensor's TMI error
// against that sensor's own true |b|, and the tensor error against the true
// tensor after the best single rotation of the output frame. Figures are ratios to
// the oracle (true parameters) on the same data; docs/accuracy.md quotes them.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>

#include "calib/calibrate.h"
#include "calib/sensor_fit.h"
#include "sim/scenario.h"
#include "tests/sim_helpers.h"

namespace tensorcal::calib {
namespace {

using testing::ParamsOf;
using testing::RandomPresets;

struct SiteScore {
  std::array<double, kSensors> tmi{};  // RMS of ‖b̂_n‖ − ‖b_n‖ per sensor, nT
  double tensor = 0;                   // RMS over the six components, nT/m
};

// Scores four sensors' parameters on a validation set (see the file comment).
SiteScore ScoreSite(const std::array<SensorParams, kSensors>& p,
                    const sim::SimulatedSet& set, double baseline_m) {
  const Corrector correct(p);
  std::vector<PostureVectors> b(set.postures.size());
  std::vector<Vec3> est, truth;
  for (size_t k = 0; k < b.size(); ++k) {
    b[k] = correct(set.postures[k]);
    for (int n = 0; n < kSensors; ++n) {
      est.push_back(b[k][n]);
      truth.push_back(set.truth_at_sensor[k][n]);
    }
  }
  const Mat3 q = FitRotation(est, truth, {});  // the output frame onto P
  SiteScore s;
  for (size_t k = 0; k < b.size(); ++k) {
    PostureVectors turned;
    for (int n = 0; n < kSensors; ++n) {
      const double e = b[k][n].norm() - set.truth_at_sensor[k][n].norm();
      s.tmi[n] += e * e / double(b.size());
      turned[n] = q * b[k][n];
    }
    const auto got = ComputeTensor(turned, baseline_m).measured.ToArray();
    const auto want =
        ComputeTensor(set.truth_at_sensor[k], baseline_m).measured.ToArray();
    for (int j = 0; j < 6; ++j) {
      s.tensor += (got[j] - want[j]) * (got[j] - want[j]) / (6.0 * double(b.size()));
    }
  }
  for (double& t : s.tmi) t = std::sqrt(t);
  s.tensor = std::sqrt(s.tensor);
  return s;
}

// The best any method can do: each sensor fitted against the true field at it.
std::array<SensorParams, kSensors> TrueVectorFit(const sim::SimulatedSet& set) {
  std::array<SensorParams, kSensors> p;
  VectorFitOptions o;
  o.covariance = false;
  for (int n = 0; n < kSensors; ++n) {
    std::vector<Vec3> raw, ref;
    for (size_t k = 0; k < set.postures.size(); ++k) {
      raw.push_back(set.postures[k].raw[n]);
      ref.push_back(set.truth_at_sensor[k][n]);
    }
    p[n] = FitSensor(raw, ref, {}, o)->params;
  }
  return p;
}

struct Site {
  const char* name;
  double gradient_nT_per_m;
  bool experiment_plan;  // 136 postures, else the paper's 183
  bool drift;
  std::array<double, kSensors> noise_nT;
  int seeds;
};

// Ratios to the oracle of one method, averaged over the seeds.
struct Ratios {
  double worst_tmi = 0;  // of the sensors' TMI ratios, the worst
  double quiet_tmi = 0;  // of sensors 1..3, the worst
  double tensor = 0;
  void Add(const SiteScore& m, const SiteScore& oracle, int seeds) {
    double w = 0, q = 0;
    for (int n = 0; n < kSensors; ++n) {
      const double r = m.tmi[n] / oracle.tmi[n];
      w = std::max(w, r);
      if (n < 3) q = std::max(q, r);
    }
    worst_tmi += w / seeds;
    quiet_tmi += q / seeds;
    tensor += m.tensor / oracle.tensor / seeds;
  }
};

struct SiteResult {
  Ratios joint, artificial, true_vector;
  int failed_gates = 0;
  std::string reasons;  // of the failed gates
};

sim::Scenario Training(const Site& site, int seed) {
  sim::Scenario s;
  s.sensors = RandomPresets(500 + seed);
  s.sensor_noise_each_nT = site.noise_nT;
  s.tmi_noise_nT = 0.1;
  s.gradient_nT_per_m = sim::RandomGradient(site.gradient_nT_per_m, 77 + seed);
  if (site.experiment_plan) s.plan = sim::ExperimentPlan();
  if (site.drift) {
    s.drift_nT_per_h = 40;
    s.diurnal_amplitude_nT = 15;
    s.diurnal_period_h = 6;
  }
  return s;
}

SiteResult RunSite(const Site& site) {
  SiteResult out;
  for (int seed = 1; seed <= site.seeds; ++seed) {
    const sim::Scenario s = Training(site, seed);
    const sim::SimulatedSet train = sim::Simulate(s, seed);
    sim::Scenario clean = s;  // same rig and site, no drift, random attitudes
    clean.drift_nT_per_h = clean.diurnal_amplitude_nT = 0;
    clean.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 2000, Vec3::Zero()}};
    const sim::SimulatedSet fresh = sim::Simulate(clean, 9000 + seed);

    CalibrationOptions opt;
    opt.covariance = seed == 1;  // the gates' gradient σ, once per case
    opt.method = Method::kJoint;
    const Result<Calibration> joint = Calibrate(train.postures, opt);
    opt.method = Method::kArtificial;
    const Result<Calibration> art = Calibrate(train.postures, opt);
    EXPECT_TRUE(joint && art);
    if (!joint || !art) return out;
    out.failed_gates += joint->quality.pass ? 0 : 1;
    for (const std::string& r : joint->quality.reasons) out.reasons += r + "\n";
    const SiteScore oracle = ScoreSite(s.sensors, fresh, s.baseline_m);
    out.joint.Add(ScoreSite(ParamsOf(*joint), fresh, s.baseline_m), oracle, site.seeds);
    out.artificial.Add(ScoreSite(ParamsOf(*art), fresh, s.baseline_m), oracle,
                       site.seeds);
    out.true_vector.Add(ScoreSite(TrueVectorFit(train), fresh, s.baseline_m), oracle,
                        site.seeds);
  }
  std::printf(
      "%-22s ratio to oracle (worst TMI / quiet TMI / tensor): joint %.3f / %.3f / "
      "%.3f, artificial %.3f / %.3f / %.3f, true vector %.3f / %.3f / %.3f\n",
      site.name, out.joint.worst_tmi, out.joint.quiet_tmi, out.joint.tensor,
      out.artificial.worst_tmi, out.artificial.quiet_tmi, out.artificial.tensor,
      out.true_vector.worst_tmi, out.true_vector.quiet_tmi, out.true_vector.tensor);
  return out;
}

constexpr std::array<double, kSensors> kEqualNoise = {1, 1, 1, 1};

TEST(JointAccuracy, UniformFieldNoWorseThanThePapersMethod) {
  const SiteResult r = RunSite({"uniform 183", 0, false, false, kEqualNoise, 5});
  EXPECT_LE(r.joint.worst_tmi, r.artificial.worst_tmi * 1.005);
  EXPECT_LE(r.joint.tensor, r.artificial.tensor * 1.005);
  EXPECT_EQ(r.failed_gates, 0) << r.reasons;
}

TEST(JointAccuracy, SiteGradient20AtTheOracleWhereThePapersMethodIsNot) {
  const SiteResult r = RunSite({"gradient 20, 183", 20, false, false, kEqualNoise, 5});
  EXPECT_LE(r.joint.worst_tmi, 1.06);
  EXPECT_LE(r.joint.tensor, 1.06);
  EXPECT_GT(r.artificial.tensor, 1.2);  // the case matters
  EXPECT_EQ(r.failed_gates, 0) << r.reasons;
}

TEST(JointAccuracy, SiteGradient50ExperimentPlanWithDrift) {
  const SiteResult r =
      RunSite({"gradient 50, 136, drift", 50, true, true, kEqualNoise, 5});
  EXPECT_LE(r.joint.worst_tmi, 1.10);
  EXPECT_LE(r.joint.tensor, 1.10);
  EXPECT_GT(r.artificial.tensor, 1.5);
  EXPECT_EQ(r.failed_gates, 0) << r.reasons;
}

TEST(JointAccuracy, OneNoisyHeadDoesNotCostTheQuietSensors) {
  const SiteResult r =
      RunSite({"noise 0.3/0.3/0.3/5", 0, false, false, {0.3, 0.3, 0.3, 5}, 5});
  EXPECT_LE(r.joint.quiet_tmi, 1.06);
  EXPECT_LE(r.joint.tensor, r.artificial.tensor * 1.005);
  EXPECT_GT(r.artificial.quiet_tmi, 1.2);
}

std::string Joined(const std::vector<std::string>& v) {
  std::string s;
  for (const std::string& r : v) s += r + "\n";
  return s;
}

sim::Scenario GradientSite(double magnitude, uint64_t seed) {
  sim::Scenario s;
  s.sensors = RandomPresets(600 + seed);
  s.tmi_noise_nT = 0.1;
  s.gradient_nT_per_m = sim::RandomGradient(magnitude, seed);
  return s;
}

TEST(JointFit, EstimatesTheSiteGradientWithinItsStandardDeviations) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    const sim::Scenario s = GradientSite(30, seed);
    const Result<Calibration> c = Calibrate(sim::Simulate(s, seed).postures, [] {
      CalibrationOptions o;
      o.method = Method::kJoint;
      return o;
    }());
    ASSERT_TRUE(c) << c.error();
    ASSERT_TRUE(c->site && c->site->estimated && c->site->stddev);
    const Mat3 err = c->site->g_L - s.gradient_nT_per_m;
    std::printf(
        "seed %d: gradient error %.3f nT/m (largest σ %.3f), frame %.3f° from P\n",
        int(seed), err.cwiseAbs().maxCoeff(), c->site->stddev->maxCoeff(),
        c->site->frame_to_platform_deg);
    EXPECT_LE(err.cwiseAbs().maxCoeff(), 4 * c->site->stddev->maxCoeff());
    EXPECT_LT(c->site->stddev->maxCoeff(), 1.0);
    EXPECT_TRUE(c->quality.pass) << Joined(c->quality.reasons);
    // 30 nT/m across 0.25 m is far above the 1 nT noise: the paper's method is
    // biased here, and the calibration says so.
    EXPECT_THAT(Joined(c->quality.warnings), ::testing::HasSubstr("site gradient of"));
    for (const SensorCalibration& sc : c->sensors) {
      ASSERT_TRUE(sc.noise_nT && sc.stddev);
      EXPECT_NEAR(*sc.noise_nT, 1.0, 0.1);
    }
  }
}

TEST(JointFit, OutputFrameIsTheArtificialMethodsFrame) {
  sim::Scenario s;
  s.sensors = RandomPresets(42);
  const sim::SimulatedSet set = sim::Simulate(s, 4);
  CalibrationOptions o;
  o.covariance = false;
  o.method = Method::kArtificial;  // not the default any more
  const Result<Calibration> art = Calibrate(set.postures, o);
  o.method = Method::kJoint;
  const Result<Calibration> joint = Calibrate(set.postures, o);
  ASSERT_TRUE(art && joint);
  const Corrector ca(*art), cj(*joint);
  std::vector<Vec3> a, j;
  for (const Posture& p : set.postures) {
    for (int n = 0; n < kSensors; ++n) {
      a.push_back(ca(p)[n]);
      j.push_back(cj(p)[n]);
    }
  }
  const double angle = RotationAngle(FitRotation(j, a, {}), Mat3::Identity()) / kDeg;
  std::printf("joint's output frame is %.5f° from artificial's\n", angle);
  EXPECT_LT(angle, 0.01);
}

TEST(JointFit, MostlyYawPlanFailsTheGradientGateWithAReason) {
  sim::Scenario s = GradientSite(20, 5);
  s.plan = {{sim::PlanStep::Kind::kSweep, 'z', 10.0, 36, Vec3::Zero()},
            {sim::PlanStep::Kind::kRandom, 'z', 0, 6, Vec3::Zero()}};
  CalibrationOptions o;
  o.method = Method::kJoint;
  const Result<Calibration> c = Calibrate(sim::Simulate(s, 5).postures, o);
  ASSERT_TRUE(c) << c.error();
  ASSERT_TRUE(c->site && c->site->stddev);
  std::printf("mostly yaw: largest σ %.3f nT/m, correlation %.4f (%s)\n",
              c->site->stddev->maxCoeff(), c->site->max_correlation,
              c->site->confounded.c_str());
  EXPECT_FALSE(c->quality.pass);
  EXPECT_THAT(Joined(c->quality.reasons),
              ::testing::HasSubstr("do not identify the site gradient"));
  EXPECT_THAT(Joined(c->quality.reasons), ::testing::HasSubstr("yaw"));
}

TEST(JointFit, WithoutAnglesTheGradientIsHeldAtZeroAndTheResidualsTell) {
  for (double magnitude : {0.0, 40.0}) {
    sim::Scenario s = GradientSite(magnitude, 6);
    s.write_attitude = false;
    CalibrationOptions o;
    o.method = Method::kJoint;
    const Result<Calibration> c = Calibrate(sim::Simulate(s, 6).postures, o);
    ASSERT_TRUE(c) << c.error();
    ASSERT_TRUE(c->site);
    EXPECT_FALSE(c->site->estimated);
    EXPECT_EQ(c->site->g_L, Mat3::Zero());
    std::printf("no angles, %.0f nT/m: residuals show %.2f nT/m (z = %.1f)\n", magnitude,
                c->site->unmodelled_nT_per_m, c->site->unmodelled_z);
    const std::string w = Joined(c->quality.warnings);
    EXPECT_THAT(w, ::testing::HasSubstr("held at zero"));
    if (magnitude > 0) {
      EXPECT_GT(c->site->unmodelled_z, 4);
      EXPECT_THAT(w, ::testing::HasSubstr("unmodelled gradient"));
    } else {
      EXPECT_LT(c->site->unmodelled_z, 4);
      EXPECT_THAT(w, ::testing::Not(::testing::HasSubstr("unmodelled gradient")));
    }
  }
}

// The joint fit's own solver (calib/joint_solver.h) against the Ceres solve of
// the same cost (DENSE_SCHUR over the residual blocks of calib/joint_costs.h,
// whose Jacobians tests/residuals_test.cc checks against the autodiff functors):
// the same optimum, σ and gradient, with angles and without, over seeds.
TEST(JointFit, OwnSolverReachesTheCeresOptimum) {
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    sim::Scenario s = GradientSite(seed % 2 ? 25.0 : 0.0, seed);
    s.sensor_noise_each_nT = {0.5, 1.0, 2.0, 4.0};
    s.write_attitude = seed != 4;
    const sim::SimulatedSet set = sim::Simulate(s, seed);
    CalibrationOptions o;
    o.method = Method::kJoint;
    const Result<Calibration> own = Calibrate(set.postures, o);
    o.joint.ceres_solver = true;
    const Result<Calibration> ceres = Calibrate(set.postures, o);
    ASSERT_TRUE(own && ceres) << (own ? ceres.error() : own.error());
    SCOPED_TRACE("seed " + std::to_string(seed));
    EXPECT_TRUE(own->fit.converged);
    for (int n = 0; n < kSensors; ++n) {
      const SensorCalibration &a = own->sensors[n], &b = ceres->sensors[n];
      ASSERT_TRUE(a.stddev && b.stddev && a.noise_nT && b.noise_nT);
      const auto pa = a.params.ToArray(), pb = b.params.ToArray();
      for (int j = 0; j < kSensorParams; ++j) {
        // Both stop at a relative cost change of 1e-10: far inside one σ.
        EXPECT_NEAR(pa[j], pb[j], 1e-3 * (*b.stddev)[j]) << kParamNames[j];
        EXPECT_NEAR((*a.stddev)[j], (*b.stddev)[j], 1e-3 * (*b.stddev)[j]);
      }
      EXPECT_NEAR(*a.noise_nT, *b.noise_nT, 1e-4 * *b.noise_nT);
    }
    ASSERT_TRUE(own->site && ceres->site);
    EXPECT_EQ(own->site->estimated, ceres->site->estimated);
    EXPECT_LT((own->site->g_L - ceres->site->g_L).cwiseAbs().maxCoeff(), 1e-3);
    if (ceres->site->stddev) {
      ASSERT_TRUE(own->site->stddev);
      EXPECT_LT((*own->site->stddev - *ceres->site->stddev).cwiseAbs().maxCoeff(),
                1e-3 * ceres->site->stddev->maxCoeff());
    }
  }
}

}  // namespace
}  // namespace tensorcal::calib
