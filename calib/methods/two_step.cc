// The two-step method (Yin et al.): everything scalar against the constant mean
// TMI, each sensor then rotated onto the artificial reference.
#include <numeric>

#include "calib/methods/methods.h"

namespace tensorcal::calib::methods {

Status TwoStep(const MethodInput& in, Calibration* cal, CoreFit* out) {
  const Columns& c = in.columns;
  const double mean_f = std::accumulate(c.tmi.begin(), c.tmi.end(), 0.0) / c.size();
  const std::vector<double> constant(c.size(), mean_f);
  ScalarFitOptions so;
  so.covariance = false;
  so.max_iterations = in.opt.max_iterations;
  Result<ScalarFit> ref = FitScalar(c.centre, constant, {}, so);
  if (!ref) return Error("two-step reference: " + ref.error());
  cal->reference = ToReference(*ref);
  out->condition = ref->condition;
  out->rank_deficient = ref->rank_deficient;
  out->bref = ApplyScalar(*ref, c.centre);
  return FitScalarThenRotate(c, out->bref, constant, false, cal, &out->condition,
                             &out->rank_deficient);
}

}  // namespace tensorcal::calib::methods
