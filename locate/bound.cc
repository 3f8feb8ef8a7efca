// Stage 5: the Cramér–Rao bound of a dipole's position over a set of frames.
#include <limits>

#include "locate/internal.h"
#include "locate/locate.h"

namespace tensorcal::locate {

Mat3 PositionBound(const std::vector<AnomalyFrame>& frames, const Vec3& p, const Vec3& m,
                   const std::array<double, 4>& noise_nT, double baseline_m) {
  std::vector<const AnomalyFrame*> in;
  in.reserve(frames.size());
  for (const AnomalyFrame& f : frames) in.push_back(&f);
  const std::optional<detail::Mat9> inv =
      detail::InverseFisher(detail::Fisher(in, p, m, noise_nT, baseline_m));
  // No information: an unbounded variance.
  if (!inv) return Mat3::Constant(std::numeric_limits<double>::infinity());
  return inv->topLeftCorner<3, 3>();
}

}  // namespace tensorcal::locate
