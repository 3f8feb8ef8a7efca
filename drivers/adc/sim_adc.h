// A simulated ADC card: 16-bit codes from the physics model (field, attitude,
// the 48 presets, sensor noise, quantisation) at the configured rate, behind the
// same AdcDevice interface as the USB card, so the daemon runs without hardware.
//
//   SimAdcOptions o;
//   o.attitude = [&](double t) { return platform.AttitudeMatrix(t); };
//   auto adc = MakeSimAdc(o);
//
// Channels 0-11 carry s1x … s4z; 12 carries a temperature (10 mV/°C); the rest 0 V.
// With a scenario temperature profile, 12-15 carry heads 1-4's
// temperatures (10 mV/°C) and each sensor drifts by its true coefficients.
#pragma once

#include <array>
#include <functional>
#include <memory>

#include "calib/model.h"
#include "drivers/adc/adc.h"
#include "sim/scenario.h"

namespace tensorcal::drivers::adc {

struct SimAdcOptions {
  AdcOptions adc;                         // channels, range, rate
  std::array<double, 16> nt_per_v = [] {  // a Mag-03 at ±100 µT: 10 000 nT/V
    std::array<double, 16> a{};
    a.fill(10000);
    return a;
  }();
  sim::Scenario scenario;  // field, presets, noise, drift
  // Platform attitude (P → L) at time t since Start.
  std::function<calib::Mat3(double t_s)> attitude = [](double) {
    return calib::Mat3::Identity();
  };
  // The true field at each sensor in P at time t, nT (sim/survey_world.h: the
  // survey with its gradient and buried targets). Set, it replaces the
  // uniform field of the scenario turned by `attitude`.
  std::function<std::array<calib::Vec3, calib::kSensors>(double t_s)> fields;
  // Real time: `fields` is asked at seconds since this monotonic instant (the
  // simulated receiver's start, so both see the rig at one place), not since
  // Start. 0: since Start.
  int64_t fields_origin_mono_ns = 0;
  // Pace frames to the wall clock (true), or produce rate·timeout worth per Poll.
  bool real_time = true;
  double temperature_c = 25;  // on channel 12 without scenario.temperature
  // Fault injection: the card is "unplugged" at this time for this long (no
  // frames, an unplug and a reconnect event, the gap marked); < 0: never.
  double unplug_at_s = -1;
  double unplug_for_s = 1;
  uint64_t seed = 1;
};

std::unique_ptr<AdcDevice> MakeSimAdc(const SimAdcOptions& options);

}  // namespace tensorcal::drivers::adc
