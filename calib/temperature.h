// The temperature fits (docs/accuracy.md#temperature-compensation): readings taken back
// to the reference temperature T₀, and the fits that estimate each sensor's temperature
// coefficients together with its 12 parameters.
//
// Calibrate (calibrate.cc) alternates: it takes the readings back to T₀ with the
// coefficients of the last round, runs the method on them, and then fits each
// sensor's 18 parameters (the 12 plus k_c, k_i) on the raw readings against the
// method's reference field. The sensors' common drift is invisible to those
// vector fits (the reference drifts with them); FitScalarTemperature finds it
// from the magnetometer's TMI.
//
//   std::vector<double> dt = ...;            // HeadTemp(p, n) − T₀ per posture
//   Result<TemperatureSensorFit> f =
//       FitSensorTemperature(raw, dt, reference, weights, start, opt);
//   f->params.temp;                          // k_c (1/°C), k_i (nT/°C)
#pragma once

#include <array>
#include <optional>
#include <span>
#include <vector>

#include "calib/model.h"
#include "common/result.h"

namespace tensorcal::calib {

// The reading r of a sensor whose temperature is dT = T − T₀ °C, as the sensor
// would have read it at T₀: i + (r − i − k_i·dT) ⊘ (1 + k_c·dT).
inline Vec3 AtReferenceTemperature(const SensorParams& p, const Vec3& r, double dT) {
  return p.i + (r - p.i - p.temp.bias_nT_per_C * dT)
                   .cwiseQuotient(Vec3::Ones() + p.temp.scale_per_C * dT);
}

struct TemperatureFitOptions {
  // Standard deviations of the 18 parameters (Ceres covariance).
  bool covariance = true;
  // LM iteration cap.
  int max_iterations = 50;

  bool IsValid(std::string* error) const;
};

struct TemperatureSensorFit {
  SensorParams params;                                      // the 12 and params.temp
  std::optional<std::array<double, kSensorParams>> stddev;  // rad, 1, nT
  // scale_per_C x, y, z (1/°C), then bias_nT_per_C x, y, z (nT/°C).
  std::optional<std::array<double, 6>> temp_stddev;
  bool converged = true;
};

// Fits one sensor's 18 parameters to T·M·((r − i − k_i·dT) ⊘ (1 + k_c·dT)) ≈
// target, from `start` (its 12 and its temp), on postures with weight > 0 (weights
// empty: all).
Result<TemperatureSensorFit> FitSensorTemperature(std::span<const Vec3> raw,
                                                  std::span<const double> dt,
                                                  std::span<const Vec3> target,
                                                  std::span<const double> weights,
                                                  const SensorParams& start,
                                                  const TemperatureFitOptions& options);

// The centre reference with temperature coefficients: starting from the scalar
// fit Mo, io (the centre's coefficients from zero), fits
// ‖Mo·((ro − io − k_i·dT) ⊘ (1 + k_c·dT))‖ = F and returns the reference vector
// of every posture (unused ones too).
struct TemperatureReference {
  std::vector<Vec3> field;
  TemperatureCoeffs temp;  // the centre's common drift
  // σ of temp, as TemperatureSensorFit::temp_stddev: every sensor's coefficients
  // are fitted against this reference, so its error is in all of them alike.
  std::optional<std::array<double, 6>> temp_stddev;
  bool converged = true;
};
Result<TemperatureReference> FitReferenceTemperature(
    std::span<const Vec3> centre, std::span<const double> dt, std::span<const double> tmi,
    std::span<const double> weights, const Mat3& mo, const Vec3& io, int max_iterations);

}  // namespace tensorcal::calib
