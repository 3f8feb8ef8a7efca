// The steps the calibration methods share (calib/method_fit.h).
#include "calib/method_fit.h"

#include <algorithm>
#include <cstdio>
#include <limits>

#include "calib/method_table.h"
#include "calib/outliers.h"
#include "calib/sensor_fit.h"
#include "calib/stopwatch.h"

namespace tensorcal::calib {

std::string detail::Format(const char* fmt, double a, double b, double c, double d) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, d);
  return buf;
}

Columns::Columns(const PostureSet& ps) {
  for (auto& r : raw) r.reserve(ps.size());
  centre.reserve(ps.size());
  tmi.reserve(ps.size());
  for (const Posture& p : ps) {
    for (int n = 0; n < kSensors; ++n) raw[n].push_back(p.raw[n]);
    centre.push_back(CentreReading(p));
    tmi.push_back(p.tmi);
    ids.push_back(p.id);
  }
}

std::vector<Vec3> ApplyScalar(const ScalarFit& fit, std::span<const Vec3> raw) {
  std::vector<Vec3> out(raw.size());
  for (size_t k = 0; k < raw.size(); ++k) out[k] = fit.Apply(raw[k]);
  return out;
}

ReferenceCalibration ToReference(const ScalarFit& f) {
  // Finite, as Quality::condition (Judge), for calibration.json.
  return {f.params, f.stddev, std::min(f.condition, std::numeric_limits<double>::max())};
}

// Fits the 12 parameters of every sensor against bref.
Status FitAllSensors(const Columns& c, const std::vector<Vec3>& bref,
                     const std::vector<double>& w, const CalibrationOptions& opt,
                     int first_sensor, Calibration* cal, double* max_condition,
                     bool* rank_deficient) {
  VectorFitOptions vo;
  vo.covariance = opt.covariance;
  vo.max_iterations = opt.max_iterations;
  // An undetermined reference can itself turn a sensor's fit left-handed.
  if (*rank_deficient) vo.wiring_max_condition = 0;
  for (int n = first_sensor; n < kSensors; ++n) {
    Result<VectorFit> fit = FitSensor(c.raw[n], bref, w, vo);
    if (!fit) return Error("sensor " + std::to_string(n + 1) + ": " + fit.error());
    cal->sensors[n].params = fit->params;
    cal->sensors[n].stddev = fit->stddev;
    cal->fit.converged = cal->fit.converged && fit->converged;
    *max_condition = std::max(*max_condition, fit->condition);
    *rank_deficient = *rank_deficient || fit->rank_deficient;
  }
  return Status::Ok();
}

// Scalar calibration of each sensor on its own followed by a rotation onto bref.
Status FitScalarThenRotate(const Columns& c, const std::vector<Vec3>& bref,
                           std::span<const double> tmi, bool first_order,
                           Calibration* cal, double* max_condition,
                           bool* rank_deficient) {
  ScalarFitOptions so;
  so.covariance = false;
  for (int n = 0; n < kSensors; ++n) {
    Result<ScalarFit> s = first_order ? FitScalarFirstOrder(c.raw[n], tmi)
                                      : FitScalar(c.raw[n], tmi, {}, so);
    if (!s) return Error("sensor " + std::to_string(n + 1) + ": " + s.error());
    const std::vector<Vec3> ideal = ApplyScalar(*s, c.raw[n]);
    const Mat3 t = FitRotation(ideal, bref, {});
    SensorParams p = s->params;
    const Vec3 a = AttitudeAngles(t);
    p.alpha = a.x();
    p.beta = a.y();
    p.gamma = a.z();
    cal->sensors[n].params = p;
    *max_condition = std::max(*max_condition, s->condition);
    *rank_deficient = *rank_deficient || s->rank_deficient;
  }
  return Status::Ok();
}

Status FitAgainstReference(const MethodInput& in, std::vector<Vec3>* fixed,
                           bool sensor_covariance, Calibration* cal, CoreFit* out) {
  const Columns& c = in.columns;
  const CalibrationOptions& opt = in.opt;
  SolvePhases& t = cal->fit.phases;
  const ReferenceBuilder build{c, fixed};
  if (opt.robust) {
    const ScopeTimer timer(&t.outliers_ms);
    SearchOutliers(c, build, opt, out);
  }
  if (fixed) {
    out->bref = std::move(*fixed);
  } else {
    ScalarFitOptions so;
    so.covariance = opt.covariance;
    so.max_iterations = opt.max_iterations;
    Result<ScalarFit> ref = Error("not run");
    {
      const ScopeTimer timer(&t.reference_ms);
      ref = FitScalar(c.centre, c.tmi, out->w, so);
    }
    if (!ref) return Error("artificial reference: " + ref.error());
    cal->reference = ToReference(*ref);
    cal->fit.converged = ref->converged;
    out->condition = ref->condition;
    out->rank_deficient = out->rank_deficient || ref->rank_deficient;
    out->bref = ApplyScalar(*ref, c.centre);
  }
  CalibrationOptions start = opt;
  start.covariance = sensor_covariance;
  const ScopeTimer timer(&t.sensors_ms);
  return FitAllSensors(c, out->bref, out->w, start, 0, cal, &out->condition,
                       &out->rank_deficient);
}

Result<CoreFit> FitMethod(const PostureSet& ps, const CalibrationOptions& opt,
                          Calibration* cal) {
  const Columns c(ps);
  CoreFit out;
  out.w.assign(c.size(), 1.0);
  if (Status s = RowOf(opt.method).fit(MethodInput{ps, c, opt}, cal, &out); !s) {
    return Error(s.error());
  }
  return out;
}

}  // namespace tensorcal::calib
