// The rig's physics for simulation: field, presets, attitude plan, noise, faults.
//
// A Scenario is everything needed to synthesise a posture set
// (docs/spec.md#simulation-of-the-paper). The paper's scenario is built in; any other
// comes from a TOML file (formats/).
//
//   Scenario s;                       // the paper's
//   s.sensor_noise_nT = 0.5;
//   SimulatedSet set = Simulate(s, /*seed=*/7);
//   // set.postures is what `tensorcal calibrate` reads; set.truth the true field
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "calib/model.h"
#include "calib/posture.h"

namespace tensorcal::sim {

using calib::Mat3;
using calib::SensorParams;
using calib::Vec3;

// One step of an attitude plan.
struct PlanStep {
  enum class Kind { kSweep, kRandom, kFixed };
  Kind kind = Kind::kRandom;
  char axis = 'z';                   // kSweep: platform axis x, y or z
  double step_deg = 20;              // kSweep: angle between postures
  int count = 1;                     // kSweep, kRandom: postures in the step
  Vec3 attitude_deg = Vec3::Zero();  // kFixed: roll, pitch, yaw
};

// The platform attitudes (P → L) of a plan, in order; random steps from `seed`.
std::vector<Mat3> PlanAttitudes(const std::vector<PlanStep>& plan, uint64_t seed);

// The paper's simulation plan: 18×20° about X, Y, Z, then random to 183.
std::vector<PlanStep> PaperPlan();
// The paper's experiment plan: 36×10° about Z, then 100 random (136 postures).
std::vector<PlanStep> ExperimentPlan();

// The presets of the paper's Table 3 (sensors 1..4).
std::array<SensorParams, calib::kSensors> PaperPresets();

// The heads' temperature over a session: a start, a linear ramp, steps,
// and a fixed offset per head. The sensors' true temperature coefficients are
// in Scenario::sensors[n].temp, relative to reference_C.
struct TemperatureProfile {
  double reference_C = 20.0;                            // T₀ of the true coefficients
  double start_C = 20.0;                                // at t = 0
  double ramp_C_per_h = 0.0;                            // linear change
  std::vector<std::pair<double, double>> steps{};       // (from t s, add °C) each
  std::array<double, calib::kSensors> head_offset_C{};  // added per head

  // Head n's (0-based) temperature at t seconds into the session, °C.
  double At(int n, double t_s) const;
  bool IsValid(std::string* error) const;
};

struct Scenario {
  double total_nT = 55000;  // |F| at the session start
  double inclination_deg = 60;
  double declination_deg = -7;
  double baseline_m = 0.5;
  std::array<SensorParams, calib::kSensors> sensors = PaperPresets();
  std::vector<PlanStep> plan = PaperPlan();
  double seconds_per_posture = 10;  // time between postures
  double sensor_noise_nT = 1.0;     // Gaussian, per axis of each raw reading
  // Per-sensor noise (sensors 1..4), nT; when set it replaces sensor_noise_nT.
  std::optional<std::array<double, calib::kSensors>> sensor_noise_each_nT;
  // The site gradient in L (symmetric, trace-free), nT/m, row i = ∂Bi/∂(x, y, z):
  // the field at sensor n is F_L + G·R·x_n; the magnetometer reads the centre's.
  Mat3 gradient_nT_per_m = Mat3::Zero();
  double tmi_noise_nT = 0.0;          // Gaussian, on the magnetometer reading
  double reference_noise_nT = 0.0;    // Gaussian, per axis of the ref_* columns
  double drift_nT_per_h = 0.0;        // linear change of |F| over the session
  double diurnal_amplitude_nT = 0.0;  // sinusoidal change of |F|
  double diurnal_period_h = 24.0;
  double outlier_fraction = 0.0;                   // share of postures hit by a fault
  std::array<double, 2> kick_nT = {30, 300};       // a sensor kicked by a vehicle
  std::array<double, 2> tmi_error_nT = {30, 300};  // a bad magnetometer reading
  double adc_lsb_nT = 0.0;      // quantisation step of the raw readings; 0 = off
  bool write_reference = true;  // fill the ref_* columns (the true field in P)
  bool write_attitude = true;   // fill the roll/pitch/yaw columns
  // The heads' temperatures; set: the sensors drift by sensors[n].temp, and the
  // postures carry temp_C (and s1..s4_temp_C when the heads differ).
  std::optional<TemperatureProfile> temperature;

  bool IsValid(std::string* error) const;
};

// A random symmetric trace-free gradient whose largest |eigenvalue| (the largest
// field change per metre in any direction) is magnitude, nT/m.
Mat3 RandomGradient(double magnitude, uint64_t seed);

struct SimulatedSet {
  calib::PostureSet postures;
  std::vector<Vec3> truth;  // true field in P at the array centre per posture, nT
  std::vector<std::array<Vec3, calib::kSensors>> truth_at_sensor;  // ... at each sensor
  std::vector<Mat3> true_tensor;  // true gradient in P per posture, nT/m
  std::vector<double> true_tmi;   // true |F| per posture, nT
  std::vector<int> outliers;      // posture ids that were given a fault
};

SimulatedSet Simulate(const Scenario& s, uint64_t seed);

// The total field |F| at time t of the session (drift and diurnal variation).
double TotalFieldAt(const Scenario& s, double t_s);

}  // namespace tensorcal::sim
