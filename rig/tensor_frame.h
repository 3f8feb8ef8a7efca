// TensorFrame: one output frame of the processing path (rig/processor.h), what
// the TENSOR line (rig/lines.h) and the posture window are made from.
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>

#include "calib/metrics.h"
#include "calib/tensor.h"
#include "rig/calibration_id.h"

namespace tensorcal::rig {

// Where the rig was at a frame's time: the GNSS fix interpolated to it.
struct FramePosition {
  double lat_deg = 0, lon_deg = 0;  // WGS 84, degrees
  double alt_m = 0;                 // above mean sea level, m; NaN: no height
  int fix = 0;                      // 0 none, 2 2-D, 3 3-D (gpsd's TPV mode)
  double age_s = 0;  // the frame's time minus the fix at or before it, s (NaN: none)
  double eph_m = 0, epv_m = 0;  // horizontal and vertical error estimates, m
  bool stale = false;           // the fix is older than the configured limit
  // The rig's attitude (docs/targets.md): heading_deg is the platform x axis'
  // azimuth from north, clockwise (NaN: none); a level rig has roll = pitch = 0.
  double heading_deg = std::numeric_limits<double>::quiet_NaN();
  double roll_deg = 0, pitch_deg = 0;
};

struct TensorFrame {
  // User-provided on purpose: `out.emplace_back()` would otherwise zero all
  // ~550 bytes before the member initialisers run, on every frame of the
  // processing path. raw and b are set by whoever makes a frame.
  TensorFrame() {}
  uint64_t seq = 0;     // output frame number
  int64_t mono_ns = 0;  // time of the (last averaged) ADC frame
  int64_t utc_ns = 0;
  calib::PostureVectors raw;  // the raw vectors (ADC-scaled, averaged), nT
  calib::PostureVectors b;    // calibrated vectors of sensors 1..4, nT
  calib::Tensor tensor;
  bool gap_before = false;  // input frames were lost just before this one
  std::string gap_reason;
  CalibrationId calibration;  // the calibration in force ("" : none, raw)
  // The heads' temperatures, °C, smoothed: set when a temperature
  // source is configured. temp_C is their mean, the TENSOR line's member.
  std::optional<std::array<double, calib::kSensors>> head_temp_C;
  std::optional<double> temp_C;
  // The error the calibration's temperature model is predicted to make at the
  // heads' temperatures (the worst head's, nT), when its coefficients have σ.
  std::optional<double> temp_error_nT;
  // Beyond the calibrated range with a predicted error over the limit, or, without
  // a prediction, beyond the range and its margin.
  bool temp_out_of_range = false;
  // Set when [gnss] is configured (driver other than "none").
  std::optional<FramePosition> position;
};

}  // namespace tensorcal::rig
