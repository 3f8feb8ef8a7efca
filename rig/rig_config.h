// The rig as the processing path sees it: which ADC channel carries which sensor
// axis, the per-channel scale, the card's range and rate, and the geometry.
// Captures carry it in their header, so a replay needs nothing else.
#pragma once

#include <array>
#include <string>

#include "common/result.h"

namespace tensorcal::rig {

struct RigConfig {
  int first_channel = 0;  // the card's channel range
  int last_channel = 15;
  double range_v = 10;
  unsigned rate_hz = 1000;
  // ADC channel of s1x, s1y, s1z, s2x, … s4z (SPEC §10.1: 0..11 by default).
  std::array<int, 12> channel_of = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  std::array<double, 16> nt_per_v = [] {
    std::array<double, 16> a{};
    a.fill(10000);  // a Bartington Mag-03 at ±100 µT
    return a;
  }();
  double baseline_m = 0.5;

  bool IsValid(std::string* error) const;
  std::string ToJson() const;
  static Result<RigConfig> FromJson(const std::string& json, const std::string& name);
};

}  // namespace tensorcal::rig
