// The fit of one window (not part of the API, fit.cc): the target and its
// neighbours, jointly, over the window's measured vectors.
#pragma once

#include <vector>

#include "locate/internal.h"
#include "locate/joint.h"

namespace tensorcal::locate::detail {

struct WindowFit {
  FitResult result;            // the target (id and passes unset), or why not
  std::vector<Source> fitted;  // every dipole of the fit, the target first
};
// bins: the window's bins in survey order (each pass's consecutive), the fields of
// any dipoles held fixed already taken off; seeds: the target first, then the
// neighbours fitted with it; centre: where the window is centred.
WindowFit FitWindow(const std::vector<FitBin>& bins, const std::vector<Source>& seeds,
                    const Vec3& centre, const Vec3& first_guess, const Options& o);

}  // namespace tensorcal::locate::detail
