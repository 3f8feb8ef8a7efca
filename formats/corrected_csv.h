// The corrected-output CSV of SPEC §9.3, written by `tensorcal apply`; numbers in
// their shortest round-trip form.
#pragma once

#include <string>

#include "calib/calibrate.h"

namespace tensorcal::formats {

std::string FormatCorrectedCsv(const calib::Calibration& cal,
                               const calib::PostureSet& postures);

}  // namespace tensorcal::formats
