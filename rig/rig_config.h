// The rig as the processing path sees it: which ADC channel carries which sensor
// axis, the per-channel scale, the card's range and rate, and the geometry.
// Captures carry it in their header, so a replay needs nothing else.
#pragma once

#include <array>
#include <optional>
#include <string>

#include "common/result.h"

namespace tensorcal::rig {

// Where the heads' temperatures come from (docs/daemon.md#the-heads-temperatures): up to
// four of the card's free channels, each with a linear volts → °C conversion, smoothed
// over a window. Captures carry it with the rest of the rig, so a replay reproduces the
// temperatures from the recorded codes.
struct TemperatureInputs {
  // ADC channel of head 1..4's sensor; -1: that head has none. Heads without one
  // take the mean of those that have one. All -1: no temperature source.
  std::array<int, 4> channel = {-1, -1, -1, -1};
  std::array<double, 4> c_per_v = {100, 100, 100, 100};  // °C per volt, per head
  std::array<double, 4> offset_C = {0, 0, 0, 0};         // °C at 0 V, per head
  double smooth_s = 10;  // moving-average window, s (a frame at least)
  // A head beyond the calibrated range is out of range when the calibration's
  // temperature model predicts an error above this there (calib::
  // TemperatureErrorModel); a model without σ (a lab one, or held at zero) flags
  // beyond the range widened by margin_C instead.
  double max_predicted_error_nT = 0.5;
  double margin_C = 5;  // without a predicted error: beyond the range by more

  bool enabled() const;
  bool operator==(const TemperatureInputs&) const = default;
};

struct RigConfig {
  int first_channel = 0;  // the card's channel range
  int last_channel = 15;
  double range_v = 10;
  unsigned rate_hz = 1000;
  // ADC channel of s1x, s1y, s1z, s2x, … s4z (docs/protocols.md#adc-card: 0..11 by
  // default).
  std::array<int, 12> channel_of = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
  std::array<double, 16> nt_per_v = [] {
    std::array<double, 16> a{};
    a.fill(10000);  // a Bartington Mag-03 at ±100 µT
    return a;
  }();
  double baseline_m = 0.5;
  // The sensors above the ground surface, m ([geometry] height_m): what a
  // target's depth is measured from. Unset in captures made before it existed.
  std::optional<double> height_m;
  TemperatureInputs temperature;  // none by default

  bool IsValid(std::string* error) const;  // the temperature inputs too
  bool TemperatureIsValid(std::string* error) const;
  std::string ToJson() const;
  static Result<RigConfig> FromJson(const std::string& json, const std::string& name);
};

}  // namespace tensorcal::rig
