// The accuracy metrics (docs/spec.md#metrics).
#pragma once

#include <array>
#include <span>
#include <vector>

#include "calib/model.h"
#include "calib/tensor.h"

namespace tensorcal::calib {

// Calibrated vectors of one posture, sensors 1..4.
using PostureVectors = std::array<Vec3, kSensors>;

// Streaming accumulator of the TMI and tensor RMSEs, one posture at a time.
class RmseAccumulator {
 public:
  explicit RmseAccumulator(double baseline_m) : baseline_m_(baseline_m) {}
  void Add(const PostureVectors& b, double tmi);
  std::array<double, kSensors> Tmi() const;
  std::array<double, 6> Tensor() const;
  size_t count() const { return count_; }

 private:
  double baseline_m_;
  size_t count_ = 0;
  std::array<double, kSensors> tmi_sq_{};
  std::array<double, 6> tensor_sq_{};
};

// TMI RMSE per sensor: sqrt(mean_k (‖b̂_{n,k}‖ − F_k)²), nT.
std::array<double, kSensors> TmiRmse(std::span<const PostureVectors> b,
                                     std::span<const double> tmi);

// Tensor component RMSE against G_true = 0 (uniform field), nT/m, in
// kTensorNames order.
std::array<double, 6> TensorRmse(std::span<const PostureVectors> b, double baseline_m);

// PMEA term of one parameter: 100·(1 − |est − preset|/|preset|), %.
double PmeaTerm(double estimate, double preset);

// PMEA over a set of parameters: the minimum term, with the index where it fell.
struct Pmea {
  double value = 100.0;
  int worst = -1;
};
Pmea MinPmea(std::span<const double> estimates, std::span<const double> presets);

}  // namespace tensorcal::calib
