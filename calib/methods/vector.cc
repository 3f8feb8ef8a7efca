// The vector method: every sensor's 12 parameters against the vector reference
// the platform gives (ref_x/y/z columns, or its angles with a known field).
#include "calib/methods/methods.h"

namespace tensorcal::calib::methods {
namespace {

Result<std::vector<Vec3>> VectorReference(const PostureSet& ps,
                                          const CalibrationOptions& opt) {
  std::vector<Vec3> ref;
  ref.reserve(ps.size());
  for (const Posture& p : ps) {
    if (p.ref) {
      ref.push_back(*p.ref);
    } else if (p.attitude && opt.known_field_L) {
      ref.push_back(
          AttitudeMatrix(p.attitude->x(), p.attitude->y(), p.attitude->z()).transpose() *
          *opt.known_field_L);
    } else {
      return Error("method vector needs a vector reference: posture " +
                   std::to_string(p.id) +
                   " has no ref_x/y/z columns (nor platform angles with a known field)");
    }
  }
  return ref;
}

}  // namespace

Status Vector(const MethodInput& in, Calibration* cal, CoreFit* out) {
  Result<std::vector<Vec3>> ref = VectorReference(in.postures, in.opt);
  if (!ref) return Error(ref.error());
  return FitAgainstReference(in, &*ref, in.opt.covariance, cal, out);
}

}  // namespace tensorcal::calib::methods
