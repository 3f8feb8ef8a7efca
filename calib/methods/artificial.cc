// The artificial method (the paper's): an artificial reference sensor at the
// centre by its scalar (TMI) fit, then every sensor's 12 parameters against it.
#include "calib/methods/methods.h"

namespace tensorcal::calib::methods {

Status Artificial(const MethodInput& in, Calibration* cal, CoreFit* out) {
  return FitAgainstReference(in, nullptr, in.opt.covariance, cal, out);
}

}  // namespace tensorcal::calib::methods
