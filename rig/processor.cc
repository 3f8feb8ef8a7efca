// The processing path: codes → nT → calibration → tensor.
#include "rig/processor.h"

#include <algorithm>

namespace tensorcal::rig {

Processor::Processor(RigConfig rig, int decimate)
    : rig_(std::move(rig)), decimate_(std::max(1, decimate)) {
  for (calib::Vec3& v : sum_) v.setZero();  // Eigen does not zero on construction
  for (int a = 0; a < 12; ++a)
    k_[a] = rig_.range_v / 32768.0 * rig_.nt_per_v[rig_.channel_of[a]];
}

void Processor::SetCalibration(const calib::Calibration& cal, std::string id) {
  correct_.emplace(cal);
  cal_id_ = std::move(id);
}

void Processor::Process(const drivers::adc::AdcBlock& block,
                        std::vector<TensorFrame>* out) {
  const int ch = block.channels;
  const size_t frames = block.frames();
  if (block.gap_before) {
    summed_ = 0;  // never average across a gap
    for (calib::Vec3& v : sum_) v.setZero();
    pending_gap_ = true;
    pending_reason_ = block.gap_reason;
  }
  const int64_t period_ns = static_cast<int64_t>(1e9 / rig_.rate_hz);
  for (size_t k = 0; k < frames; ++k) {
    const uint16_t* codes = &block.codes[k * ch];
    for (int n = 0; n < calib::kSensors; ++n) {
      for (int a = 0; a < 3; ++a) {
        const int c = rig_.channel_of[3 * n + a] - rig_.first_channel;
        sum_[n][a] += (static_cast<double>(codes[c]) - 32768.0) * k_[3 * n + a];
      }
    }
    if (++summed_ < decimate_) continue;
    calib::PostureVectors raw;
    for (int n = 0; n < calib::kSensors; ++n) raw[n] = sum_[n] / summed_;
    for (calib::Vec3& v : sum_) v.setZero();
    summed_ = 0;
    TensorFrame f;
    f.seq = seq_++;
    const int64_t back = static_cast<int64_t>(frames - 1 - k) * period_ns;
    f.mono_ns = block.at.mono_ns - back;
    f.utc_ns = block.at.utc_ns - back;
    f.raw = raw;
    f.b = correct_ ? (*correct_)(raw) : raw;
    f.tensor = calib::ComputeTensor(f.b, rig_.baseline_m);
    f.calibration = cal_id_;
    if (pending_gap_) {
      f.gap_before = true;
      f.gap_reason = std::move(pending_reason_);
      pending_gap_ = false;
    }
    out->push_back(std::move(f));
  }
}

}  // namespace tensorcal::rig
