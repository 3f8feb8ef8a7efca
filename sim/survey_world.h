// The simulated survey world: one truth for where the rig is at each instant
// (a lawnmower survey pattern, the rig level with its x axis along the direction
// of travel) and for what its four sensors see there, each at its own position:
// the earth field, the site's regional gradient and every buried dipole. The
// simulated card and the simulated receiver both read it (docs/targets.md).
//
//   SurveyWorld w;                       // pattern, height, targets
//   SurveyPoint p = SurveyAt(w.pattern, t);            // lat/lon/track
//   std::array<Vec3, 4> b = FieldsInPlatform(scenario, w, t, Mat3::Identity());
#pragma once

#include <array>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include "calib/model.h"
#include "sim/scenario.h"

namespace tensorcal::sim {

// The survey's own time against the run's: the rig drives while nothing holds it
// and stands where it is while held, as a crew keeps the rig still while its
// platform turns through a calibration session (the daemon holds it then).
// Thread-safe: the simulated card and receiver read it from their own threads.
//
//   hold.Hold(12.0); hold.Release(40.0);
//   hold.SurveyTime(50.0);  // 22: the run's 50 s less the 28 s held
class SurveyHold {
 public:
  // The run's t_s less every held stretch before it; never decreasing in t_s.
  double SurveyTime(double t_s) const;
  bool HeldAt(double t_s) const;
  void Hold(double t_s);     // from t_s on; nothing when already held
  void Release(double t_s);  // from t_s on; nothing when not held

 private:
  mutable std::mutex mu_;
  std::vector<std::pair<double, double>> held_;  // [from, to); to = ∞ while held
};

// Parallel lines of line_length_m, line_spacing_m apart, driven at speed_m_s,
// the first along heading_deg from the origin, each next one back the other
// way (a lawnmower), stepping to the right of the first.
struct SurveyPattern {
  double origin_lat_deg = 52.0;  // where the first line starts
  double origin_lon_deg = 5.0;
  double alt_m = 10;           // height above mean sea level
  double heading_deg = 0;      // of the first line, from true north
  double speed_m_s = 2;        // along the lines and across
  double line_length_m = 100;  // of each line
  double line_spacing_m = 10;  // between neighbouring lines
  // When set, the pattern runs on the hold's survey time (SurveyAt), shared by
  // every copy of the pattern: the card's and the receiver's.
  std::shared_ptr<const SurveyHold> hold{};
};

// Where the pattern is t_s seconds of the run after it started.
struct SurveyPoint {
  double lat_deg = 0, lon_deg = 0, track_deg = 0;
  double east_m = 0, north_m = 0;  // from the origin
  bool moving = true;              // false while the pattern's hold holds it
};
SurveyPoint SurveyAt(const SurveyPattern& o, double t_s);

// A buried magnetic dipole.
struct BuriedTarget {
  double lat_deg = 0, lon_deg = 0;
  double depth_m = 1;                // below the ground surface
  Vec3 moment_Am2 = Vec3(0, 0, -1);  // east, north, up
};

struct SurveyWorld {
  SurveyPattern pattern;
  double height_m = 0.4;  // the sensors above the ground surface
  std::vector<BuriedTarget> targets;
};

// The rig's platform-to-level rotation at t: level, x along the track, turned
// further by the platform's own attitude (P → the rig's level frame; identity
// when the platform rests).
Mat3 RigAttitude(const SurveyWorld& w, double t_s,
                 const Mat3& platform = Mat3::Identity());

// The true field at each sensor, in the platform frame P, nT, at t seconds:
// the scenario's earth field (with its drift), its gradient (Scenario::
// gradient_nT_per_m, in L, about the survey's origin) and every target, each
// evaluated at that sensor's own position.
std::array<Vec3, calib::kSensors> FieldsInPlatform(
    const Scenario& s, const SurveyWorld& w, double t_s,
    const Mat3& platform = Mat3::Identity());

}  // namespace tensorcal::sim
