// A synthetic survey for the tests and benchmarks of locate/ (header only; not
// part of the library): the rig carried along lawnmower lines over buried
// dipoles, in an earth field with a regional gradient, each sensor with a
// residual field of its own in P and white noise.
//
//   synthetic::Plan plan;
//   plan.sources = {{Vec3(2, 30, -1), Vec3(0, 0.5, -1)}};
//   std::vector<Frame> frames = synthetic::Simulate(plan, /*seed=*/1);
#pragma once

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "locate/locate.h"

namespace tensorcal::locate::synthetic {

// The earth field in ENU from F (nT), inclination and declination (degrees).
inline Vec3 EarthEnu(double total, double incl_deg, double decl_deg) {
  const double i = incl_deg * calib::kDeg, d = decl_deg * calib::kDeg;
  const Vec3 level =
      total * Vec3(std::cos(i) * std::cos(d), std::cos(i) * std::sin(d), std::sin(i));
  return LevelToEnu() * level;
}

// A symmetric, trace-free regional gradient whose largest component is scale.
inline Mat3 SiteGradient(double scale_nT_per_m = 20) {
  Mat3 g;
  g << 0.6, -0.4, 0.3, -0.4, 0.4, 1.0, 0.3, 1.0, -1.0;
  return scale_nT_per_m * g;
}

struct Source {
  Vec3 position_enu = Vec3::Zero();
  Vec3 moment_enu = Vec3::Zero();  // A·m²
};

struct Plan {
  int lines = 4;
  double length_m = 60, spacing_m = 2;
  Vec3 start_enu = Vec3(0, 0, 0.4);  // the first line's start; U: sensor height
  double heading_deg = 0;            // the first line's direction
  bool turns = true;                 // semicircles between lines, else a jump
  double speed_mps = 2, rate_hz = 1000, baseline_m = 0.5;
  std::array<double, 4> noise_nT = {1, 1, 1, 1};
  std::array<Vec3, 4> offset_p = Zeros4();  // each sensor's residual field in P, nT
  Vec3 earth_enu = EarthEnu(50000, 65, 2);
  Mat3 gradient = SiteGradient();  // about start_enu, nT/m
  double roll_deg = 0, pitch_deg = 0;
  int64_t t0_ns = 1'700'000'000'000'000'000;
  size_t no_fix_every = 0, no_heading_every = 0;  // 0: every frame has both
  std::vector<Source> sources;
};

inline Vec3 Azimuth(double deg) {
  return Vec3(std::sin(deg * calib::kDeg), std::cos(deg * calib::kDeg), 0);
}

// One piece of track: straight (radius 0) or an arc, clockwise for radius > 0.
struct Piece {
  Vec3 start;
  double heading_deg = 0, length_m = 0, radius_m = 0;
};

inline std::vector<Piece> Track(const Plan& p) {
  std::vector<Piece> t;
  const Vec3 right = p.spacing_m * Azimuth(p.heading_deg + 90);
  for (int k = 0; k < p.lines; ++k) {
    const bool back = k % 2 == 1;
    const Vec3 s =
        p.start_enu + k * right + (back ? p.length_m : 0) * Azimuth(p.heading_deg);
    const double h = p.heading_deg + (back ? 180 : 0);
    t.push_back({s, h, p.length_m, 0});
    if (p.turns && k + 1 < p.lines) {
      const double r = p.spacing_m / 2;
      t.push_back({s + p.length_m * Azimuth(h), h, calib::kPi * r, back ? -r : r});
    }
  }
  return t;
}

// Position and heading at distance s into a piece.
inline std::pair<Vec3, double> Pose(const Piece& q, double s) {
  if (q.radius_m == 0) return {q.start + s * Azimuth(q.heading_deg), q.heading_deg};
  const double r = std::abs(q.radius_m), dir = q.radius_m > 0 ? 1 : -1;
  const double turned = dir * s / r / calib::kDeg;
  const Vec3 centre = q.start + r * Azimuth(q.heading_deg + dir * 90);
  return {centre - r * Azimuth(q.heading_deg + dir * 90 + turned),
          q.heading_deg + turned};
}

inline std::array<Vec3, 4> FieldsP(const Plan& p, const Vec3& centre, const Mat3& r) {
  std::array<Vec3, 4> b;
  for (int n = 0; n < 4; ++n) {
    const Vec3 at = centre + r * SensorOffset(n, p.baseline_m);
    Vec3 enu = p.earth_enu + p.gradient * (at - p.start_enu);
    for (const Source& s : p.sources)
      enu += DipoleField(at, s.position_enu, s.moment_enu);
    b[n] = r.transpose() * enu + p.offset_p[n];
  }
  return b;
}

inline std::vector<Frame> Simulate(const Plan& p, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> unit(0, 1);
  const std::vector<Piece> track = Track(p);
  const double ds = p.speed_mps / p.rate_hz;
  std::vector<Frame> out;
  for (size_t k = 0; k < track.size(); ++k) {
    for (double s = 0; s < track[k].length_m; s += ds) {
      const auto [centre, heading] = Pose(track[k], s);
      Frame f;
      f.utc_ns = p.t0_ns + static_cast<int64_t>(out.size() * 1e9 / p.rate_hz);
      f.centre_enu = centre;
      f.heading_deg = heading;
      f.roll_deg = p.roll_deg;
      f.pitch_deg = p.pitch_deg;
      f.b = FieldsP(p, centre, PlatformToEnu(heading, p.roll_deg, p.pitch_deg));
      for (int n = 0; n < 4; ++n) {
        for (int i = 0; i < 3; ++i) f.b[n](i) += p.noise_nT[n] * unit(rng);
      }
      const size_t i = out.size();
      if (p.no_fix_every && i % p.no_fix_every == 0) f.centre_enu = Vec3::Constant(kNaN);
      if (p.no_heading_every && i % p.no_heading_every == 0) f.heading_deg = kNaN;
      out.push_back(f);
    }
  }
  return out;
}

}  // namespace tensorcal::locate::synthetic
