// The processing path: ADC codes → nT → the active calibration → calibrated
// vectors, centre field, TMI and tensor (SPEC §5), optionally averaged down to
// an output rate. Used by the daemon and by `tensorcal replay`.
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
#include "daemon/rig.h"
#include "drivers/adc/adc.h"

namespace tensorcal::daemon {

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

// The stream's TENSOR line of a frame; t counts from the stream's first frame.
std::string TensorLineOf(const TensorFrame& f, int64_t first_mono_ns);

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

}  // namespace tensorcal::daemon
