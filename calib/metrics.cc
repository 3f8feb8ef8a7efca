// The accuracy metrics (docs/spec.md#metrics).
#include "calib/metrics.h"

#include <cmath>

namespace tensorcal::calib {

void RmseAccumulator::Add(const PostureVectors& b, double tmi) {
  ++count_;
  for (int n = 0; n < kSensors; ++n) {
    const double e = b[n].norm() - tmi;
    tmi_sq_[n] += e * e;
  }
  const auto c = ComputeTensor(b, baseline_m_).measured.ToArray();
  for (int j = 0; j < 6; ++j) tensor_sq_[j] += c[j] * c[j];
}

std::array<double, kSensors> RmseAccumulator::Tmi() const {
  std::array<double, kSensors> r{};
  for (int n = 0; n < kSensors; ++n) r[n] = count_ ? std::sqrt(tmi_sq_[n] / count_) : 0.0;
  return r;
}

std::array<double, 6> RmseAccumulator::Tensor() const {
  std::array<double, 6> r{};
  for (int j = 0; j < 6; ++j) r[j] = count_ ? std::sqrt(tensor_sq_[j] / count_) : 0.0;
  return r;
}

std::array<double, kSensors> TmiRmse(std::span<const PostureVectors> b,
                                     std::span<const double> tmi) {
  RmseAccumulator acc(1.0);
  for (size_t k = 0; k < b.size(); ++k) acc.Add(b[k], tmi[k]);
  return acc.Tmi();
}

std::array<double, 6> TensorRmse(std::span<const PostureVectors> b, double baseline_m) {
  RmseAccumulator acc(baseline_m);
  for (const PostureVectors& v : b) acc.Add(v, 0.0);
  return acc.Tensor();
}

double PmeaTerm(double estimate, double preset) {
  if (preset == 0.0) return estimate == 0.0 ? 100.0 : -INFINITY;
  return 100.0 * (1.0 - std::abs(estimate - preset) / std::abs(preset));
}

Pmea MinPmea(std::span<const double> estimates, std::span<const double> presets) {
  Pmea p;
  for (size_t j = 0; j < estimates.size(); ++j) {
    const double t = PmeaTerm(estimates[j], presets[j]);
    if (t < p.value || p.worst < 0) {
      p.value = t;
      p.worst = static_cast<int>(j);
    }
  }
  return p;
}

}  // namespace tensorcal::calib
