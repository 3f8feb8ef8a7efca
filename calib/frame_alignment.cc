// The parameters' accuracy with the output frame's rotation removed
// (calib/frame_alignment.h).
#include "calib/frame_alignment.h"

#include <algorithm>
#include <vector>

#include "calib/metrics.h"
#include "calib/sensor_fit.h"

namespace tensorcal::calib {

Mat3 FrameRotation(const SensorSet& estimated, const SensorSet& truth) {
  std::vector<Vec3> from, to;
  for (int n = 0; n < kSensors; ++n) {
    const Mat3 te = Misalignment(estimated[n]);
    const Mat3 tt = Misalignment(truth[n]);
    for (int a = 0; a < 3; ++a) {
      from.push_back(te.col(a));
      to.push_back(tt.col(a));
    }
  }
  return FitRotation(from, to, {});
}

SensorSet AlignFrame(const SensorSet& estimated, const Mat3& u) {
  SensorSet aligned = estimated;
  for (SensorParams& p : aligned) {
    const Vec3 ang = AttitudeAngles(u * Misalignment(p));
    p.alpha = ang.x();
    p.beta = ang.y();
    p.gamma = ang.z();
  }
  return aligned;
}

ParameterAccuracy CompareParameters(const SensorSet& estimated, const SensorSet& truth) {
  ParameterAccuracy a;
  const SensorSet aligned = AlignFrame(estimated, FrameRotation(estimated, truth));
  for (int n = 0; n < kSensors; ++n) {
    a.pmea_aligned =
        std::min(a.pmea_aligned, MinPmea(aligned[n].ToArray(), truth[n].ToArray()).value);
  }
  for (int n = 0; n < kSensors; ++n) {
    const auto e = estimated[n].ToArray(), p = truth[n].ToArray();
    for (int j = 0; j < kSensorParams; ++j) {
      const double t = PmeaTerm(e[j], p[j]);
      a.pmea_all = std::min(a.pmea_all, t);
      if (j < 9) a.pmea_intrinsic = std::min(a.pmea_intrinsic, t);
    }
    for (int m = 0; m < kSensors; ++m) {
      const Mat3 est =
          Misalignment(estimated[n]).transpose() * Misalignment(estimated[m]);
      const Mat3 tru = Misalignment(truth[n]).transpose() * Misalignment(truth[m]);
      a.relative_misalignment_deg =
          std::max(a.relative_misalignment_deg, RotationAngle(est, tru) / kDeg);
    }
  }
  return a;
}

}  // namespace tensorcal::calib
