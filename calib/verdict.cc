// The verdict on a calibration (calib/verdict.h).
#include "calib/verdict.h"

#include <Eigen/SVD>
#include <cmath>
#include <limits>
#include <regex>
#include <set>

#include "calib/linalg.h"
#include "calib/sensor_fit.h"

namespace tensorcal::calib {
namespace {

using detail::Format;

// Fails q with a reason.
void Fail(Quality* q, std::string why) {
  q->pass = false;
  q->reasons.push_back(std::move(why));
}

// Whether the postures determine the parameters: coverage, conditioning, convergence.
void JudgeDetermination(const Calibration& cal, const QualityGates& g, double coverage,
                        const Vec3& least_axis, double condition, bool rank_deficient,
                        Quality* q) {
  if (coverage < g.min_coverage) {
    Fail(q, Format("postures do not span the sphere: the field direction hardly varies "
                   "along (%.2f, %.2f, %.2f) ",
                   least_axis.x(), least_axis.y(), least_axis.z()) +
                Format("(spread %.4f, gate %.4f); a set of rotations about one axis "
                       "cannot separate bias from scale along it",
                       coverage, g.min_coverage));
  }
  if (rank_deficient || !(condition <= g.max_condition)) {
    Fail(q, Format("the linear systems are ill-conditioned (condition number %.3g, "
                   "gate %.3g): the postures do not determine all parameters",
                   condition, g.max_condition) +
                (rank_deficient
                     ? "; the undetermined directions were held at an ideal sensor's "
                       "values, so the parameters mean little"
                     : ""));
  }
  if (!cal.fit.converged) Fail(q, "the nonlinear fit did not converge");
}

// The TMI and tensor RMSEs against their gates.
void JudgeRmse(const Calibration& cal, const QualityGates& g, Quality* q) {
  for (int n = 0; n < kSensors; ++n) {
    const double e = cal.fit.tmi_rmse_nT[n];
    if (!(e <= g.max_tmi_rmse_nT)) {
      Fail(q, Format("sensor %.0f: TMI RMSE %.3f nT exceeds the gate %.3f nT", n + 1, e,
                     g.max_tmi_rmse_nT));
    }
  }
  for (int j = 0; j < 6; ++j) {
    const double e = cal.fit.tensor_rmse_nT_per_m[j];
    if (!(e <= g.max_tensor_rmse_nT_per_m)) {
      Fail(q, std::string(kTensorNames[j]) +
                  Format(" RMSE %.3f nT/m exceeds the gate %.3f nT/m", e,
                         g.max_tensor_rmse_nT_per_m));
    }
  }
}

// Whether one sensor's parameters are plausible: one reason per kind at the most.
void JudgeParameters(const SensorCalibration& s, const QualityGates& g, Quality* q) {
  const SensorParams& p = s.params;
  const double id = s.id;
  for (double a : {p.theta, p.phi, p.psi}) {
    if (!(std::abs(a) / kDeg <= g.max_nonorthogonality_deg)) {
      Fail(q, Format("sensor %.0f: non-orthogonality angle %.3f° is implausible (gate "
                     "±%.1f°)",
                     id, a / kDeg, g.max_nonorthogonality_deg));
      break;
    }
  }
  for (double a : {p.alpha, p.beta, p.gamma}) {
    if (!(std::abs(a) / kDeg <= g.max_misalignment_deg)) {
      Fail(q, Format("sensor %.0f: misalignment angle %.3f° is implausible (gate "
                     "±%.1f°)",
                     id, a / kDeg, g.max_misalignment_deg));
      break;
    }
  }
  for (int j = 0; j < 3; ++j) {
    if (!(p.c[j] >= g.min_scale && p.c[j] <= g.max_scale)) {
      Fail(q, Format("sensor %.0f: scale factor %.4f is implausible (gate %.2f..%.2f)",
                     id, p.c[j], g.min_scale, g.max_scale));
      break;
    }
  }
  for (int j = 0; j < 3; ++j) {
    if (!(std::abs(p.i[j]) <= g.max_bias_nT)) {
      Fail(q, Format("sensor %.0f: bias %.1f nT is implausible (gate ±%.0f nT)", id,
                     p.i[j], g.max_bias_nT));
      break;
    }
  }
}

void Judge(const Calibration& cal, const QualityGates& g, double coverage,
           const Vec3& least_axis, double condition, bool rank_deficient, Quality* q) {
  q->coverage = coverage;
  // An exactly singular system (a dead head) has an infinite condition number; the
  // largest finite one stands for it, so that calibration.json can hold it.
  q->condition = std::min(condition, std::numeric_limits<double>::max());
  JudgeDetermination(cal, g, coverage, least_axis, condition, rank_deficient, q);
  JudgeRmse(cal, g, q);
  for (const SensorCalibration& s : cal.sensors) JudgeParameters(s, g, q);
  const double frac = cal.postures ? double(cal.outliers.size()) / cal.postures : 0.0;
  if (frac > g.max_outlier_fraction) {
    Fail(q, Format("%.0f of %.0f postures (%.1f %%) are outliers (gate %.1f %%)",
                   double(cal.outliers.size()), cal.postures, 100 * frac,
                   100 * g.max_outlier_fraction));
  }
}

// The gradient gates of the joint method: identifiability fails, size warns.
void JudgeSite(const Calibration& cal, const CalibrationOptions& opt, Quality* q) {
  const SiteGradient& s = *cal.site;
  const QualityGates& g = opt.gates;
  if (!s.estimated) {
    q->warnings.push_back(
        "no platform angles: the site gradient was held at zero (a uniform field "
        "assumed)");
    if (s.unmodelled_z > 4) {
      q->warnings.push_back(
          Format("the residuals of opposite sensors show an unmodelled gradient of "
                 "about %.1f nT/m (%.0f standard errors): record the platform angles so "
                 "that it can be fitted",
                 s.unmodelled_nT_per_m, s.unmodelled_z));
    }
    return;
  }
  if (s.stddev) {
    const double worst = s.stddev->maxCoeff();
    if (!(worst <= g.max_gradient_sd_nT_per_m) ||
        !(s.max_correlation <= g.max_gradient_correlation)) {
      q->pass = false;
      q->reasons.push_back(
          Format("the postures do not identify the site gradient (largest σ %.2f nT/m, "
                 "gate %.2f; correlation %.3f, gate %.3f, ",
                 worst, g.max_gradient_sd_nT_per_m, s.max_correlation,
                 g.max_gradient_correlation) +
          s.confounded +
          "): tilt the platform in roll and pitch; rotations mostly about yaw confound "
          "the vertical gradient with the z axes' bias, scale and non-orthogonality");
    }
  }
  std::vector<double> noise;
  for (const SensorCalibration& sc : cal.sensors)
    noise.push_back(sc.noise_nT.value_or(0));
  const double median = detail::Median(noise);
  const double effect = s.g_L.jacobiSvd().singularValues()(0) * cal.baseline_m / 2;
  if (effect > g.gradient_warning_fraction * median) {
    q->warnings.push_back(Format(
        "site gradient of %.1f nT/m: %.1f nT across half the baseline, %.1f× the "
        "sensors' median noise; the paper's method (artificial), which assumes a "
        "uniform field, would have been biased",
        s.g_L.jacobiSvd().singularValues()(0), effect, effect / std::max(median, 1e-9)));
  }
}

// Outliers, the RMSEs on the postures used, coverage and the verdict of cal, whose
// reference field is bref.
void JudgeFit(const PostureSet& ps, const CalibrationOptions& opt, const CoreFit& core,
              const std::vector<Vec3>& bref, Calibration* out) {
  const std::vector<double>& w = core.w;
  Calibration& cal = *out;
  for (size_t k = 0; k < ps.size(); ++k) {
    if (w[k] <= 0) cal.outliers.push_back(ps[k].id);
  }
  const Corrector correct(cal);
  RmseAccumulator acc(opt.baseline_m);
  std::vector<Vec3> field;
  field.reserve(ps.size());
  for (size_t k = 0; k < ps.size(); ++k) {
    if (w[k] <= 0) continue;
    PostureVectors b = correct(ps[k]);
    // With a modelled site gradient, the RMSEs are those of the residual from it:
    // the sensors legitimately differ from the centre's TMI and from each other.
    if (cal.site && cal.site->estimated && ps[k].attitude) {
      const Mat3 r =
          AttitudeMatrix(ps[k].attitude->x(), ps[k].attitude->y(), ps[k].attitude->z());
      for (int n = 0; n < kSensors; ++n) b[n] -= cal.site->AtSensor(n, r, opt.baseline_m);
    }
    acc.Add(b, ps[k].tmi);
    field.push_back(bref[k]);
  }
  cal.fit.tmi_rmse_nT = acc.Tmi();
  cal.fit.tensor_rmse_nT_per_m = acc.Tensor();

  Vec3 least_axis;
  const double coverage = Coverage(field, &least_axis);
  Judge(cal, opt.gates, coverage, least_axis, core.condition, core.rank_deficient,
        &cal.quality);
  const std::array<double, kSensors> spread = OutputSpreadRatio(ps, w);
  for (int n = 0; n < kSensors; ++n) {
    if (!(spread[n] < kDeadOutputRatio)) continue;
    cal.quality.pass = false;
    cal.quality.reasons.push_back(
        Format("sensor %.0f: its output hardly changes over the postures (along its "
               "least-varying axis %.2g of the liveliest sensor's spread): a dead or "
               "stuck head or axis, whose parameters no posture set can determine",
               n + 1, spread[n]));
  }
  if (cal.site) JudgeSite(cal, opt, &cal.quality);
}

// A reason with its measured values (numbers with a decimal point or an exponent)
// taken out: two solutions failing the same gate of the same sensor give the
// same key.
std::string GateKey(const std::string& reason) {
  static const std::regex kValue(
      R"([-+]?[0-9]+\.[0-9]+(e[-+]?[0-9]+)?|[-+]?[0-9]+e[-+]?[0-9]+)");
  return std::regex_replace(reason, kValue, "#");
}

}  // namespace

void GiveVerdict(const PostureSet& ps, const CalibrationOptions& opt, const CoreFit& core,
                 Calibration* out) {
  JudgeFit(ps, opt, core, core.bref, out);
  Quality& q = out->quality;
  auto fail = [&q](std::string why) {
    q.pass = false;
    q.reasons.push_back(std::move(why));
  };
  for (const std::string& r : core.reasons) fail(r);
  if (out->temperature && out->temperature->source != TemperatureModel::Source::kFitted) {
    q.warnings.push_back(out->temperature->why);
  }
  const bool poor = core.joint_degenerate || core.rank_deficient ||
                    !(core.condition <= opt.gates.max_condition) ||
                    q.coverage < opt.gates.min_coverage;
  if (!core.artificial || !poor) return;
  Calibration start = *core.artificial;
  JudgeFit(ps, opt, core, core.artificial_bref, &start);
  std::set<std::string> given;
  for (const std::string& r : q.reasons) given.insert(GateKey(r));
  for (const std::string& r : start.quality.reasons) {
    if (!given.count(GateKey(r))) {
      fail("the artificial method's solution (the joint fit's start): " + r);
    }
  }
}

}  // namespace tensorcal::calib
