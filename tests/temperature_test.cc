// Temperature compensation (docs/accuracy.md#temperature-compensation): calibrated on
// postures spanning 10–30 °C, scored on fresh postures at 0, 20 and 40 °C against the
// oracle (the true parameters and true temperature coefficients), the uncompensated fit,
// and the estimation limit (the same model fitted against the true field at each sensor).
#include "calib/temperature.h"

#include <gtest/gtest.h>

#include <cctype>
#include <cstdio>
#include <random>

#include "calib/calibrate.h"
#include "calib/sensor_fit.h"
#include "sim/scenario.h"
#include "tests/sim_helpers.h"

namespace tensorcal::calib {
namespace {

using testing::RandomPresets;
using testing::Score;

// Coefficients of a fluxgate's kind: 5–40 ppm/°C and 0.1–1 nT/°C, either
// sign, different for every sensor and axis.
void RandomCoefficients(uint64_t seed, std::array<SensorParams, kSensors>* s) {
  std::mt19937_64 g(seed);
  std::uniform_real_distribution<double> kc(5e-6, 40e-6), ki(0.1, 1.0), sign(-1, 1);
  for (SensorParams& p : *s) {
    for (int a = 0; a < 3; ++a) {
      p.temp.scale_per_C[a] = kc(g) * (sign(g) < 0 ? -1 : 1);
      p.temp.bias_nT_per_C[a] = ki(g) * (sign(g) < 0 ? -1 : 1);
    }
  }
}

// A rig with random presets and coefficients, the heads ramping from 10 to 30 °C
// over the session (each head a little apart when `per_head`); `postures` random
// ones, or 0: the paper's plan (183, its sweeps on the cooler half).
sim::Scenario TrainingScenario(int seed, int postures, bool per_head) {
  sim::Scenario s;
  s.sensors = RandomPresets(4200 + seed);
  RandomCoefficients(4300 + seed, &s.sensors);
  s.sensor_noise_nT = 1.0;
  s.tmi_noise_nT = 0.1;
  s.plan = postures == 0 ? sim::PaperPlan()
                         : std::vector<sim::PlanStep>{{sim::PlanStep::Kind::kRandom, 'z',
                                                       0, postures, Vec3::Zero()}};
  const int count = postures == 0 ? 183 : postures;
  s.seconds_per_posture = 3;
  sim::TemperatureProfile t;
  t.reference_C = 20;
  t.start_C = 10.5;
  t.ramp_C_per_h = 19.0 / (count * s.seconds_per_posture / 3600.0);
  if (per_head) t.head_offset_C = {-0.5, 0.2, 0.5, -0.2};
  s.temperature = t;
  return s;
}

// Fresh postures of the same rig with every head at temp_C.
sim::SimulatedSet FreshAt(const sim::Scenario& train, double temp_C, uint64_t seed) {
  sim::Scenario s = train;
  s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 2000, Vec3::Zero()}};
  s.temperature->start_C = temp_C;
  s.temperature->ramp_C_per_h = 0;
  s.temperature->head_offset_C = {};
  return sim::Simulate(s, seed);
}

// RMS over sensors of the TMI RMSE and over components of the tensor RMSE of a
// calibration applied at the postures' temperatures.
Score ScoreCal(const Calibration& cal, const sim::SimulatedSet& set) {
  RmseAccumulator acc(cal.baseline_m);
  const Corrector correct(cal);
  for (size_t k = 0; k < set.postures.size(); ++k) {
    acc.Add(correct(set.postures[k]), set.true_tmi[k]);
  }
  Score s;
  for (double x : acc.Tmi()) s.tmi += x * x / kSensors;
  for (double x : acc.Tensor()) s.tensor += x * x / 6;
  s.tmi = std::sqrt(s.tmi);
  s.tensor = std::sqrt(s.tensor);
  return s;
}

// The oracle: the true parameters with their true temperature coefficients.
Calibration Oracle(const sim::Scenario& s) {
  Calibration c;
  c.baseline_m = s.baseline_m;
  for (int n = 0; n < kSensors; ++n) c.sensors[n].params = s.sensors[n];
  TemperatureModel m;
  m.t0_C = s.temperature->reference_C;
  m.source = TemperatureModel::Source::kFitted;
  c.temperature = m;
  return c;
}

