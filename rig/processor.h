// The processing path: ADC codes → nT → the active calibration → calibrated
// vectors, centre field, TMI and tensor (docs/spec.md#the-tensor), optionally averaged
// down to an output rate. Used by the daemon and by `tensorcal replay`; the TENSOR line
// of a frame is rig::TensorLine (rig/lines.h).
//
//   Processor p(rig, /*decimate=*/10);
//   p.SetCalibration(cal, "2026-12-13T04:05:06Z");   // takes effect at the next frame
//   std::vector<TensorFrame> out;
//   p.Process(block, &out);
//
// With rig.temperature set, each frame's heads' temperatures are read from their
// channels, smoothed over rig.temperature.smooth_s (a moving average that
// runs across gaps: a head's temperature does not jump when frames are lost),
// given to the calibration (Corrector(raw, head_temp_C)) and set on the frame with
// the error its temperature model is predicted to make there (temp_error_nT) and
// temp_out_of_range: a head beyond the calibrated range where that error exceeds
// max_predicted_error_nT, or, for a model without σ, beyond the range by more than
// margin_C (calib::TemperatureErrorModel).
//
// Nothing here allocates per frame once `out` has grown, or blocks.
#pragma once

#include <array>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calib/calibrate.h"
#include "calib/tensor.h"
#include "drivers/adc/adc.h"
#include "rig/calibration_id.h"
#include "rig/rig_config.h"
#include "rig/tensor_frame.h"

namespace tensorcal::rig {

class Processor {
 public:
  explicit Processor(RigConfig rig, int decimate = 1);
  // Between two frames; subsequent frames use it.
  void SetCalibration(const calib::Calibration& cal, std::string_view id);
  void Process(const drivers::adc::AdcBlock& block, std::vector<TensorFrame>* out);
  const std::string& calibration_id() const { return cal_id_.str(); }
  // The calibrated range, when the calibration has a temperature model, and
  // whether beyond it the predicted error decides (else the margin does).
  const std::optional<std::pair<double, double>>& temperature_range() const {
    return temp_range_;
  }
  bool predicts_temperature_error() const { return temp_errors_.has_prediction(); }

 private:
  void FeedTemperature(const uint16_t* codes);
  std::array<double, calib::kSensors> HeadTemperatures() const;
  void SetTemperatures(TensorFrame* f) const;
  void JudgeTemperatures(TensorFrame* f) const;

  RigConfig rig_;
  int decimate_;
  std::optional<calib::Corrector> correct_;
  CalibrationId cal_id_;
  std::array<double, 12> k_{};  // nT per code step, per sensor axis
  calib::PostureVectors sum_;   // zeroed in the constructor and after each output
  int summed_ = 0;
  bool pending_gap_ = false;
  std::string pending_reason_;
  uint64_t seq_ = 0;
  // The temperature window: sums of `bucket_` frames' codes per head, in a ring
  // of at most kBuckets (so a long window at a high rate stays small), and the
  // bucket being filled. Integer sums: the running total never drifts.
  static constexpr size_t kBuckets = 1024;
  std::array<int, calib::kSensors> temp_col_{-1, -1, -1, -1};  // block column
  std::array<double, calib::kSensors> temp_gain_{};            // °C per code step
  std::vector<std::array<int64_t, calib::kSensors>> ring_;
  std::array<int64_t, calib::kSensors> ring_sum_{}, partial_{};
  size_t bucket_ = 1, in_bucket_ = 0, ring_len_ = 0, ring_pos_ = 0;
  std::optional<std::pair<double, double>> temp_range_;
  calib::TemperatureErrorModel temp_errors_{calib::Calibration{}};
};

}  // namespace tensorcal::rig
