// The processing path: codes → nT → calibration → tensor.
#include "rig/processor.h"

#include <algorithm>
#include <cmath>

#include "drivers/adc/protocol.h"

namespace tensorcal::rig {

Processor::Processor(RigConfig rig, int decimate)
    : rig_(std::move(rig)), decimate_(std::max(1, decimate)) {
  for (calib::Vec3& v : sum_) v.setZero();  // Eigen does not zero on construction
  const double volts_per_code = drivers::adc::protocol::VoltsPerCode(rig_.range_v);
  for (int a = 0; a < 12; ++a) k_[a] = volts_per_code * rig_.nt_per_v[rig_.channel_of[a]];
  const TemperatureInputs& t = rig_.temperature;
  if (!t.enabled()) return;
  for (int n = 0; n < calib::kSensors; ++n) {
    if (t.channel[n] >= 0) temp_col_[n] = t.channel[n] - rig_.first_channel;
    temp_gain_[n] = t.c_per_v[n] * volts_per_code;
  }
  const size_t window = std::max<size_t>(1, std::llround(t.smooth_s * rig_.rate_hz));
  bucket_ = (window + kBuckets - 1) / kBuckets;
  ring_.assign(std::max<size_t>(1, window / bucket_), {});
}

void Processor::SetCalibration(const calib::Calibration& cal, std::string_view id) {
  correct_.emplace(cal);
  cal_id_ = CalibrationId::Of(id);
  temp_range_.reset();
  temp_errors_ = calib::TemperatureErrorModel(cal);
  if (cal.temperature && rig_.temperature.enabled())
    temp_range_.emplace(cal.temperature->min_C, cal.temperature->max_C);
}

void Processor::FeedTemperature(const uint16_t* codes) {
  for (int n = 0; n < calib::kSensors; ++n)
    if (temp_col_[n] >= 0) partial_[n] += codes[temp_col_[n]];
  if (++in_bucket_ < bucket_) return;
  std::array<int64_t, calib::kSensors>& slot = ring_[ring_pos_];
  for (int n = 0; n < calib::kSensors; ++n) {
    ring_sum_[n] += partial_[n] - slot[n];
    slot[n] = partial_[n];
    partial_[n] = 0;
  }
  in_bucket_ = 0;
  if (++ring_pos_ == ring_.size()) ring_pos_ = 0;
  ring_len_ = std::min(ring_len_ + 1, ring_.size());
}

std::array<double, calib::kSensors> Processor::HeadTemperatures() const {
  const TemperatureInputs& t = rig_.temperature;
  const double per_frame = 1.0 / static_cast<double>(ring_len_ * bucket_ + in_bucket_);
  std::array<double, calib::kSensors> out{};
  double sum = 0;
  int have = 0;
  for (int n = 0; n < calib::kSensors; ++n) {
    if (temp_col_[n] < 0) continue;
    const double code = static_cast<double>(ring_sum_[n] + partial_[n]) * per_frame;
    out[n] = t.offset_C[n] + temp_gain_[n] * (code - drivers::adc::protocol::kZeroCode);
    sum += out[n];
    ++have;
  }
  for (int n = 0; n < calib::kSensors; ++n)
    if (temp_col_[n] < 0) out[n] = sum / have;  // a head without its own: the mean
  return out;
}

void Processor::SetTemperatures(TensorFrame* f) const {
  const std::array<double, calib::kSensors> temp = HeadTemperatures();
  f->head_temp_C = temp;
  f->temp_C = calib::MeanHeadTemp(temp);
}

// After the correction: the prediction scales with the field the frame measured.
void Processor::JudgeTemperatures(TensorFrame* f) const {
  if (!temp_range_) return;
  const TemperatureInputs& t = rig_.temperature;
  const calib::TemperatureErrorModel::Assessment a = temp_errors_.Assess(
      *f->head_temp_C, f->tensor.tmi, {t.max_predicted_error_nT, t.margin_C});
  f->temp_error_nT = a.predicted_error_nT;
  f->temp_out_of_range = a.out_of_range;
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
  // A block narrower than the rig (a foreign capture) carries no temperatures.
  const bool temps =
      !ring_.empty() && *std::max_element(temp_col_.begin(), temp_col_.end()) < ch;
  for (size_t k = 0; k < frames; ++k) {
    const uint16_t* codes = &block.codes[k * ch];
    if (temps) FeedTemperature(codes);
    for (int n = 0; n < calib::kSensors; ++n) {
      for (int a = 0; a < 3; ++a) {
        const int c = rig_.channel_of[3 * n + a] - rig_.first_channel;
        sum_[n][a] +=
            (static_cast<double>(codes[c]) - drivers::adc::protocol::kZeroCode) *
            k_[3 * n + a];
      }
    }
    if (++summed_ < decimate_) continue;
    // Built where it stays: a frame is ~600 bytes, and a copy of it per frame
    // was a third of the path's time.
    TensorFrame& f = out->emplace_back();
    if (summed_ == 1) {
      f.raw = sum_;
    } else {
      const double inv = 1.0 / summed_;  // one division per output, not twelve
      for (int n = 0; n < calib::kSensors; ++n) f.raw[n] = sum_[n] * inv;
    }
    for (calib::Vec3& v : sum_) v.setZero();
    summed_ = 0;
    f.seq = seq_++;
    const int64_t back = static_cast<int64_t>(frames - 1 - k) * period_ns;
    f.mono_ns = block.at.mono_ns - back;
    f.utc_ns = block.at.utc_ns - back;
    if (temps) {
      SetTemperatures(&f);
      f.b = correct_ ? (*correct_)(f.raw, *f.head_temp_C) : f.raw;
    } else {
      f.b = correct_ ? (*correct_)(f.raw) : f.raw;
    }
    f.tensor = calib::ComputeTensor(f.b, rig_.baseline_m);
    if (temps) JudgeTemperatures(&f);
    f.calibration = cal_id_;
    if (pending_gap_) {
      f.gap_before = true;
      f.gap_reason = std::move(pending_reason_);
      pending_gap_ = false;
    }
  }
}

}  // namespace tensorcal::rig
