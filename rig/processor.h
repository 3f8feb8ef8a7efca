// The processing path: ADC codes → nT → the active calibration → calibrated
// vectors, centre field, TMI and tensor (SPEC §5), optionally averaged down to
// an output rate. Used by the daemon and by `tensorcal replay`; the TENSOR line
// of a frame is rig::TensorLine (rig/lines.h).
//
//   Processor p(rig, /*decimate=*/10);
//   p.SetCalibration(cal, "2026-12-13T04:05:06Z");   // takes effect at the next frame
//   std::vector<TensorFrame> out;
//   p.Process(block, &out);
//
// Nothing here allocates per frame once `out` has grown, or blocks.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "calib/calibrate.h"
#include "calib/tensor.h"
#include "drivers/adc/adc.h"
#include "rig/rig_config.h"
#include "rig/tensor_frame.h"

namespace tensorcal::rig {

class Processor {
 public:
  explicit Processor(RigConfig rig, int decimate = 1);
  // Between two frames; subsequent frames use it.
  void SetCalibration(const calib::Calibration& cal, std::string id);
  void Process(const drivers::adc::AdcBlock& block, std::vector<TensorFrame>* out);
  const std::string& calibration_id() const { return cal_id_; }

 private:
  RigConfig rig_;
  int decimate_;
  std::optional<calib::Corrector> correct_;
  std::string cal_id_;
  std::array<double, 12> k_{};  // nT per code step, per sensor axis
  calib::PostureVectors sum_;   // zeroed in the constructor and after each output
  int summed_ = 0;
  bool pending_gap_ = false;
  std::string pending_reason_;
  uint64_t seq_ = 0;
};

}  // namespace tensorcal::rig