// The estimation limit: each sensor's 18 parameters (calib/temperature.h) fitted
// against the true field at it, from the 12-parameter fit against the same.
Calibration Limit(const sim::SimulatedSet& set, double t0_C) {
  Calibration c;
  TemperatureModel m;
  m.t0_C = t0_C;
  m.source = TemperatureModel::Source::kFitted;
  c.temperature = m;
  for (int n = 0; n < kSensors; ++n) {
    std::vector<Vec3> raw, truth;
    std::vector<double> dt;
    for (size_t k = 0; k < set.postures.size(); ++k) {
      raw.push_back(set.postures[k].raw[n]);
      truth.push_back(set.truth_at_sensor[k][n]);
      dt.push_back(*HeadTemp(set.postures[k], n) - t0_C);
    }
    VectorFitOptions vo;
    vo.covariance = false;
    const Result<VectorFit> start = FitSensor(raw, truth, {}, vo);
    TemperatureFitOptions to;
    to.covariance = false;
    const Result<TemperatureSensorFit> f =
        FitSensorTemperature(raw, dt, truth, {}, start->params, to);
    c.sensors[n].params = f->params;
  }
  return c;
}

PostureSet WithoutTemperature(PostureSet ps) {
  for (Posture& p : ps) {
    p.temp_c.reset();
    p.head_temp_c.reset();
  }
  return ps;
}

struct Case {
  const char* name;
  Method method;
  int postures;
  int seeds;
};

class TemperatureAccuracy : public ::testing::TestWithParam<Case> {};

