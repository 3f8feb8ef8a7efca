// Stage 5: the Cramér–Rao bound of a dipole's position over a set of frames, for
// the model the fit uses: the dipole and, per pass, a line per sensor axis.
#include <limits>

#include "locate/joint.h"
#include "locate/locate.h"

namespace tensorcal::locate {

Mat3 PositionBound(const std::vector<AnomalyFrame>& frames, const Vec3& p, const Vec3& m,
                   const std::array<double, 4>& noise_nT, double baseline_m) {
  std::vector<detail::FitBin> bins;
  bins.reserve(frames.size());
  for (size_t k = 0; k < frames.size(); ++k)
    bins.push_back(detail::ToFitBin(frames[k], k));
  const detail::FitData d = detail::MakeFitData(std::move(bins), baseline_m);
  const auto cov = detail::TargetCovariance(d, {{p, m}}, noise_nT);
  // No information: an unbounded variance.
  if (!cov) return Mat3::Constant(std::numeric_limits<double>::infinity());
  return cov->topLeftCorner<3, 3>();
}

}  // namespace tensorcal::locate
