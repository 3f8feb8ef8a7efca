// Tests of the sensor error model and its decomposition
// (docs/spec.md#the-sensor-error-model, docs/spec.md#the-12-parameter-fit).
#include "calib/model.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <random>

#include "calib/calibrate.h"
#include "sim/scenario.h"

namespace tensorcal::calib {
namespace {

SensorParams RandomParams(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> ang(-5 * kDeg, 5 * kDeg), sc(0.7, 1.4),
      bias(-500, 500);
  SensorParams p;
  p.theta = ang(rng);
  p.phi = ang(rng);
  p.psi = ang(rng);
  p.c = Vec3(sc(rng), sc(rng), sc(rng));
  p.i = Vec3(bias(rng), bias(rng), bias(rng));
  p.alpha = ang(rng);
  p.beta = ang(rng);
  p.gamma = ang(rng);
  return p;
}

TEST(Model, CorrectionInvertsForward) {
  std::mt19937_64 rng(3);
  for (int t = 0; t < 50; ++t) {
    const SensorParams p = RandomParams(rng);
    const Vec3 b(30000.0 - 1000 * t, -12000, 41000);
    EXPECT_LT((Correct(p, Forward(p, b)) - b).norm(), 1e-8);
  }
}

// The per-frame corrector with temperatures inverts the forward model of the
// sensors at that temperature, and is the plain corrector at T₀ or without a model.
TEST(Model, TheCorrectorAtATemperatureInvertsTheSensorsAtThatTemperature) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> ppm(-40, 40), nt(-1, 1), temp(-10, 50);
  Calibration cal;
  for (auto& s : cal.sensors) {
    s.params = RandomParams(rng);
    s.params.temp.scale_per_C = Vec3(ppm(rng), ppm(rng), ppm(rng)) * 1e-6;
    s.params.temp.bias_nT_per_C = Vec3(nt(rng), nt(rng), nt(rng));
  }
  const Corrector plain(cal);
  cal.temperature = TemperatureModel{.t0_C = 20.0};
  const Corrector with(cal);
  const Vec3 b(21000, -4000, 43000);
  for (int k = 0; k < 20; ++k) {
    std::array<double, kSensors> t;
    std::array<Vec3, kSensors> raw;
    for (int n = 0; n < kSensors; ++n) {
      t[n] = temp(rng);
      raw[n] = Forward(AtTemperature(cal.sensors[n].params, t[n] - 20.0), b);
    }
    const PostureVectors out = with(raw, t), at_t0 = plain(raw, t);
    for (int n = 0; n < kSensors; ++n) {
      EXPECT_LT((out[n] - b).norm(), 1e-7) << "sensor " << n << " at " << t[n] << " °C";
      EXPECT_EQ(at_t0[n], plain(raw)[n]);  // no model: temperatures are ignored
    }
  }
  EXPECT_TRUE(with.has_temperature());
  EXPECT_FALSE(plain.has_temperature());
}

TEST(Model, ClosedFormMIsTheInverseOfCA) {
  std::mt19937_64 rng(4);
  for (int t = 0; t < 50; ++t) {
    SensorParams p = RandomParams(rng);
    p.alpha = p.beta = p.gamma = 0;
    p.i.setZero();
    // Forward with T = I, i = 0 is C·A·b, so C·A = [Forward(e_x) Forward(e_y)
    // Forward(e_z)].
    Mat3 ca;
    for (int j = 0; j < 3; ++j) ca.col(j) = Forward(p, Vec3::Unit(j));
    EXPECT_LT((CorrectionMatrix(p) - ca.inverse()).norm(), 1e-12);
    const Mat3 m = CorrectionMatrix(p);
    EXPECT_EQ(m(1, 0), 0.0);
    EXPECT_EQ(m(2, 0), 0.0);
    EXPECT_EQ(m(2, 1), 0.0);
  }
}

TEST(Model, DecomposeRecoversAllTwelveParameters) {
  std::mt19937_64 rng(5);
  for (int t = 0; t < 100; ++t) {
    const SensorParams p = RandomParams(rng);
    const Mat3 g = CalibrationMatrix(p);
    const std::optional<SensorParams> q = Decompose(g, -g * p.i);
    ASSERT_TRUE(q.has_value());
    const auto a = p.ToArray(), b = q->ToArray();
    for (int j = 0; j < kSensorParams; ++j) {
      EXPECT_NEAR(a[j], b[j], 1e-9 * std::max(1.0, std::abs(a[j]))) << kParamNames[j];
    }
  }
}

TEST(Model, DecomposeRefusesAReflection) {
  const SensorParams p = sim::PaperPresets()[0];
  Mat3 g = CalibrationMatrix(p);
  g.col(1) *= -1;  // the y axis wired with the wrong sign
  EXPECT_FALSE(Decompose(g, Vec3::Zero()).has_value());
}

TEST(Model, AttitudeAnglesRoundTrip) {
  for (double r : {-170.0, -30.0, 0.0, 45.0, 179.0}) {
    for (double p : {-89.0, -20.0, 0.0, 60.0}) {
      for (double y : {-120.0, 0.0, 7.0, 175.0}) {
        const Vec3 a = AttitudeAngles(AttitudeMatrix(r * kDeg, p * kDeg, y * kDeg));
        EXPECT_NEAR(a.x() / kDeg, r, 1e-9);
        EXPECT_NEAR(a.y() / kDeg, p, 1e-9);
        EXPECT_NEAR(a.z() / kDeg, y, 1e-9);
      }
    }
  }
}

TEST(Model, RotationsFollowSpecConventions) {
  // Rz(90°) takes x to y (active, right-handed).
  EXPECT_LT((Rz(kPi / 2) * Vec3::UnitX() - Vec3::UnitY()).norm(), 1e-15);
  EXPECT_LT((Rx(kPi / 2) * Vec3::UnitY() - Vec3::UnitZ()).norm(), 1e-15);
  EXPECT_LT((Ry(kPi / 2) * Vec3::UnitZ() - Vec3::UnitX()).norm(), 1e-15);
  // F_L = F (cos I cos D, cos I sin D, sin I): down-pointing for positive I.
  const Vec3 f = EarthField(55000, 60 * kDeg, -7 * kDeg);
  EXPECT_NEAR(f.norm(), 55000, 1e-9);
  EXPECT_NEAR(f.z(), 55000 * std::sin(60 * kDeg), 1e-9);
  EXPECT_LT(f.y(), 0);
}

TEST(Model, RotationAngleIsAccurateForTinyAngles) {
  const double a = 1e-7;
  EXPECT_NEAR(RotationAngle(Rz(a), Mat3::Identity()), a, 1e-15);
  EXPECT_NEAR(RotationAngle(Rx(0.3) * Ry(0.2), Rx(0.3) * Ry(0.2 + a)), a, 1e-13);
}

// The simulated heads follow the profile, and read what sensors with their true
// coefficients read at that temperature.
TEST(Model, SimulatedPosturesCarryTheProfilesTemperatures) {
  sim::Scenario s;  // the paper's
  s.sensor_noise_nT = 0;
  s.sensors[2].temp.scale_per_C = Vec3(20e-6, -10e-6, 5e-6);
  s.sensors[2].temp.bias_nT_per_C = Vec3(0.5, 0, -0.3);
  s.temperature = sim::TemperatureProfile{.start_C = 10, .ramp_C_per_h = 36};
  s.temperature->steps = {{900, 5.0}};
  std::string why;
  ASSERT_TRUE(s.IsValid(&why)) << why;
  const sim::SimulatedSet set = sim::Simulate(s, 1);
  for (const Posture& p : set.postures) {
    const double t = 10 + 0.01 * p.time_s + (p.time_s >= 900 ? 5 : 0);
    ASSERT_TRUE(p.temp_c.has_value());
    EXPECT_NEAR(*p.temp_c, t, 1e-9);
    EXPECT_FALSE(p.head_temp_c.has_value());  // the heads agree
    const Vec3 want =
        Forward(AtTemperature(s.sensors[2], t - 20), set.truth_at_sensor[p.id - 1][2]);
    EXPECT_LT((p.raw[2] - want).norm(), 1e-6) << "posture " << p.id;
  }
  s.temperature->head_offset_C = {0, 1, 2, 3};
  const sim::SimulatedSet heads = sim::Simulate(s, 1);
  ASSERT_TRUE(heads.postures[0].head_temp_c.has_value());
  EXPECT_DOUBLE_EQ((*heads.postures[0].head_temp_c)[3], 13.0);
  EXPECT_DOUBLE_EQ(*heads.postures[0].temp_c, 11.5);
}

}  // namespace
}  // namespace tensorcal::calib
