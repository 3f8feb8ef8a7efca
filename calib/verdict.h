// The verdict on a fitted calibration: its RMSEs on the postures used, the
// quality gates (calib/quality.h) and the reasons and warnings in words.
#pragma once

#include "calib/method_fit.h"

namespace tensorcal::calib {

// Outliers, RMSEs, coverage and every gate into out->quality: the gates on the
// fit (JudgeFit), the fit's own reasons, and, for the joint method on postures
// that do not determine the fit, the reasons of the artificial solution it
// started from, so that falling back or holding parameters hides none of them.
void GiveVerdict(const PostureSet& ps, const CalibrationOptions& opt, const CoreFit& core,
                 Calibration* out);

}  // namespace tensorcal::calib
