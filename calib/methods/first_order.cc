// The first-order method (Zhang et al.): each sensor by its scalar fit with the
// model linearised to first order, then rotated onto the artificial reference.
#include "calib/methods/methods.h"

namespace tensorcal::calib::methods {

Status FirstOrder(const MethodInput& in, Calibration* cal, CoreFit* out) {
  const Columns& c = in.columns;
  ScalarFitOptions so;
  so.covariance = false;
  so.max_iterations = in.opt.max_iterations;
  Result<ScalarFit> ref = FitScalar(c.centre, c.tmi, {}, so);
  if (!ref) return Error("first-order reference: " + ref.error());
  cal->reference = ToReference(*ref);
  out->condition = ref->condition;
  out->rank_deficient = ref->rank_deficient;
  out->bref = ApplyScalar(*ref, c.centre);
  return FitScalarThenRotate(c, out->bref, c.tmi, true, cal, &out->condition,
                             &out->rank_deficient);
}

}  // namespace tensorcal::calib::methods
