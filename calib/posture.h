// A posture set in memory: what the posture CSV (docs/formats.md#posture-csv) holds, one
// entry per posture.
#pragma once

#include <array>
#include <optional>
#include <vector>

#include "calib/model.h"

namespace tensorcal::calib {

struct Posture {
  int id = 0;                      // the `posture` column; reported in outlier lists
  double time_s = 0.0;             // seconds since the session start
  double tmi = 0.0;                // total field from the scalar magnetometer, nT
  std::array<Vec3, kSensors> raw;  // raw readings of sensors 1..4, nT (ADC-scaled)
  std::optional<Vec3> ref;         // true vector reference in P, nT, when known
  std::optional<Vec3> attitude;    // platform roll, pitch, yaw, rad, when known
  std::optional<double> temp_c;    // temperature, °C, when recorded (temp_C)
  // Per-head temperatures, °C (s1_temp_C … s4_temp_C), when recorded; temp_c is
  // then their mean.
  std::optional<std::array<double, kSensors>> head_temp_c;
};

// Head n's (0-based) temperature in posture p, °C: its own when recorded, else
// the set's one temperature; nullopt when the posture has none.
inline std::optional<double> HeadTemp(const Posture& p, int n) {
  if (p.head_temp_c) return (*p.head_temp_c)[n];
  return p.temp_c;
}

// The heads' mean temperature, °C: a posture's temp_c when it has the four
// heads' (and a TENSOR frame's temp_C).
inline double MeanHeadTemp(const std::array<double, kSensors>& head_C) {
  double sum = 0;
  for (double t : head_C) sum += t;
  return sum / kSensors;
}

using PostureSet = std::vector<Posture>;

// Centre reading ro_k = mean of the four raw vectors
// (docs/spec.md#the-artificial-reference, step 1).
inline Vec3 CentreReading(const Posture& p) {
  return (p.raw[0] + p.raw[1] + p.raw[2] + p.raw[3]) / 4.0;
}

}  // namespace tensorcal::calib
