// The simulated survey world: the pattern, and the fields at the four sensors.
#include "sim/survey_world.h"

#include <cmath>
#include <limits>

#include "locate/dipole.h"
#include "locate/local_frame.h"

namespace tensorcal::sim {

double SurveyHold::SurveyTime(double t_s) const {
  std::lock_guard<std::mutex> l(mu_);
  double held = 0;
  for (const auto& [from, to] : held_) held += std::max(0.0, std::min(to, t_s) - from);
  return t_s - held;
}

bool SurveyHold::HeldAt(double t_s) const {
  std::lock_guard<std::mutex> l(mu_);
  for (const auto& [from, to] : held_)
    if (t_s >= from && t_s < to) return true;
  return false;
}

void SurveyHold::Hold(double t_s) {
  std::lock_guard<std::mutex> l(mu_);
  if (!held_.empty() && std::isinf(held_.back().second)) return;
  const double from = held_.empty() ? t_s : std::max(t_s, held_.back().second);
  held_.emplace_back(from, std::numeric_limits<double>::infinity());
}

void SurveyHold::Release(double t_s) {
  std::lock_guard<std::mutex> l(mu_);
  if (held_.empty() || !std::isinf(held_.back().second)) return;
  held_.back().second = std::max(t_s, held_.back().first);
}

SurveyPoint SurveyAt(const SurveyPattern& o, double run_s) {
  const double t_s = o.hold ? o.hold->SurveyTime(run_s) : run_s;
  const double L = o.line_length_m, S = o.line_spacing_m;
  const double d = std::max(0.0, t_s) * o.speed_m_s;
  const double i = std::floor(d / (L + S));
  const double r = d - i * (L + S);
  const bool back = std::fmod(i, 2.0) == 1.0;
  double along, across, track;
  if (r < L) {  // on line i
    along = back ? L - r : r;
    across = i * S;
    track = o.heading_deg + (back ? 180 : 0);
  } else {  // stepping over to line i + 1
    along = back ? 0 : L;
    across = i * S + (r - L);
    track = o.heading_deg + 90;
  }
  const double h = o.heading_deg * calib::kDeg;
  SurveyPoint p;
  p.east_m = along * std::sin(h) + across * std::cos(h);
  p.north_m = along * std::cos(h) - across * std::sin(h);
  const auto [lat, lon] = locate::LocalFrame(o.origin_lat_deg, o.origin_lon_deg)
                              .ToLatLon(p.east_m, p.north_m);
  p.lat_deg = lat;
  p.lon_deg = lon;
  p.track_deg = std::fmod(std::fmod(track, 360) + 360, 360);
  p.moving = !(o.hold && o.hold->HeldAt(run_s));
  return p;
}

Mat3 RigAttitude(const SurveyWorld& w, double t_s, const Mat3& platform) {
  return calib::Rz(SurveyAt(w.pattern, t_s).track_deg * calib::kDeg) * platform;
}

std::array<Vec3, calib::kSensors> FieldsInPlatform(const Scenario& s,
                                                   const SurveyWorld& w, double t_s,
                                                   const Mat3& platform) {
  const SurveyPoint p = SurveyAt(w.pattern, t_s);
  const Mat3 r_pl = calib::Rz(p.track_deg * calib::kDeg) * platform;  // P → L
  const Mat3 l_enu = locate::LevelToEnu();
  const Vec3 earth_l =
      TotalFieldAt(s, t_s) * calib::EarthField(1.0, s.inclination_deg * calib::kDeg,
                                               s.declination_deg * calib::kDeg);
  const locate::LocalFrame frame(w.pattern.origin_lat_deg, w.pattern.origin_lon_deg);
  const Vec3 centre_enu(p.east_m, p.north_m, w.height_m);
  std::array<Vec3, calib::kSensors> out;
  for (int n = 0; n < calib::kSensors; ++n) {
    const Vec3 at_l = r_pl * locate::SensorOffset(n, s.baseline_m);
    const Vec3 at_enu = centre_enu + l_enu * at_l;
    // The regional gradient about the origin on the ground, in L.
    Vec3 b_l = earth_l + s.gradient_nT_per_m * (l_enu * at_enu);
    for (const BuriedTarget& t : w.targets) {
      const Vec3 p_enu = frame.ToEnu(t.lat_deg, t.lon_deg, -t.depth_m);
      b_l += l_enu * locate::DipoleField(at_enu, p_enu, t.moment_Am2);
    }
    out[n] = r_pl.transpose() * b_l;
  }
  return out;
}

}  // namespace tensorcal::sim
