// The calibration methods, one row each: the one place that names a method,
// says how many postures it needs, what it fits, the frame its output is in and
// which function fits it. ParseMethod, MethodName, MinPostures, AllMethods
// (calibrate.h), the daemon's allowed `calibration.method` values, `tensorcal
// calibrate --method`'s help, calibration.json's "frame" and the report's
// reference all come from it, so none of them switches on Method.
//
//   const calib::MethodRow& row = calib::RowOf(cal.method);
//   json["frame"] = row.frame;                        // "artificial-reference"
//   calib::ReferenceVectors ref(cal);                 // the vectors the output is
//   Vec3 r = ref(posture, Corrector(cal)(posture));   // compared with, per posture
//
// A new method is one file with its fit (calib/methods/), one row in
// method_table.cc and its test; a method outside calib/ registers its row with
// RegisterMethod (docs/extending.md, "Adding a calibration method").
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "calib/calibrate.h"

namespace tensorcal::calib {

struct MethodInput;
struct CoreFit;

// Which vector a posture's calibrated readings are referred to in the report.
enum class ReferenceSource {
  kArtificialSensor,  // the fitted artificial reference sensor (Calibration::reference)
  kPlatformVector,    // the posture's platform-given vector (Posture::ref)
  kSensor1,           // sensor 1, calibrated: the others are referred to it
  kMeanOfSensors,     // the mean of the four calibrated sensors
};

// What the temperature rounds (calib/temperature_rounds.h) fit with a method.
enum class TemperatureFit {
  kNone,  // no coefficients: held at zero or the lab model's, and the model says why
  // Every sensor's 18 parameters against the artificial reference; the method's
  // own fit is a candidate from the second round.
  kAllParameters,
  // The method keeps its own 12 parameters and takes the coefficients; its fit,
  // slow, runs from the third round (the first two are the artificial method's).
  kCoefficientsOnly,
};

// A method's fit (calib/method_fit.h): sets cal's sensors and out's reference.
using MethodFitFunction = Status(const MethodInput& in, Calibration* cal, CoreFit* out);

struct MethodRow {
  Method method = Method::kArtificial;  // RegisterMethod assigns a new row's
  std::string_view name;                // --method, calibration.json "method"
  int min_postures;                     // fewer is an error, not a calibration
  std::string_view fits;                // what it fits, in words
  std::string_view frame;               // calibration.json "frame"
  std::string_view reference_name;      // the output frame, in words (the report)
  ReferenceSource reference;            // what the report compares with
  TemperatureFit temperature;           // what a temperature model fits with it
  MethodFitFunction* fit;               // calib/methods/<name>.cc
};

// Every method, the built-in ones in the order `--help` and `compare` list them
// (the default first), then the registered ones.
std::span<const MethodRow> Methods();
// m's row (every Method has one: the built-in enum values and RegisterMethod's).
const MethodRow& RowOf(Method m);

// Adds a row to the table and returns the Method it names (row.method is
// ignored). Call it only from a namespace-scope initializer, before main and
// before any thread reads the table, as tests/example_method.cc does; a name
// already in the table is a programming error (it aborts).
Method RegisterMethod(MethodRow row);

// The method names joined by `sep`, in table order: the allowed values.
std::string MethodNames(std::string_view sep);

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
