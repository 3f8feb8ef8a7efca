// The temperature fits of issue 12 (see temperature.h).
#include "calib/temperature.h"

#include <algorithm>
#include <cmath>

#include "calib/ceres_util.h"
#include "calib/residuals.h"

namespace tensorcal::calib {
namespace {

constexpr size_t kChunk = 128;  // postures per residual block
constexpr int kTempParams = kSensorParams + 6;
constexpr double kPpm = 1e-6;

// The postures with weight > 0 (weights empty: all), gathered so that chunks
// can view them: the readings, their dT and what they are fitted to (the
// reference vectors, or the TMI).
template <typename T>
struct Used {
  std::vector<Vec3> raw;
  std::vector<double> dt;
  std::vector<T> to;
};

template <typename T>
Used<T> Gather(std::span<const Vec3> raw, std::span<const double> dt,
               std::span<const T> to, std::span<const double> weights) {
  Used<T> u;
  for (size_t k = 0; k < raw.size(); ++k) {
    if (!weights.empty() && !(weights[k] > 0)) continue;
    u.raw.push_back(raw[k]);
    u.dt.push_back(dt[k]);
    u.to.push_back(to[k]);
  }
  return u;
}

}  // namespace

bool TemperatureFitOptions::IsValid(std::string* error) const {
  if (max_iterations < 0) {
    *error = "max_iterations must be ≥ 0";
    return false;
  }
  return true;
}

Result<TemperatureSensorFit> FitSensorTemperature(std::span<const Vec3> raw,
                                                  std::span<const double> dt,
                                                  std::span<const Vec3> target,
                                                  std::span<const double> weights,
                                                  const SensorParams& start,
                                                  const TemperatureFitOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Error("temperature fit: " + why);
  if (raw.size() != dt.size() || raw.size() != target.size()) {
    return Error("temperature fit: raw, temperature and reference differ in length");
  }
  const Used<Vec3> u = Gather(raw, dt, target, weights);
  if (u.raw.size() < 10) return Error("temperature fit: fewer than 10 postures");
  std::array<double, kTempParams> p{};
  const std::array<double, kSensorParams> p12 = start.ToArray();
  std::copy(p12.begin(), p12.end(), p.begin());
  for (int a = 0; a < 3; ++a) {
    p[12 + a] = start.temp.scale_per_C[a] / kPpm;
    p[15 + a] = start.temp.bias_nT_per_C[a];
  }
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (size_t s = 0; s < u.raw.size(); s += kChunk) {
    const size_t len = std::min(kChunk, u.raw.size() - s);
    auto* f = new TemperatureVectorResidual(std::span(u.raw).subspan(s, len),
                                            std::span(u.dt).subspan(s, len),
                                            std::span(u.to).subspan(s, len));
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<TemperatureVectorResidual, ceres::DYNAMIC,
                                        kTempParams>(f, static_cast<int>(3 * len)),
        nullptr, p.data());
  }
  ceres::Solver::Summary summary;
  ceres::Solve(detail::LmOptions(options.max_iterations), &problem, &summary);
  TemperatureSensorFit fit;
  fit.converged = summary.termination_type == ceres::CONVERGENCE;
  fit.params = SensorParams::FromArray(p.data());
  for (int a = 0; a < 3; ++a) {
    fit.params.temp.scale_per_C[a] = p[12 + a] * kPpm;
    fit.params.temp.bias_nT_per_C[a] = p[15 + a];
  }
  if (options.covariance) {
    const auto cov =
        detail::BlockCovariance(&problem, p.data(), kTempParams, summary.final_cost,
                                static_cast<int>(3 * u.raw.size()));
    if (cov) {
      auto sd = [&](int j) {
        return std::sqrt(std::max(0.0, (*cov)[j * kTempParams + j]));
      };
      std::array<double, kSensorParams> s12;
      for (int j = 0; j < kSensorParams; ++j) s12[j] = sd(j);
      std::array<double, 6> s6;
      for (int a = 0; a < 3; ++a) {
        s6[a] = sd(12 + a) * kPpm;
        s6[3 + a] = sd(15 + a);
      }
      fit.stddev = s12;
      fit.temp_stddev = s6;
    }
  }
  return fit;
}

Result<TemperatureReference> FitReferenceTemperature(
    std::span<const Vec3> centre, std::span<const double> dt, std::span<const double> tmi,
    std::span<const double> weights, const Mat3& mo, const Vec3& io, int max_iterations) {
  if (centre.size() != dt.size() || centre.size() != tmi.size()) {
    return Error("temperature reference: inputs differ in length");
  }
  const Used<double> u = Gather(centre, dt, tmi, weights);
  if (u.raw.size() < 10) return Error("temperature reference: fewer than 10 postures");
  std::array<double, 9> q = {mo(0, 0), mo(0, 1), mo(0, 2), mo(1, 1), mo(1, 2),
                             mo(2, 2), io.x(),   io.y(),   io.z()};
  std::array<double, 6> t{};
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(po);
  for (size_t s = 0; s < u.raw.size(); s += kChunk) {
    const size_t len = std::min(kChunk, u.raw.size() - s);
    auto* f = new TemperatureScalarResidual(std::span(u.raw).subspan(s, len),
                                            std::span(u.dt).subspan(s, len),
                                            std::span(u.to).subspan(s, len));
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<TemperatureScalarResidual, ceres::DYNAMIC, 9, 6>(
            f, static_cast<int>(len)),
        nullptr, q.data(), t.data());
  }
  ceres::Solver::Summary summary;
  ceres::Solve(detail::LmOptions(max_iterations), &problem, &summary);
  if (!(q[0] > 0 && q[3] > 0 && q[5] > 0)) {
    return Error("temperature reference: Mo came out with a non-positive diagonal");
  }
  TemperatureReference out;
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  Mat3 m;
  m << q[0], q[1], q[2], 0, q[3], q[4], 0, 0, q[5];
  SensorParams centre_p;
  centre_p.i = Vec3(q[6], q[7], q[8]);
  centre_p.temp.scale_per_C = Vec3(t[0], t[1], t[2]) * kPpm;
  centre_p.temp.bias_nT_per_C = Vec3(t[3], t[4], t[5]);
  out.temp = centre_p.temp;
  out.field.reserve(centre.size());
  for (size_t k = 0; k < centre.size(); ++k) {
    out.field.push_back(
        m * (AtReferenceTemperature(centre_p, centre[k], dt[k]) - centre_p.i));
  }
  return out;
}

}  // namespace tensorcal::calib
