// What a calibration method's fit is given and leaves behind, and the steps the
// methods share: the interface each file of calib/methods/ implements.
//
//   Status Mine(const MethodInput& in, Calibration* cal, CoreFit* out) {
//     // in.columns: the postures per sensor; out->w starts at 1 for every posture
//     return FitAgainstReference(in, nullptr, in.opt.covariance, cal, out);
//   }
//
// A fit sets cal's sensors (and cal->reference when it has a reference sensor),
// out->bref (the reference field per posture, for the coverage gate) and
// out->condition; a failure of the input is an Error, a poor fit is a reason in
// out->reasons (the verdict, calib/verdict.h, fails the calibration with it).
#pragma once

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "calib/calibrate.h"
#include "calib/reference.h"

namespace tensorcal::calib {

// The data of a posture set laid out per sensor, as the fits take it.
struct Columns {
  std::array<std::vector<Vec3>, kSensors> raw;
  std::vector<Vec3> centre;
  std::vector<double> tmi;
  std::vector<int> ids;
  explicit Columns(const PostureSet& ps);
  size_t size() const { return tmi.size(); }
};

// What a method's fit leaves for the temperature rounds and the verdict.
struct CoreFit {
  std::vector<double> w;   // 0/1 per posture: outliers have 0
  std::vector<Vec3> bref;  // the reference (centre) field per posture
  double condition = 0;    // the largest of the linear systems'
  bool rank_deficient = false;
  std::vector<std::string> reasons;  // the fit's own failures, for the verdict
  // joint: the artificial solution it started from, with its reference, so that
  // the verdict on poor postures keeps that solution's reasons too; and whether
  // the joint fit held undetermined parameters or fell back to that solution.
  std::optional<Calibration> artificial;
  std::vector<Vec3> artificial_bref;
  bool joint_degenerate = false;
};

// What a method's fit is given: the postures, the same laid out per sensor, and
// the options (opt.method is the method being fitted).
struct MethodInput {
  const PostureSet& postures;
  const Columns& columns;
  const CalibrationOptions& opt;
};

// The method's fit of cal's sensors (cal: method, baseline and ids set): its
// row's fit function (calib/method_table.h) on the postures.
Result<CoreFit> FitMethod(const PostureSet& ps, const CalibrationOptions& opt,
                          Calibration* cal);

// The methods with a reference field per posture (artificial, vector, joint):
// the outlier search against it (opt.robust), the reference — `fixed`, given
// vectors, or else the artificial reference sensor's scalar fit — then every
// sensor's 12 parameters against it, with covariance when `sensor_covariance`.
Status FitAgainstReference(const MethodInput& in, std::vector<Vec3>* fixed,
                           bool sensor_covariance, Calibration* cal, CoreFit* out);

// Fits the 12 parameters of sensors first_sensor.. against bref.
Status FitAllSensors(const Columns& c, const std::vector<Vec3>& bref,
                     const std::vector<double>& w, const CalibrationOptions& opt,
                     int first_sensor, Calibration* cal, double* max_condition,
                     bool* rank_deficient);

// Scalar calibration of each sensor on its own (first order: Zhang et al.'s
// linearised fit) followed by a rotation onto bref.
Status FitScalarThenRotate(const Columns& c, const std::vector<Vec3>& bref,
                           std::span<const double> tmi, bool first_order,
                           Calibration* cal, double* max_condition, bool* rank_deficient);

// A scalar fit applied to raw readings, and its parameters as a reference sensor.
std::vector<Vec3> ApplyScalar(const ScalarFit& fit, std::span<const Vec3> raw);
ReferenceCalibration ToReference(const ScalarFit& f);

namespace detail {
// snprintf of up to four numbers into a std::string, for the verdict's reasons.
std::string Format(const char* fmt, double a, double b = 0, double c = 0, double d = 0);
}  // namespace detail

}  // namespace tensorcal::calib
