// The quality gates' own check (calib/quality.h).
#include "calib/quality.h"

namespace tensorcal::calib {

bool QualityGates::IsValid(std::string* error) const {
  auto bad = [error](const char* field) {
    *error = std::string("quality gate ") + field + " must be positive";
    return false;
  };
  if (!(max_tmi_rmse_nT > 0)) return bad("max_tmi_rmse_nT");
  if (!(max_tensor_rmse_nT_per_m > 0)) return bad("max_tensor_rmse_nT_per_m");
  if (!(min_coverage >= 0)) return bad("min_coverage");
  if (!(max_condition > 1)) return bad("max_condition");
  if (!(min_scale > 0 && max_scale > min_scale)) {
    *error = "quality gates need 0 < min_scale < max_scale";
    return false;
  }
  if (!(max_bias_nT > 0)) return bad("max_bias_nT");
  if (!(max_outlier_fraction >= 0 && max_outlier_fraction <= 1)) {
    *error = "quality gate max_outlier_fraction must be within 0..1";
    return false;
  }
  if (!(max_gradient_sd_nT_per_m > 0)) return bad("max_gradient_sd_nT_per_m");
  if (!(max_gradient_correlation > 0 && max_gradient_correlation <= 1)) {
    *error = "quality gate max_gradient_correlation must be within 0..1";
    return false;
  }
  if (!(gradient_warning_fraction > 0)) return bad("gradient_warning_fraction");
  if (!(min_temperature_span_C >= 0)) {
    *error = "quality gate min_temperature_span_C must be ≥ 0";
    return false;
  }
  return true;
}

}  // namespace tensorcal::calib
