// The rig's physics for simulation.
#include "sim/scenario.h"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <random>

namespace tensorcal::sim {

using calib::kDeg;
using calib::kPi;

std::vector<PlanStep> PaperPlan() {
  std::vector<PlanStep> p;
  for (char a : {'x', 'y', 'z'}) {
    p.push_back({PlanStep::Kind::kSweep, a, 20.0, 18, Vec3::Zero()});
  }
  p.push_back({PlanStep::Kind::kRandom, 'z', 0, 183 - 54, Vec3::Zero()});
  return p;
}

std::vector<PlanStep> ExperimentPlan() {
  return {{PlanStep::Kind::kSweep, 'z', 10.0, 36, Vec3::Zero()},
          {PlanStep::Kind::kRandom, 'z', 0, 100, Vec3::Zero()}};
}

std::array<SensorParams, calib::kSensors> PaperPresets() {
  // Table 3 of the paper: rows θ, φ, ψ (°), cx, cy, cz, ix, iy, iz (nT), α, β, γ (°).
  const double t[12][4] = {{-2.46, -3.88, 1.69, -2.62},  {3.53, 1.73, 1.44, -1.45},
                           {1.14, 1.55, 3.62, 2.31},     {1.312, 0.925, 0.897, 1.185},
                           {0.915, 0.943, 1.231, 1.044}, {0.881, 1.315, 0.888, 0.818},
                           {351, 131, 201, 218},         {111, -294, -335, -334},
                           {-208, 217, 99, -251},        {-2.93, 2.64, 2.92, 1.64},
                           {1.75, 3.19, 1.88, 0.89},     {2.28, 0.82, -3.05, -2.54}};
  std::array<SensorParams, calib::kSensors> s;
  for (int n = 0; n < calib::kSensors; ++n) {
    double p[12];
    for (int j = 0; j < 12; ++j) p[j] = t[j][n] * (calib::IsAngleParam(j) ? kDeg : 1.0);
    s[n] = SensorParams::FromArray(p);
  }
  return s;
}

bool Scenario::IsValid(std::string* error) const {
  auto bad = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (!(total_nT > 0)) return bad("field.total_nT must be > 0");
  if (!(baseline_m > 0)) return bad("geometry.baseline_m must be > 0");
  if (!(sensor_noise_nT >= 0 && tmi_noise_nT >= 0 && reference_noise_nT >= 0)) {
    return bad("noise values must be ≥ 0");
  }
  if (sensor_noise_each_nT) {
    for (double v : *sensor_noise_each_nT) {
      if (!(v >= 0)) return bad("noise.sensor_each_nT values must be ≥ 0");
    }
  }
  if (!gradient_nT_per_m.allFinite() ||
      (gradient_nT_per_m - gradient_nT_per_m.transpose()).norm() > 1e-9 ||
      std::abs(gradient_nT_per_m.trace()) > 1e-9) {
    return bad(
        "site.gradient_nT_per_m must be symmetric and trace-free (∇·B = 0, ∇×B = 0)");
  }
  if (!(outlier_fraction >= 0 && outlier_fraction <= 1)) {
    return bad("outliers.fraction must be within 0..1");
  }
  if (!(adc_lsb_nT >= 0)) return bad("noise.adc_lsb_nT must be ≥ 0");
  if (!(diurnal_period_h > 0)) return bad("drift.diurnal_period_h must be > 0");
  if (plan.empty()) return bad("the attitude plan is empty");
  for (const PlanStep& st : plan) {
    if (st.count < 1) return bad("every plan step needs count ≥ 1");
    if (st.kind == PlanStep::Kind::kSweep && st.axis != 'x' && st.axis != 'y' &&
        st.axis != 'z') {
      return bad("a sweep's axis must be x, y or z");
    }
  }
  for (const SensorParams& p : sensors) {
    if (!(p.c.minCoeff() > 0)) return bad("scale factors must be > 0");
  }
  if (temperature && !temperature->IsValid(error)) return false;
  return true;
}

double TotalFieldAt(const Scenario& s, double t_s) {
  return s.total_nT + s.drift_nT_per_h * t_s / 3600.0 +
         s.diurnal_amplitude_nT * std::sin(2 * kPi * t_s / (3600.0 * s.diurnal_period_h));
}

namespace {

std::vector<Mat3> Attitudes(const std::vector<PlanStep>& plan, std::mt19937_64& rng) {
  std::vector<Mat3> out;
  std::normal_distribution<double> g(0.0, 1.0);
  for (const PlanStep& st : plan) {
    switch (st.kind) {
      case PlanStep::Kind::kSweep:
        for (int k = 0; k < st.count; ++k) {
          const double a = k * st.step_deg * kDeg;
          out.push_back(st.axis == 'x'   ? calib::Rx(a)
                        : st.axis == 'y' ? calib::Ry(a)
                                         : calib::Rz(a));
        }
        break;
      case PlanStep::Kind::kRandom:
        for (int k = 0; k < st.count; ++k) {  // uniform on SO(3)
          Eigen::Quaterniond q(g(rng), g(rng), g(rng), g(rng));
          out.push_back(q.normalized().toRotationMatrix());
        }
        break;
      case PlanStep::Kind::kFixed:
        out.push_back(calib::AttitudeMatrix(st.attitude_deg.x() * kDeg,
                                            st.attitude_deg.y() * kDeg,
                                            st.attitude_deg.z() * kDeg));
        break;
    }
  }
  return out;
}

}  // namespace

std::vector<Mat3> PlanAttitudes(const std::vector<PlanStep>& plan, uint64_t seed) {
  std::mt19937_64 rng(seed);
  return Attitudes(plan, rng);
}

namespace {

Vec3 RandomDirection(std::mt19937_64& rng) {
  std::normal_distribution<double> g(0.0, 1.0);
  return Vec3(g(rng), g(rng), g(rng)).normalized();
}

}  // namespace

Mat3 RandomGradient(double magnitude, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  Mat3 a;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) a(r, c) = g(rng);
  }
  Mat3 s = (a + a.transpose()) / 2;
  s -= s.trace() / 3 * Mat3::Identity();
  const double top = s.jacobiSvd().singularValues()(0);
  return top > 0 ? Mat3(s * (magnitude / top)) : Mat3::Zero();
}

