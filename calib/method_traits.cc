// The methods' table, and the reference vectors it names.
#include "calib/method_traits.h"

#include "calib/model.h"

namespace tensorcal::calib {

const MethodTraits& Traits(Method m) {
  for (const MethodTraits& t : kMethodTraits)
    if (t.method == m) return t;
  return kMethodTraits[0];  // unreachable: every Method has its row (a test checks)
}

ReferenceVectors::ReferenceVectors(const Calibration& c)
    : source_(Traits(c.method).reference) {
  if (source_ == ReferenceSource::kArtificialSensor && c.reference) {
    m0_ = CorrectionMatrix(c.reference->params);
    i0_ = c.reference->params.i;
  }
}

Vec3 ReferenceVectors::operator()(const Posture& p,
                                  const PostureVectors& calibrated) const {
  const PostureVectors& b = calibrated;
  if (m0_) return *m0_ * (CentreReading(p) - i0_);
  if (source_ == ReferenceSource::kPlatformVector && p.ref) return *p.ref;
  if (source_ == ReferenceSource::kSensor1) return b[0];
  return (b[0] + b[1] + b[2] + b[3]) / 4.0;
}

}  // namespace tensorcal::calib
