// The quality gates' keys, declared once for every file that holds them: the
// daemon's [calibration.quality] and the [quality] of `tensorcal calibrate
// --gates` (config/gates.toml). Their defaults are calib::QualityGates'.
#pragma once

#include <string>
#include <vector>

#include "calib/quality.h"
#include "common/result.h"
#include "formats/key_table.h"

namespace tensorcal::formats {

// Every gate of calib::QualityGates, one row each, under `prefix` ("quality."),
// bound through `gates`, a generic lambda from the target to its QualityGates.
template <typename T, typename G>
std::vector<Key<T>> GateKeys(const std::string& prefix, G gates) {
  const calib::QualityGates d;
  const KeyRange positive{0, std::numeric_limits<double>::infinity(), true};
  struct Row {
    const char* name;
    double calib::QualityGates::*field;
    KeyRange range;
    const char* comment;
  };
  const Row rows[] = {
      {"max_tmi_rmse_nT", &calib::QualityGates::max_tmi_rmse_nT, positive,
       "any sensor's TMI RMSE"},
      {"max_tensor_rmse_nT_per_m", &calib::QualityGates::max_tensor_rmse_nT_per_m,
       positive, "any of the six measured components"},
      {"min_coverage",
       &calib::QualityGates::min_coverage,
       {0, 1.0 / 3},
       "least spread of field directions (sphere: 0.33)"},
      {"max_condition",
       &calib::QualityGates::max_condition,
       {1, 1e12},
       "of the equilibrated linear systems (good: 2-5)"},
      {"max_nonorthogonality_deg", &calib::QualityGates::max_nonorthogonality_deg,
       positive, "|θ|, |φ|, |ψ|"},
      {"max_misalignment_deg", &calib::QualityGates::max_misalignment_deg, positive,
       "|α|, |β|, |γ|"},
      {"min_scale", &calib::QualityGates::min_scale, positive, "cx, cy, cz"},
      {"max_scale", &calib::QualityGates::max_scale, positive, ""},
      {"max_bias_nT", &calib::QualityGates::max_bias_nT, positive, "|ix|, |iy|, |iz|"},
      {"max_outlier_fraction",
       &calib::QualityGates::max_outlier_fraction,
       {0, 1},
       "of the postures, excluded as outliers"},
      {"max_gradient_sd_nT_per_m", &calib::QualityGates::max_gradient_sd_nT_per_m,
       positive, "joint: any site-gradient component's standard deviation"},
      {"max_gradient_correlation",
       &calib::QualityGates::max_gradient_correlation,
       {0, 1},
       "joint: the gradient's largest correlation with a sensor parameter"},
      {"gradient_warning_fraction",
       &calib::QualityGates::gradient_warning_fraction,
       {0, 1e6},
       "joint: warn when the gradient would matter to the paper's method"},
      {"min_temperature_span_C",
       &calib::QualityGates::min_temperature_span_C,
       {0, 1e3},
       "every head's temperature span needed to fit the temperature coefficients"},
  };
  std::vector<Key<T>> keys;
  for (const Row& r : rows) {
    const auto field = r.field;
    keys.push_back(Number<T>(
        prefix + r.name, [ gates, field ](auto& t) -> auto& { return gates(t).*field; },
        d.*field, r.range, r.comment));
  }
  return keys;
}

// The [quality] table of a gates file; every problem names the file, line and key.
Result<calib::QualityGates> ParseGatesToml(const std::string& text,
                                           const std::string& name);
Result<calib::QualityGates> ReadGatesToml(const std::string& path);

}  // namespace tensorcal::formats
