// Calibration of the four-sensor cross: the orchestration of the method's fit
// (calib/method_table.h), the temperature rounds (calib/temperature_rounds.h)
// and the verdict (calib/verdict.h).
#include "calib/calibrate.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <chrono>
#include <cmath>

#include "calib/method_fit.h"
#include "calib/stopwatch.h"
#include "calib/temperature_rounds.h"
#include "calib/verdict.h"

namespace tensorcal::calib {

// Joint: never worse than the paper's method in the tests (tests/joint_test.cc,
// tests/generalization_test.cc) and at the oracle where the paper's assumptions
// break (docs/accuracy.md); artificial stays available as the paper's method.
Method DefaultMethod() { return Method::kJoint; }

bool CalibrationOptions::IsValid(std::string* error) const {
  if (!(baseline_m > 0)) {
    *error = "baseline_m must be > 0";
    return false;
  }
  if (!(outlier_sigma > 2)) {
    *error = "outlier_sigma must be > 2";
    return false;
  }
  if (max_iterations < 0) {
    *error = "max_iterations must be ≥ 0";
    return false;
  }
  if (!joint.IsValid(error)) return false;
  return gates.IsValid(error);
}

double Coverage(std::span<const Vec3> field, Vec3* least_axis) {
  if (field.size() < 2) {
    *least_axis = Vec3::UnitZ();
    return 0;
  }
  Vec3 mean = Vec3::Zero();
  Mat3 s = Mat3::Zero();
  for (const Vec3& b : field) {
    const Vec3 u = b.normalized();
    mean += u;
    s += u * u.transpose();
  }
  mean /= double(field.size());
  s = s / double(field.size()) - mean * mean.transpose();
  const Eigen::SelfAdjointEigenSolver<Mat3> es(s);
  *least_axis = es.eigenvectors().col(0);
  if (least_axis->cwiseAbs().maxCoeff() == std::abs(least_axis->minCoeff())) {
    *least_axis = -*least_axis;  // print the axis with its largest entry positive
  }
  return std::max(0.0, es.eigenvalues()(0));
}

Corrector::Corrector(const std::array<SensorParams, kSensors>& s) {
  for (int n = 0; n < kSensors; ++n) {
    g_[n] = CalibrationMatrix(s[n]);
    i_[n] = s[n].i;
  }
}

Corrector::Corrector(const Calibration& cal) {
  for (int n = 0; n < kSensors; ++n) {
    const SensorParams& p = cal.sensors[n].params;
    g_[n] = CalibrationMatrix(p);
    i_[n] = p.i;
    kc_[n] = p.temp.scale_per_C;
    ki_[n] = p.temp.bias_nT_per_C;
  }
  if (cal.temperature) {
    temperature_ = true;
    t0_C_ = cal.temperature->t0_C;
  }
}

TemperatureErrorModel::TemperatureErrorModel(const Calibration& cal) {
  if (!cal.temperature) return;
  const TemperatureModel& m = *cal.temperature;
  has_model_ = true;
  t0_C_ = m.t0_C;
  min_C_ = m.min_C;
  max_C_ = m.max_C;
  has_prediction_ = m.source == TemperatureModel::Source::kFitted;
  for (int n = 0; n < kSensors; ++n) {
    const SensorCalibration& s = cal.sensors[n];
    if (!s.temp_stddev) {
      has_prediction_ = false;
      continue;
    }
    for (int a = 0; a < 3; ++a) {
      auto var = [&](int j) {
        const double common = m.common_stddev ? (*m.common_stddev)[j] : 0.0;
        return (*s.temp_stddev)[j] * (*s.temp_stddev)[j] + common * common;
      };
      bias2_[n] += var(3 + a) / (3 * s.params.c[a] * s.params.c[a]);
      scale2_[n] += var(a) / 5;
    }
  }
}

double TemperatureErrorModel::Predicted(int n, double temp_C, double field_nT) const {
  if (!has_prediction_) return 0;
  const double dt = temp_C - t0_C_;
  return std::abs(dt) * std::sqrt(bias2_[n] + field_nT * field_nT * scale2_[n]);
}

TemperatureErrorModel::Assessment TemperatureErrorModel::Assess(
    const std::array<double, kSensors>& temp_C, double field_nT,
    const Limits& limits) const {
  Assessment a;
  if (!has_model_) return a;
  if (has_prediction_) a.predicted_error_nT = 0.0;
  for (int n = 0; n < kSensors; ++n) {
    const double t = temp_C[n];
    const bool beyond = t < min_C_ || t > max_C_;
    if (!has_prediction_) {
      a.out_of_range =
          a.out_of_range || t < min_C_ - limits.margin_C || t > max_C_ + limits.margin_C;
      continue;
    }
    const double e = Predicted(n, t, field_nT);
    a.predicted_error_nT = std::max(*a.predicted_error_nT, e);
    a.out_of_range = a.out_of_range || (beyond && e > limits.max_predicted_error_nT);
  }
  return a;
}

Result<Calibration> Calibrate(const PostureSet& ps, const CalibrationOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!opt.IsValid(&why)) return Error("invalid calibration options: " + why);
  const int need = MinPostures(opt.method);
  if (static_cast<int>(ps.size()) < need) {
    return Error("method " + std::string(MethodName(opt.method)) + " needs at least " +
                 std::to_string(need) + " postures, got " + std::to_string(ps.size()));
  }
  Result<std::optional<TemperatureModel>> model = PlanTemperature(ps, opt);
  if (!model) return Error(model.error());
  Calibration cal;
  cal.method = opt.method;
  cal.baseline_m = opt.baseline_m;
  cal.postures = static_cast<int>(ps.size());
  for (int n = 0; n < kSensors; ++n) cal.sensors[n].id = n + 1;
  Result<CoreFit> core =
      *model ? FitWithTemperature(ps, opt, **model, &cal) : FitMethod(ps, opt, &cal);
  if (!core) return Error(core.error());
  {
    const ScopeTimer t(&cal.fit.phases.verdict_ms);
    GiveVerdict(ps, opt, *core, &cal);
  }
  cal.fit.solve_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
          .count();
  return cal;
}

}  // namespace tensorcal::calib
