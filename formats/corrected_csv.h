// The corrected-output CSV (docs/formats.md#corrected-csv), written by `tensorcal apply`;
// numbers in their shortest round-trip form.
#pragma once

#include <string>

#include "calib/calibrate.h"

namespace tensorcal::formats {

// With a temperature model every row ends in temp_predicted_error_nT (the error
// the model is predicted to make at the posture's heads' temperatures, the worst
// head's; empty when its coefficients have no σ) and temp_out_of_range (1: an
// extrapolation to flag, by calib::TemperatureErrorModel with `limits`). Without
// one the columns are the usual ones alone. `flagged`, when given, counts the
// rows flagged out of range and keeps the worst one's predicted error and mean
// head temperature (apply's warning).
struct Extrapolation {
  int rows = 0;
  double worst_nT = 0, worst_at_C = 0;
};
std::string FormatCorrectedCsv(const calib::Calibration& cal,
                               const calib::PostureSet& postures,
                               const calib::TemperatureErrorModel::Limits& limits = {},
                               Extrapolation* flagged = nullptr);

}  // namespace tensorcal::formats
