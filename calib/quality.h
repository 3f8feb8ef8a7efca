// Quality gates: the pass/fail verdict of a calibration and its reasons in words.
#pragma once

#include <string>
#include <vector>

namespace tensorcal::calib {

// Every gate has a default that suits a fluxgate cross in a quiet field; a
// calibration fails when any gate fails, and each failure adds one reason.
struct QualityGates {
  // Largest TMI RMSE of any sensor on the postures used, nT.
  double max_tmi_rmse_nT = 5.0;
  // Largest RMSE of any of the six measured tensor components, nT/m.
  double max_tensor_rmse_nT_per_m = 20.0;
  // Smallest spread of the field directions over the postures: the least
  // eigenvalue of the covariance of the unit field vectors (1/3 for a uniform
  // sphere, 0 for rotations about one axis).
  double min_coverage = 0.02;
  // Largest condition number of the equilibrated linear systems (the reference's
  // 10-unknown fit and each sensor's affine fit).
  // A well-spread set gives 2 to 5; directions beyond 100 are not fitted at all.
  double max_condition = 30;
  // Plausibility of the estimated parameters.
  double max_nonorthogonality_deg = 10.0;  // |θ|, |φ|, |ψ|
  double max_misalignment_deg = 15.0;      // |α|, |β|, |γ|
  double min_scale = 0.5;                  // cx, cy, cz
  double max_scale = 2.0;
  double max_bias_nT = 5000.0;  // |ix|, |iy|, |iz|
  // Largest fraction of postures excluded as outliers.
  double max_outlier_fraction = 0.2;
  // joint: largest standard deviation of any site-gradient component, nT/m, and
  // largest |correlation| of a component with a sensor parameter. A plan mostly
  // about yaw confounds the vertical gradient with the z axes' parameters.
  double max_gradient_sd_nT_per_m = 1.0;
  double max_gradient_correlation = 0.98;
  // joint: warn when the gradient's field difference across half the baseline
  // exceeds this fraction of the sensors' median noise (the paper's method, which
  // assumes a uniform field, would then have been biased).
  double gradient_warning_fraction = 0.5;
  // Smallest temperature span of every head over the postures, °C, for the
  // temperature coefficients to be fitted; below it they are held
  // (zero, or the lab model's) and the calibration says why. Not a pass/fail gate.
  double min_temperature_span_C = 5.0;

  bool IsValid(std::string* error) const;
};

struct Quality {
  bool pass = true;
  std::vector<std::string> reasons;   // plain words, one per failed gate
  std::vector<std::string> warnings;  // plain words; a warning does not fail
  double coverage = 0;                // see QualityGates::min_coverage
  double condition = 0;               // the largest of the linear systems'
};

}  // namespace tensorcal::calib