TEST_P(TemperatureAccuracy, TracksTheOracleInsideAndBeyondTheCalibratedRange) {
  const Case& k = GetParam();
  for (int seed = 1; seed <= k.seeds; ++seed) {
    SCOPED_TRACE(std::string(k.name) + " seed " + std::to_string(seed));
    const sim::Scenario s = TrainingScenario(seed, k.postures, seed % 2 == 0);
    const sim::SimulatedSet train = sim::Simulate(s, seed);
    CalibrationOptions opt;
    opt.method = k.method;
    opt.covariance = seed == 1;  // the σ once; the rest for speed
    const Result<Calibration> ours = Calibrate(train.postures, opt);
    const Result<Calibration> plain = Calibrate(WithoutTemperature(train.postures), opt);
    ASSERT_TRUE(ours) << ours.error();
    ASSERT_TRUE(plain) << plain.error();
    ASSERT_TRUE(ours->temperature);
    EXPECT_EQ(ours->temperature->source, TemperatureModel::Source::kFitted);
    EXPECT_FALSE(plain->temperature);
    EXPECT_TRUE(ours->quality.pass);
    EXPECT_NEAR(ours->temperature->t0_C, 20, 0.3);
    EXPECT_LE(ours->temperature->min_C, 10.6);
    EXPECT_GE(ours->temperature->max_C, 29.4);
    if (opt.covariance) {
      for (const SensorCalibration& sc : ours->sensors) {
        ASSERT_TRUE(sc.temp_stddev);
        for (double sd : *sc.temp_stddev) EXPECT_GT(sd, 0);
      }
    }
    const Calibration oracle = Oracle(s);
    for (double t : {0.0, 20.0, 40.0}) {
      const sim::SimulatedSet fresh = FreshAt(s, t, 9100 + seed);
      const Score o = ScoreCal(*ours, fresh);
      const Score best = ScoreCal(oracle, fresh);
      const Score raw = ScoreCal(*plain, fresh);
      const double bound = t == 20.0 ? 1.05 : 1.15;
      std::printf(
          "%s seed %d at %2.0f °C: TMI %.3f (oracle %.3f, uncompensated %.3f) nT,"
          " tensor %.3f (%.3f, %.3f) nT/m\n",
          k.name, seed, t, o.tmi, best.tmi, raw.tmi, o.tensor, best.tensor, raw.tensor);
      EXPECT_LE(o.tmi, bound * best.tmi) << "at " << t << " °C";
      EXPECT_LE(o.tensor, bound * best.tensor) << "at " << t << " °C";
      if (t != 20.0) {
        // 20 °C beyond the mean, the drift is several times the noise.
        EXPECT_GT(raw.tmi, 1.5 * best.tmi) << "at " << t << " °C";
        EXPECT_GT(raw.tensor, 1.5 * best.tensor) << "at " << t << " °C";
      }
    }
    for (int n = 0; n < kSensors; ++n) {
      const TemperatureCoeffs& est = ours->sensors[n].params.temp;
      const TemperatureCoeffs& tru = s.sensors[n].temp;
      // Absolute, in the output frame: the scale drift is per axis of the sensor,
      // which the frame rotation does not touch.
      EXPECT_LT((est.scale_per_C - tru.scale_per_C).cwiseAbs().maxCoeff(), 1.5e-6)
          << "sensor " << n + 1;
      EXPECT_LT((est.bias_nT_per_C - tru.bias_nT_per_C).cwiseAbs().maxCoeff(), 0.1)
          << "sensor " << n + 1;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(
    Methods, TemperatureAccuracy,
    ::testing::Values(Case{"artificial", Method::kArtificial, 1500, 4},
                      Case{"joint", Method::kJoint, 800, 2}),
    [](const ::testing::TestParamInfo<Case>& i) { return std::string(i.param.name); });

// Ratios at 0, 20 and 40 °C averaged over a case's seeds: the calibration's and
// the limit's TMI and tensor RMSE to the oracle's, and the calibration's to the
// limit's; and, summed over the seeds, the TMI excess over the oracle's that the
// temperature adds (its square beyond that at T₀) against the one predicted.
struct LimitSums {
  std::array<Score, 3> ours, limit, ours_to_limit;
  std::array<double, 3> excess2{}, predicted2{};
  void Add(int at, const Score& o, const Score& l, const Score& best, int seeds) {
    ours[at].tmi += o.tmi / best.tmi / seeds;
    ours[at].tensor += o.tensor / best.tensor / seeds;
    limit[at].tmi += l.tmi / best.tmi / seeds;
    limit[at].tensor += l.tensor / best.tensor / seeds;
    ours_to_limit[at].tmi += o.tmi / l.tmi / seeds;
    ours_to_limit[at].tensor += o.tensor / l.tensor / seeds;
    excess2[at] += o.tmi * o.tmi - best.tmi * best.tmi;
  }
};

struct LimitCase {
  const char* name;
  Method method;
  int postures;  // 0: the paper's plan
  int seeds;
  double bound;  // on the calibration's ratio to the limit at 0 and 40 °C
};

// One seed: the calibration, the limit and the oracle scored at 0, 20 and 40 °C.
void AddSeed(const LimitCase& k, int seed, LimitSums* sums) {
  const sim::Scenario s = TrainingScenario(seed, k.postures, seed % 2 == 0);
  const sim::SimulatedSet train = sim::Simulate(s, seed);
  CalibrationOptions opt;
  opt.method = k.method;
  const Result<Calibration> ours = Calibrate(train.postures, opt);
  ASSERT_TRUE(ours) << ours.error();
  ASSERT_TRUE(ours->temperature && ours->temperature->common_stddev);
  const Calibration limit = Limit(train, ours->temperature->t0_C);
  const Calibration oracle = Oracle(s);
  const TemperatureErrorModel predicted(*ours);
  ASSERT_TRUE(predicted.has_prediction());
  for (int at = 0; at < 3; ++at) {
    const double t = 20.0 * at;
    const sim::SimulatedSet fresh = FreshAt(s, t, 9100 + seed);
    sums->Add(at, ScoreCal(*ours, fresh), ScoreCal(limit, fresh), ScoreCal(oracle, fresh),
              k.seeds);
    for (int n = 0; n < kSensors; ++n) {
      const double e = predicted.Predicted(n, t, s.total_nT);
      sums->predicted2[at] += e * e / kSensors;
    }
  }
}

class TemperatureLimit : public ::testing::TestWithParam<LimitCase> {};

// docs/accuracy.md's table: the calibration beside the estimation limit (the same
// model fitted with the true field vectors) and the oracle. Inside the range both
// are at the oracle; beyond it the limit itself is 2–12 % over the oracle (the
// coefficients' own estimation error), and the calibration within `bound` of the
// limit: what it loses is the common drift of the four heads, which no vector
// comparison between them shows and the TMI alone determines. Its standard
// deviations (each sensor's and that common one) predict the excess the
// temperature adds: the prediction apply and the stream flag by.
TEST_P(TemperatureLimit, TheResultBesideTheLimitAndTheErrorItsSigmaPredicts) {
  const LimitCase& k = GetParam();
  LimitSums sums;
  for (int seed = 1; seed <= k.seeds; ++seed) {
    SCOPED_TRACE(std::string(k.name) + " seed " + std::to_string(seed));
    ASSERT_NO_FATAL_FAILURE(AddSeed(k, seed, &sums));
  }
  for (int at = 0; at < 3; ++at) {
    const double measured = sums.excess2[at] - sums.excess2[1];
    std::printf(
        "%s, %d seeds, at %2d °C: TMI/oracle %.3f, limit %.3f, to the limit %.3f; "
        "tensor %.3f, %.3f, %.3f; temperature's TMI excess measured / predicted "
        "%.3f\n",
        k.name, k.seeds, 20 * at, sums.ours[at].tmi, sums.limit[at].tmi,
        sums.ours_to_limit[at].tmi, sums.ours[at].tensor, sums.limit[at].tensor,
        sums.ours_to_limit[at].tensor, at == 1 ? 0.0 : measured / sums.predicted2[at]);
    const double bound = at == 1 ? 1.01 : k.bound;
    EXPECT_LE(sums.ours_to_limit[at].tmi, bound) << "at " << 20 * at << " °C";
    EXPECT_LE(sums.ours_to_limit[at].tensor, bound) << "at " << 20 * at << " °C";
    if (at == 1) continue;
    // Variances over a few seeds' draws of 24 coefficients: within a factor 1.6.
    EXPECT_GT(measured, sums.predicted2[at] / 1.6) << "at " << 20 * at << " °C";
    EXPECT_LT(measured, sums.predicted2[at] * 1.6) << "at " << 20 * at << " °C";
  }
}

INSTANTIATE_TEST_SUITE_P(
    Cases, TemperatureLimit,
    ::testing::Values(LimitCase{"joint, the paper's 183", Method::kJoint, 0, 24, 1.05},
                      LimitCase{"joint, 800", Method::kJoint, 800, 6, 1.02},
                      LimitCase{"artificial, 1500", Method::kArtificial, 1500, 6, 1.02}),
    [](const ::testing::TestParamInfo<LimitCase>& i) {
      std::string n = i.param.name;
      for (char& c : n) c = std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
      return n;
    });

// A set at one temperature leaves the coefficients unfitted and says why; a lab
// model is then held instead of zero.
TEST(TemperatureGate, NoSpreadHoldsTheCoefficientsAndSaysSo) {
  sim::Scenario s = TrainingScenario(1, 400, false);
  s.temperature->ramp_C_per_h = 0;
  s.temperature->start_C = 22;
  const sim::SimulatedSet train = sim::Simulate(s, 3);
  CalibrationOptions opt;
  opt.covariance = false;
  Result<Calibration> cal = Calibrate(train.postures, opt);
  ASSERT_TRUE(cal) << cal.error();
  ASSERT_TRUE(cal->temperature);
  EXPECT_EQ(cal->temperature->source, TemperatureModel::Source::kHeldZero);
  EXPECT_DOUBLE_EQ(cal->temperature->t0_C, 22);
  EXPECT_NE(cal->temperature->why.find("spans only 0.0 °C"), std::string::npos)
      << cal->temperature->why;
  EXPECT_NE(cal->temperature->why.find("held at zero"), std::string::npos);
  EXPECT_FALSE(cal->quality.warnings.empty());
  for (const SensorCalibration& sc : cal->sensors) {
    EXPECT_TRUE(sc.params.temp.IsZero());
    EXPECT_FALSE(sc.temp_stddev);
  }

  std::array<TemperatureCoeffs, kSensors> lab;
  for (int n = 0; n < kSensors; ++n) lab[n] = s.sensors[n].temp;
  opt.lab_temperature = lab;
  cal = Calibrate(train.postures, opt);
  ASSERT_TRUE(cal) << cal.error();
  EXPECT_EQ(cal->temperature->source, TemperatureModel::Source::kLab);
  EXPECT_NE(cal->temperature->why.find("lab model"), std::string::npos);
  for (int n = 0; n < kSensors; ++n) {
    EXPECT_EQ(cal->sensors[n].params.temp.scale_per_C, lab[n].scale_per_C);
  }
  // The gate is settable: at 30 °C a 10–30 °C set is not enough either.
  opt.gates.min_temperature_span_C = 30;
  sim::Scenario wide = TrainingScenario(1, 400, false);
  cal = Calibrate(sim::Simulate(wide, 3).postures, opt);
  ASSERT_TRUE(cal) << cal.error();
  EXPECT_EQ(cal->temperature->source, TemperatureModel::Source::kLab);
  EXPECT_NE(cal->temperature->why.find("less than the 30.0 °C"), std::string::npos)
      << cal->temperature->why;
}

TEST(TemperatureGate, MixedOrMissingTemperaturesAreErrors) {
  sim::Scenario s = TrainingScenario(2, 100, false);
  sim::SimulatedSet train = sim::Simulate(s, 5);
  train.postures[7].temp_c.reset();
  CalibrationOptions opt;
  Result<Calibration> cal = Calibrate(train.postures, opt);
  ASSERT_FALSE(cal);
  EXPECT_NE(cal.error().find("posture 8 has no temperature"), std::string::npos)
      << cal.error();
  opt.lab_temperature = std::array<TemperatureCoeffs, kSensors>{};
  cal = Calibrate(WithoutTemperature(train.postures), opt);
  ASSERT_FALSE(cal);
  EXPECT_NE(cal.error().find("carry no temperature"), std::string::npos);
}

}  // namespace
}  // namespace tensorcal::calib
