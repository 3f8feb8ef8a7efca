// The fit of each built-in calibration method, one file each in calib/methods/,
// named by a row of calib/method_table.cc (docs/extending.md, "Adding a
// calibration method").
#pragma once

#include "calib/method_fit.h"

namespace tensorcal::calib::methods {

Status Artificial(const MethodInput& in, Calibration* cal, CoreFit* out);
Status Vector(const MethodInput& in, Calibration* cal, CoreFit* out);
Status TwoStep(const MethodInput& in, Calibration* cal, CoreFit* out);
Status FirstOrder(const MethodInput& in, Calibration* cal, CoreFit* out);
Status SingleSensor(const MethodInput& in, Calibration* cal, CoreFit* out);
Status Joint(const MethodInput& in, Calibration* cal, CoreFit* out);

}  // namespace tensorcal::calib::methods
