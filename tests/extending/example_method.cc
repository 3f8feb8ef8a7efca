// The worked example of docs/extending.md, "Adding a calibration method": the
// artificial method without its outlier search, every posture used, in one file
// and one row. tests/method_table_test.cc runs it by its name.
#include "calib/method_fit.h"
#include "calib/method_table.h"

namespace tensorcal::calib {
namespace {

// The fit: cal's sensors and out's reference field. The shared steps of
// calib/method_fit.h do the work; a method of its own would call FitScalar,
// FitSensor or FitJoint here.
Status EveryPosture(const MethodInput& in, Calibration* cal, CoreFit* out) {
  CalibrationOptions opt = in.opt;
  opt.robust = false;  // what sets it apart from the artificial method
  return FitAgainstReference({in.postures, in.columns, opt}, nullptr, opt.covariance, cal,
                             out);
}

// The row, registered before main.
const Method kEveryPosture = RegisterMethod({
    .name = "every-posture",
    .min_postures = 10,
    .fits = "the artificial method on every posture, without the outlier search",
    .frame = "artificial-reference",
    .reference_name = "artificial reference",
    .reference = ReferenceSource::kArtificialSensor,
    .temperature = TemperatureFit::kNone,
    .fit = &EveryPosture,
});

}  // namespace
}  // namespace tensorcal::calib
