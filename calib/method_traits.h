// What each calibration method's result means to the code that shows or stores
// it — the frame its output is in, and what that frame is referred to — so that
// the report and calibration.json never switch on Method (its name and minimum
// postures are MethodName and MinPostures, calibrate.h).
//
//   const calib::MethodTraits& t = calib::Traits(cal.method);
//   json["frame"] = t.frame;                      // "artificial-reference"
//   calib::ReferenceVectors ref(cal);             // the vectors the output is
//   Vec3 r = ref(posture, Corrector(cal)(posture));  // compared with, per posture
//
// A new method is one row of kMethodTraits (and its fit in calibrate.cc).
#pragma once

#include <array>
#include <optional>
#include <string_view>

#include "calib/calibrate.h"

namespace tensorcal::calib {

// Which vector a posture's calibrated readings are referred to in the report.
enum class ReferenceSource {
  kArtificialSensor,  // the fitted artificial reference sensor (Calibration::reference)
  kPlatformVector,    // the posture's platform-given vector (Posture::ref)
  kSensor1,           // sensor 1, calibrated: the others are referred to it
  kMeanOfSensors,     // the mean of the four calibrated sensors
};

struct MethodTraits {
  Method method;
  std::string_view frame;           // calibration.json "frame"
  std::string_view reference_name;  // the output frame, in words (the report)
  ReferenceSource reference;        // what the report compares with
};

inline constexpr std::array<MethodTraits, 6> kMethodTraits = {{
    {Method::kArtificial, "artificial-reference", "artificial reference",
     ReferenceSource::kArtificialSensor},
    {Method::kVector, "platform", "platform vector reference",
     ReferenceSource::kPlatformVector},
    {Method::kTwoStep, "artificial-reference", "artificial reference",
     ReferenceSource::kArtificialSensor},
    {Method::kFirstOrder, "artificial-reference", "artificial reference",
     ReferenceSource::kArtificialSensor},
    {Method::kSingleSensor, "sensor-1", "sensor 1 (calibrated)",
     ReferenceSource::kSensor1},
    {Method::kJoint, "artificial-reference", "artificial reference",
     ReferenceSource::kMeanOfSensors},
}};

const MethodTraits& Traits(Method m);

// The reference vector of each posture in the calibration's output frame. A
// source the data lacks (no fitted reference sensor, a posture without a
// platform vector) falls back to the mean of the four calibrated sensors.
class ReferenceVectors {
 public:
  explicit ReferenceVectors(const Calibration& c);
  Vec3 operator()(const Posture& p, const PostureVectors& calibrated) const;

 private:
  ReferenceSource source_;
  std::optional<Mat3> m0_;  // the artificial sensor's correction matrix
  Vec3 i0_ = Vec3::Zero();  // and its offset
};

}  // namespace tensorcal::calib
