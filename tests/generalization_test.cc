// The default method on unseen posture sets, scored on fresh clean data against
// the oracle (true parameters) and the paper's plain least squares.
#include <gtest/gtest.h>

#include "calib/calibrate.h"
#include "sim/scenario.h"
#include "tests/sim_helpers.h"

namespace tensorcal::calib {
namespace {

using testing::ParamsOf;
using testing::RandomPresets;
using testing::Score;
using testing::ScoreOn;

struct Case {
  const char* name;
  int postures;  // 136: experiment plan, 183: paper plan, else random
  double outlier_fraction;
  double tolerance;  // allowed excess over the oracle's RMSE
  int seeds;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class Generalization : public ::testing::TestWithParam<Case> {};

TEST_P(Generalization, DefaultMethodTracksTheOracleAndNeverLosesToLeastSquares) {
  const Case& k = GetParam();
  const double noises[3] = {0.5, 1.0, 3.0};
  for (int seed = 1; seed <= k.seeds; ++seed) {
    SCOPED_TRACE(std::string(k.name) + " seed " + std::to_string(seed));
    sim::Scenario s;
    s.sensors = RandomPresets(7000 + seed);
    s.sensor_noise_nT = noises[seed % 3];
    s.tmi_noise_nT = 0.1;
    if (seed % 2) {  // a diurnal drift during the session
      s.drift_nT_per_h = 40;
      s.diurnal_amplitude_nT = 15;
      s.diurnal_period_h = 6;
    }
    s.outlier_fraction = k.outlier_fraction;
    if (k.postures == 136) {
      s.plan = sim::ExperimentPlan();
    } else if (k.postures == 183) {
      s.plan = sim::PaperPlan();
    } else {
      s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, k.postures, Vec3::Zero()}};
      s.seconds_per_posture = 1800.0 / k.postures;
    }
    const sim::SimulatedSet train = sim::Simulate(s, seed);
    sim::Scenario clean = s;  // same rig, no faults, no drift
    clean.outlier_fraction = 0;
    clean.drift_nT_per_h = clean.diurnal_amplitude_nT = 0;
    clean.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 3000, Vec3::Zero()}};
    const sim::SimulatedSet fresh = sim::Simulate(clean, 9000 + seed);

    CalibrationOptions opt;
    opt.covariance = false;
    const Result<Calibration> ours = Calibrate(train.postures, opt);
    opt.robust = false;
    const Result<Calibration> plain = Calibrate(train.postures, opt);
    ASSERT_TRUE(ours && plain);
    const Score o = ScoreOn(ParamsOf(*ours), fresh, s.baseline_m);
    const Score p = ScoreOn(ParamsOf(*plain), fresh, s.baseline_m);
    const Score best = ScoreOn(s.sensors, fresh, s.baseline_m);
    EXPECT_LE(o.tmi, best.tmi * (1 + k.tolerance));
    EXPECT_LE(o.tensor, best.tensor * (1 + k.tolerance));
    EXPECT_LE(o.tmi, p.tmi * (1 + 1e-4));
    EXPECT_LE(o.tensor, p.tensor * (1 + 1e-4));
    if (k.outlier_fraction > 0) {
      // Plain least squares' TMI excess over the oracle is an order of magnitude
      // larger than ours (its tensor suffers less: a bad TMI reading shifts the
      // common reference, which cancels in the differences), and every faulty
      // posture is named.
      EXPECT_GT(p.tmi - best.tmi, 10 * (o.tmi - best.tmi));
      for (int id : train.outliers) {
        EXPECT_NE(std::find(ours->outliers.begin(), ours->outliers.end(), id),
                  ours->outliers.end())
            << "outlier posture " << id << " not found";
      }
    } else {
      EXPECT_LE(ours->outliers.size(), k.postures / 10000 + 1);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Scenarios, Generalization,
                         ::testing::Values(Case{"paper_plan_183", 183, 0.0, 0.08, 8},
                                           Case{"experiment_plan_136", 136, 0.0, 0.12, 8},
                                           Case{"outliers_183", 183, 0.05, 0.15, 8},
                                           Case{"random_100000", 100000, 0.0, 0.01, 2}),
                         [](const ::testing::TestParamInfo<Case>& i) {
                           return std::string(i.param.name);
                         });

}  // namespace
}  // namespace tensorcal::calib
