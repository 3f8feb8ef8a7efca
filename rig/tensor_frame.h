// TensorFrame: one output frame of the processing path (rig/processor.h), what
// the TENSOR line (rig/lines.h) and the posture window are made from.
#pragma once

#include <cstdint>
#include <string>

#include "calib/metrics.h"
#include "calib/tensor.h"

namespace tensorcal::rig {

struct TensorFrame {
  uint64_t seq = 0;     // output frame number
  int64_t mono_ns = 0;  // time of the (last averaged) ADC frame
  int64_t utc_ns = 0;
  calib::PostureVectors raw;  // the raw vectors (ADC-scaled, averaged), nT
  calib::PostureVectors b;    // calibrated vectors of sensors 1..4, nT
  calib::Tensor tensor;
  bool gap_before = false;  // input frames were lost just before this one
  std::string gap_reason;
  std::string calibration;  // id of the calibration in force ("" : none, raw)
};

}  // namespace tensorcal::rig
