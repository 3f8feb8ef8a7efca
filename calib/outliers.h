// The outlier search of the methods with a reference field per posture: robust
// IRLS, then hard rejection, on the residuals of every sensor's affine fit to
// the reference (docs/method.md).
#pragma once

#include <vector>

#include "calib/method_fit.h"

namespace tensorcal::calib {

// Reference vectors for a weight set: the scalar fit of the centre (artificial) or
// the given vectors (vector method, `fixed_ref`).
struct ReferenceBuilder {
  const Columns& c;
  const std::vector<Vec3>* fixed_ref;
  Result<std::vector<Vec3>> operator()(const std::vector<double>& w) const;
};

// Finds outlier postures: Cauchy-weighted IRLS from all postures, then hard
// rejection at `threshold` σ and least-squares refits until the set is stable.
// Returns 0/1 weights.
Result<std::vector<double>> FindOutliers(const Columns& c, const ReferenceBuilder& build,
                                         double threshold);

// The outlier search's weights into out->w, unless it cannot work on these
// postures: on a set that does not determine the fit, its misfit looks like
// outliers, and the search may leave fewer postures than the method needs. Then
// nothing is excluded and out->reasons says why.
void SearchOutliers(const Columns& c, const ReferenceBuilder& build,
                    const CalibrationOptions& opt, CoreFit* out);

}  // namespace tensorcal::calib
