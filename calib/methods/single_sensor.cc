// The single-sensor method (Pang et al.): sensor 1's scalar-calibrated output is
// the vector reference the other three are fitted against.
#include <algorithm>

#include "calib/methods/methods.h"

namespace tensorcal::calib::methods {

Status SingleSensor(const MethodInput& in, Calibration* cal, CoreFit* out) {
  const Columns& c = in.columns;
  ScalarFitOptions so;
  so.covariance = in.opt.covariance;
  so.max_iterations = in.opt.max_iterations;
  Result<ScalarFit> s1 = FitScalar(c.raw[0], c.tmi, {}, so);
  if (!s1) return Error("sensor 1 (reference): " + s1.error());
  cal->sensors[0].params = s1->params;
  if (s1->stddev) {
    std::array<double, kSensorParams> sd{};
    std::copy(s1->stddev->begin(), s1->stddev->end(), sd.begin());
    cal->sensors[0].stddev = sd;
  }
  out->condition = s1->condition;
  out->rank_deficient = s1->rank_deficient;
  out->bref = ApplyScalar(*s1, c.raw[0]);
  return FitAllSensors(c, out->bref, out->w, in.opt, 1, cal, &out->condition,
                       &out->rank_deficient);
}

}  // namespace tensorcal::calib::methods
