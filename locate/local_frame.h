// A local east-north frame on the ground about an origin, for surveys a few
// kilometres across: an equirectangular projection on the mean earth sphere,
// whose error over 5 km is below a millimetre per metre, far under a GNSS fix's.
// The simulated survey pattern and the target chain both use it, so a target
// placed at a lat/lon in a simulation is found at that lat/lon.
//
//   LocalFrame f(52.0, 5.0);
//   Vec3 en = f.ToEnu(52.0001, 5.00003);       // metres east, north (up 0)
//   auto [lat, lon] = f.ToLatLon(en.x(), en.y());
#pragma once

#include <cmath>
#include <utility>

#include "calib/model.h"

namespace tensorcal::locate {

inline constexpr double kEarthRadiusM = 6371008.8;  // the mean radius (IUGG)

class LocalFrame {
 public:
  LocalFrame(double lat0_deg, double lon0_deg)
      : lat0_(lat0_deg),
        lon0_(lon0_deg),
        m_per_deg_n_(kEarthRadiusM * calib::kDeg),
        m_per_deg_e_(kEarthRadiusM * calib::kDeg * std::cos(lat0_deg * calib::kDeg)) {}
  calib::Vec3 ToEnu(double lat_deg, double lon_deg, double up_m = 0) const {
    double dlon = lon_deg - lon0_;
    if (dlon > 180) dlon -= 360;  // the short way across the antimeridian
    if (dlon < -180) dlon += 360;
    return {dlon * m_per_deg_e_, (lat_deg - lat0_) * m_per_deg_n_, up_m};
  }
  std::pair<double, double> ToLatLon(double east_m, double north_m) const {
    double lon = lon0_ + east_m / m_per_deg_e_;
    if (lon >= 180) lon -= 360;
    if (lon < -180) lon += 360;
    return {lat0_ + north_m / m_per_deg_n_, lon};
  }
  double lat0() const { return lat0_; }
  double lon0() const { return lon0_; }

 private:
  double lat0_, lon0_, m_per_deg_n_, m_per_deg_e_;
};

}  // namespace tensorcal::locate
