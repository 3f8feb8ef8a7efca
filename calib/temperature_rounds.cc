// The temperature rounds of a calibration (calib/temperature_rounds.h).
#include "calib/temperature_rounds.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "calib/method_table.h"
#include "calib/stopwatch.h"

namespace tensorcal::calib {
namespace {

using detail::Format;

// Every posture's temperature of head n minus T₀, °C.
std::vector<double> HeadDt(const PostureSet& ps, int n, double t0_C) {
  std::vector<double> dt(ps.size());
  for (size_t k = 0; k < ps.size(); ++k) dt[k] = *HeadTemp(ps[k], n) - t0_C;
  return dt;
}

// The postures with every reading taken back to T₀ by the sensors' i and temp.
PostureSet AtReference(const PostureSet& ps, const std::array<SensorParams, kSensors>& s,
                       double t0_C) {
  PostureSet out = ps;
  for (Posture& p : out) {
    for (int n = 0; n < kSensors; ++n) {
      p.raw[n] = AtReferenceTemperature(s[n], p.raw[n], *HeadTemp(p, n) - t0_C);
    }
  }
  return out;
}

// Each sensor's 18 parameters on the raw readings against the artificial centre
// field with the common drift taken out (FitReferenceTemperature). The joint
// method keeps its own 12 and takes the coefficients: its centre field, tied to
// the TMI only through its σ, would take up part of the common drift, and
// alternating with it converges slowly.
Status FitTemperatures(const PostureSet& ps, const PostureSet& at_ref,
                       const CalibrationOptions& opt, double t0_C, CoreFit* core,
                       Calibration* cal) {
  std::array<std::vector<double>, kSensors> dt;
  for (int n = 0; n < kSensors; ++n) dt[n] = HeadDt(ps, n, t0_C);
  std::vector<Vec3> centre;
  std::vector<double> dt_centre, tmi;
  for (size_t k = 0; k < ps.size(); ++k) {
    centre.push_back(CentreReading(at_ref[k]));
    dt_centre.push_back((dt[0][k] + dt[1][k] + dt[2][k] + dt[3][k]) / kSensors);
    tmi.push_back(ps[k].tmi);
  }
  const SensorParams& r = cal->reference->params;
  Result<TemperatureReference> ref = FitReferenceTemperature(
      centre, dt_centre, tmi, core->w, CorrectionMatrix(r), r.i, opt.max_iterations);
  if (!ref) return Error("temperature reference: " + ref.error());
  cal->fit.converged = cal->fit.converged && ref->converged;
  cal->temperature->common_stddev.reset();
  if (opt.covariance) cal->temperature->common_stddev = ref->temp_stddev;
  // kCoefficientsOnly (joint): the method keeps its own 12 parameters.
  const bool joint = RowOf(cal->method).temperature == TemperatureFit::kCoefficientsOnly;
  TemperatureFitOptions to;
  to.covariance = opt.covariance;
  to.max_iterations = opt.max_iterations;
  for (int n = 0; n < kSensors; ++n) {
    std::vector<Vec3> raw(ps.size());
    for (size_t k = 0; k < ps.size(); ++k) raw[k] = ps[k].raw[n];
    SensorCalibration& s = cal->sensors[n];
    Result<TemperatureSensorFit> f =
        FitSensorTemperature(raw, dt[n], ref->field, core->w, s.params, to);
    if (!f) return Error("sensor " + std::to_string(n + 1) + ": " + f.error());
    s.temp_stddev = f->temp_stddev;
    cal->fit.converged = cal->fit.converged && f->converged;
    if (joint) {
      s.params.temp = f->params.temp;
      continue;
    }
    s.params = f->params;
    s.stddev = f->stddev;
  }
  if (!joint) core->bref = std::move(ref->field);
  return Status::Ok();
}

// Whether a round's new coefficients change no reading taken back to T₀ by more
// than kSettledNT: `reach` is the largest |raw| and `span` the largest |T − T₀|.
constexpr double kSettledNT = 0.05;
bool Settled(const std::array<SensorParams, kSensors>& before, const Calibration& after,
             double reach, double span) {
  for (int n = 0; n < kSensors; ++n) {
    const TemperatureCoeffs &a = before[n].temp, &b = after.sensors[n].params.temp;
    const double scale = (a.scale_per_C - b.scale_per_C).cwiseAbs().maxCoeff();
    const double bias = (a.bias_nT_per_C - b.bias_nT_per_C).cwiseAbs().maxCoeff();
    if (!((scale * reach + bias) * span <= kSettledNT)) return false;
  }
  return true;
}

// The postures' temperature range over every head, their mean, and the head
// whose own span is the narrowest (1-based) with that span.
struct HeadRange {
  double min_C = 0, max_C = 0, mean_C = 0;
  double narrowest_span_C = std::numeric_limits<double>::infinity();
  int narrowest = 1;
};
HeadRange RangeOfHeads(const PostureSet& ps) {
  HeadRange h;
  h.min_C = h.max_C = *HeadTemp(ps[0], 0);
  double sum = 0;
  for (int n = 0; n < kSensors; ++n) {
    double lo = *HeadTemp(ps[0], n), hi = lo;
    for (const Posture& p : ps) {
      const double t = *HeadTemp(p, n);
      lo = std::min(lo, t);
      hi = std::max(hi, t);
      sum += t;
    }
    h.min_C = std::min(h.min_C, lo);
    h.max_C = std::max(h.max_C, hi);
    if (hi - lo < h.narrowest_span_C) {
      h.narrowest_span_C = hi - lo;
      h.narrowest = n + 1;
    }
  }
  h.mean_C = sum / (kSensors * double(ps.size()));
  return h;
}

}  // namespace

// Rounds of a fit with a temperature model: the method on the readings taken back
// to T₀ by the last round's coefficients, then (when fitted) the coefficients
// again, against the artificial reference. A fit's first round runs the
// artificial method without the outlier search (readings that still drift would
// look like outliers). The later rounds are candidates for the last (the method
// asked for, the outlier search and covariance), but for the joint method the
// second is the artificial method's as well: its coefficients then move by about
// 1 % of the second's move (0.0001 nT/°C after 0.02 on the temperature tests'
// rigs), so the joint fit, the slowest, runs once. The rounds stop at the first
// candidate whose new coefficients would take no reading back differently by more
// than kSettledNT: the method then ran on readings as good as the next round's
// (drifts of hundreds of °C, as 100 000 postures at 10 s each with
// config/sim-temperature.toml's ramp, take one more). A lab model's coefficients
// are held; its second round takes the readings back around the biases the first
// found.
constexpr int kMaxTemperatureRounds = 4;
Result<CoreFit> FitWithTemperature(const PostureSet& ps, const CalibrationOptions& opt,
                                   const TemperatureModel& model, Calibration* cal) {
  cal->temperature = model;
  const bool fit = model.source == TemperatureModel::Source::kFitted;
  std::array<SensorParams, kSensors> now;
  for (int n = 0; n < kSensors; ++n) {
    if (opt.lab_temperature) now[n].temp = (*opt.lab_temperature)[n];
  }
  const bool lab = model.source == TemperatureModel::Source::kLab;
  const int rounds = fit ? kMaxTemperatureRounds : lab ? 2 : 1;
  double reach = 0;
  for (const Posture& p : ps) {
    for (const Vec3& r : p.raw) reach = std::max(reach, r.cwiseAbs().maxCoeff());
  }
  const double span = std::max(model.t0_C - model.min_C, model.max_C - model.t0_C);
  const int first_candidate =
      RowOf(opt.method).temperature == TemperatureFit::kCoefficientsOnly ? 2 : 1;
  Result<CoreFit> core = Error("no round");
  for (int r = 0; r < rounds; ++r) {
    const bool candidate = fit ? r >= first_candidate : r + 1 == rounds;
    CalibrationOptions o = opt;
    o.robust = opt.robust && !(fit && r == 0);
    o.covariance = opt.covariance && candidate;
    // The coefficients come from the artificial reference (FitTemperatures), so
    // the joint fit runs in the candidates only.
    if (!candidate) o.method = Method::kArtificial;
    Calibration round = *cal;
    round.method = o.method;
    const PostureSet at_ref = AtReference(ps, now, model.t0_C);
    core = FitMethod(at_ref, o, &round);
    if (!core) return core;
    for (int n = 0; n < kSensors; ++n) round.sensors[n].params.temp = now[n].temp;
    if (fit) {
      const ScopeTimer t(&round.fit.phases.temperature_ms);
      if (Status s = FitTemperatures(ps, at_ref, o, model.t0_C, &*core, &round); !s) {
        return Error(s.error());
      }
    }
    const bool settled = !fit || Settled(now, round, reach, span);
    for (int n = 0; n < kSensors; ++n) now[n] = round.sensors[n].params;
    *cal = std::move(round);
    ++cal->fit.phases.temperature_rounds;
    if (candidate && settled) break;
  }
  cal->method = opt.method;
  return core;
}

Result<std::optional<TemperatureModel>> PlanTemperature(const PostureSet& ps,
                                                        const CalibrationOptions& opt) {
  const auto has = [](const Posture& p) { return HeadTemp(p, 0).has_value(); };
  const size_t with = std::count_if(ps.begin(), ps.end(), has);
  if (with == 0) {
    if (!opt.lab_temperature) return std::optional<TemperatureModel>();
    return Error(
        "a lab temperature model was given, but the postures carry no temperature "
        "(temp_C or s1_temp_C … s4_temp_C)");
  }
  if (with != ps.size()) {
    const Posture& p = *std::find_if_not(ps.begin(), ps.end(), has);
    return Error("posture " + std::to_string(p.id) +
                 " has no temperature while others have one: give every posture "
                 "temp_C (or s1_temp_C … s4_temp_C), or none");
  }
  const HeadRange h = RangeOfHeads(ps);
  TemperatureModel m;
  m.min_C = h.min_C;
  m.max_C = h.max_C;
  const double span = h.narrowest_span_C;
  // T₀: the postures' mean temperature (to 0.1 °C), which decorrelates the
  // coefficients from the scale factors and biases.
  m.t0_C = std::round(h.mean_C * 10) / 10;
  const bool can = RowOf(opt.method).temperature != TemperatureFit::kNone;
  if (can && span >= opt.gates.min_temperature_span_C) {
    m.source = TemperatureModel::Source::kFitted;
    return std::optional<TemperatureModel>(m);
  }
  m.source = opt.lab_temperature ? TemperatureModel::Source::kLab
                                 : TemperatureModel::Source::kHeldZero;
  const std::string held =
      opt.lab_temperature
          ? "the temperature coefficients were held at the lab model's"
          : Format(
                "the temperature coefficients were held at zero: the calibration "
                "holds near %.1f °C only",
                m.t0_C);
  m.why = can ? Format(
                    "head %.0f spans only %.1f °C over the postures, less than the "
                    "%.1f °C (min_temperature_span_C) needed to fit its drift; ",
                    double(h.narrowest), span, opt.gates.min_temperature_span_C) +
                    held
              : "method " + std::string(MethodName(opt.method)) +
                    " does not fit temperature coefficients; " + held;
  return std::optional<TemperatureModel>(m);
}

}  // namespace tensorcal::calib
