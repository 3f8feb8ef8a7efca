// A calibration with a temperature model: whether the postures' temperatures
// give one and whether its coefficients are fitted (PlanTemperature), and the
// rounds that fit the method on readings taken back to T₀ with them
// (FitWithTemperature; docs/method.md, "Temperature").
#pragma once

#include <optional>

#include "calib/method_fit.h"

namespace tensorcal::calib {

// Decides from the postures' temperatures whether there is a temperature model
// and whether its coefficients are fitted; nullopt: none, the calibration of
// the 48 parameters alone, exactly.
Result<std::optional<TemperatureModel>> PlanTemperature(const PostureSet& ps,
                                                        const CalibrationOptions& opt);

// The method's fit (FitMethod) in rounds with `model` (PlanTemperature's), its
// coefficients fitted when the model says so; cal as for FitMethod.
Result<CoreFit> FitWithTemperature(const PostureSet& ps, const CalibrationOptions& opt,
                                   const TemperatureModel& model, Calibration* cal);

}  // namespace tensorcal::calib