double TemperatureProfile::At(int n, double t_s) const {
  double t = start_C + ramp_C_per_h * t_s / 3600.0 + head_offset_C[n];
  for (const auto& [from_s, add_C] : steps) {
    if (t_s >= from_s) t += add_C;
  }
  return t;
}

bool TemperatureProfile::IsValid(std::string* error) const {
  auto finite = [](double v) { return std::isfinite(v); };
  bool ok = finite(reference_C) && finite(start_C) && finite(ramp_C_per_h);
  for (const auto& [from_s, add_C] : steps) ok = ok && finite(from_s) && finite(add_C);
  for (double o : head_offset_C) ok = ok && finite(o);
  if (!ok && error) *error = "temperature profile: every value must be a finite number";
  return ok;
}

namespace {

// The posture's temp_C, and s1..s4_temp_C when the heads differ.
void SetTemperatures(const TemperatureProfile& tp, calib::Posture* p) {
  std::array<double, calib::kSensors> head;
  for (int n = 0; n < calib::kSensors; ++n) head[n] = tp.At(n, p->time_s);
  p->temp_c = calib::MeanHeadTemp(head);
  const bool same =
      std::all_of(head.begin(), head.end(), [&](double t) { return t == head[0]; });
  if (!same) p->head_temp_c = head;
}

}  // namespace

namespace {

// A posture's fault: a kick to one sensor's reading or an error in its TMI.
void AddFault(const Scenario& s, std::mt19937_64& rng,
              std::uniform_real_distribution<double>& uni, calib::Posture* p) {
  if (uni(rng) < 0.5) {
    const int n = static_cast<int>(uni(rng) * calib::kSensors) % calib::kSensors;
    const double m = s.kick_nT[0] + uni(rng) * (s.kick_nT[1] - s.kick_nT[0]);
    p->raw[n] += m * RandomDirection(rng);
  } else {
    const double m =
        s.tmi_error_nT[0] + uni(rng) * (s.tmi_error_nT[1] - s.tmi_error_nT[0]);
    p->tmi += uni(rng) < 0.5 ? m : -m;
  }
}

}  // namespace

SimulatedSet Simulate(const Scenario& s, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  const std::vector<Mat3> att = Attitudes(s.plan, rng);
  const Vec3 dir_l =
      calib::EarthField(1.0, s.inclination_deg * kDeg, s.declination_deg * kDeg);
  SimulatedSet out;
  out.postures.reserve(att.size());
  for (size_t k = 0; k < att.size(); ++k) {
    calib::Posture p;
    p.id = static_cast<int>(k + 1);
    p.time_s = static_cast<double>(k) * s.seconds_per_posture;
    const double f = TotalFieldAt(s, p.time_s);
    const Vec3 b = att[k].transpose() * (f * dir_l);
    const Mat3 tensor = att[k].transpose() * s.gradient_nT_per_m * att[k];
    std::array<Vec3, calib::kSensors> at_sensor;
    for (int n = 0; n < calib::kSensors; ++n) {
      at_sensor[n] = b + tensor * calib::SensorPosition(n, s.baseline_m);
      const SensorParams& sp =
          s.temperature
              ? calib::AtTemperature(s.sensors[n], s.temperature->At(n, p.time_s) -
                                                       s.temperature->reference_C)
              : s.sensors[n];
      Vec3 r = calib::Forward(sp, at_sensor[n]);
      const double noise =
          s.sensor_noise_each_nT ? (*s.sensor_noise_each_nT)[n] : s.sensor_noise_nT;
      for (int j = 0; j < 3; ++j) r[j] += noise * g(rng);
      if (s.adc_lsb_nT > 0) {
        for (int j = 0; j < 3; ++j) r[j] = s.adc_lsb_nT * std::round(r[j] / s.adc_lsb_nT);
      }
      p.raw[n] = r;
    }
    p.tmi = f + s.tmi_noise_nT * g(rng);
    if (s.temperature) SetTemperatures(*s.temperature, &p);
    if (s.outlier_fraction > 0 && uni(rng) < s.outlier_fraction) {
      AddFault(s, rng, uni, &p);
      out.outliers.push_back(p.id);
    }
    if (s.write_reference) {
      Vec3 ref = b;
      for (int j = 0; j < 3; ++j) ref[j] += s.reference_noise_nT * g(rng);
      p.ref = ref;
    }
    if (s.write_attitude) p.attitude = calib::AttitudeAngles(att[k]);
    out.truth.push_back(b);
    out.truth_at_sensor.push_back(at_sensor);
    out.true_tensor.push_back(tensor);
    out.true_tmi.push_back(f);
    out.postures.push_back(std::move(p));
  }
  return out;
}

}  // namespace tensorcal::sim
