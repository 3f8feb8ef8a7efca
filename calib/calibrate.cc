// Calibration of the four-sensor cross by the methods of docs/method.md#methods.
#include "calib/calibrate.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numeric>
#include <regex>
#include <set>

#include "calib/linalg.h"
#include "calib/reference.h"
#include "calib/sensor_fit.h"
#include "calib/stopwatch.h"

namespace tensorcal::calib {
namespace {

// Median of ‖e‖ for a 3-D standard Gaussian (the Maxwell distribution): turns the
// median residual norm into a per-component σ.
constexpr double kMaxwellMedian = 1.5381722;
constexpr double kMadToSigma = 1.482602218505602;
// Postures the soft phase of the outlier search looks at, at the most.
constexpr size_t kIrlsSample = 4096;

std::string Format(const char* fmt, double a, double b = 0, double c = 0, double d = 0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, fmt, a, b, c, d);
  return buf;
}

// The data of a posture set laid out per sensor, as the fits take it.
struct Columns {
  std::array<std::vector<Vec3>, kSensors> raw;
  std::vector<Vec3> centre;
  std::vector<double> tmi;
  std::vector<int> ids;
  explicit Columns(const PostureSet& ps) {
    for (auto& r : raw) r.reserve(ps.size());
    centre.reserve(ps.size());
    tmi.reserve(ps.size());
    for (const Posture& p : ps) {
      for (int n = 0; n < kSensors; ++n) raw[n].push_back(p.raw[n]);
      centre.push_back(CentreReading(p));
      tmi.push_back(p.tmi);
      ids.push_back(p.id);
    }
  }
  size_t size() const { return tmi.size(); }
};

std::vector<Vec3> ApplyScalar(const ScalarFit& fit, std::span<const Vec3> raw) {
  std::vector<Vec3> out(raw.size());
  for (size_t k = 0; k < raw.size(); ++k) out[k] = fit.Apply(raw[k]);
  return out;
}

// Robust per-component σ of vector residuals, from their median norm.
double VectorSigma(const std::vector<double>& norms, const std::vector<double>& w) {
  std::vector<double> v;
  for (size_t k = 0; k < norms.size(); ++k) {
    if (w[k] > 0) v.push_back(norms[k]);
  }
  return std::max(detail::Median(v) / kMaxwellMedian, 1e-9);
}

double ScalarSigma(const std::vector<double>& e, const std::vector<double>& w) {
  std::vector<double> v;
  for (size_t k = 0; k < e.size(); ++k) {
    if (w[k] > 0) v.push_back(std::abs(e[k]));
  }
  return std::max(detail::Median(v) * kMadToSigma, 1e-9);
}

// Standardised residuals u_k = the largest of |e0|/σ0 and ‖e_n‖/σ_n over the
// sensors, for a reference (bref; scalar residual when `scalar`) and the weights
// that choose which postures define σ and the affine fits.
std::vector<double> StandardisedResiduals(const Columns& c, const std::vector<Vec3>& bref,
                                          bool scalar, const std::vector<double>& w) {
  const size_t k_n = c.size();
  std::vector<double> u(k_n, 0.0);
  if (scalar) {
    std::vector<double> e0(k_n);
    for (size_t k = 0; k < k_n; ++k) e0[k] = bref[k].norm() - c.tmi[k];
    const double s0 = ScalarSigma(e0, w);
    for (size_t k = 0; k < k_n; ++k) u[k] = std::abs(e0[k]) / s0;
  }
  for (int n = 0; n < kSensors; ++n) {
    const AffineFit a = FitAffine(c.raw[n], bref, w);
    std::vector<double> en(k_n);
    for (size_t k = 0; k < k_n; ++k) en[k] = (a.g * c.raw[n][k] + a.h - bref[k]).norm();
    const double sn = VectorSigma(en, w);
    for (size_t k = 0; k < k_n; ++k) u[k] = std::max(u[k], en[k] / sn);
  }
  return u;
}

// Reference vectors for a weight set: the scalar fit of the centre (artificial) or
// the given vectors (vector method, `fixed_ref`).
struct ReferenceBuilder {
  const Columns& c;
  const std::vector<Vec3>* fixed_ref;
  Result<std::vector<Vec3>> operator()(const std::vector<double>& w) const {
    if (fixed_ref) return *fixed_ref;
    ScalarFitOptions o;
    o.refine = false;
    o.covariance = false;
    Result<ScalarFit> fit = FitScalar(c.centre, c.tmi, w, o);
    if (!fit) return Error(fit.error());
    return ApplyScalar(*fit, c.centre);
  }
};

// Finds outlier postures: Cauchy-weighted IRLS from all postures, then hard
// rejection at `threshold` σ and least-squares refits until the set is stable.
// Returns 0/1 weights.
Result<std::vector<double>> FindOutliers(const Columns& c, const ReferenceBuilder& build,
                                         double threshold) {
  const bool scalar = build.fixed_ref == nullptr;
  // The soft (IRLS) phase only has to get near the robust solution: on large sets
  // it runs on an even subsample, and the hard phase then judges every posture.
  const size_t stride = std::max<size_t>(1, c.size() / kIrlsSample);
  std::vector<double> w(c.size(), 0.0);
  for (size_t k = 0; k < c.size(); k += stride) w[k] = 1.0;
  constexpr double kCauchy = 2.385;  // 95 % efficiency at the Gaussian
  for (int it = 0; it < 4; ++it) {
    Result<std::vector<Vec3>> bref = build(w);
    if (!bref) return Error(bref.error());
    const std::vector<double> u = StandardisedResiduals(c, *bref, scalar, w);
    for (size_t k = 0; k < c.size(); k += stride) {
      const double q = u[k] / kCauchy;
      w[k] = 1.0 / (1.0 + q * q);
    }
  }
  // Hard rejection, starting from the IRLS weights, until the inlier set is stable.
  std::vector<double> mask;
  for (int it = 0; it < 8; ++it) {
    Result<std::vector<Vec3>> bref = build(mask.empty() ? w : mask);
    if (!bref) return Error(bref.error());
    const std::vector<double> u =
        StandardisedResiduals(c, *bref, scalar, mask.empty() ? w : mask);
    std::vector<double> next(c.size());
    for (size_t k = 0; k < c.size(); ++k) next[k] = u[k] > threshold ? 0.0 : 1.0;
    if (next == mask) break;
    mask = std::move(next);
  }
  return mask;
}

ReferenceCalibration ToReference(const ScalarFit& f) {
  // Finite, as Quality::condition (Judge), for calibration.json.
  return {f.params, f.stddev, std::min(f.condition, std::numeric_limits<double>::max())};
}

// Fits the 12 parameters of every sensor against bref.
Status FitAllSensors(const Columns& c, const std::vector<Vec3>& bref,
                     const std::vector<double>& w, const CalibrationOptions& opt,
                     int first_sensor, Calibration* cal, double* max_condition,
                     bool* rank_deficient) {
  VectorFitOptions vo;
  vo.covariance = opt.covariance;
  vo.max_iterations = opt.max_iterations;
  // An undetermined reference can itself turn a sensor's fit left-handed.
  if (*rank_deficient) vo.wiring_max_condition = 0;
  for (int n = first_sensor; n < kSensors; ++n) {
    Result<VectorFit> fit = FitSensor(c.raw[n], bref, w, vo);
    if (!fit) return Error("sensor " + std::to_string(n + 1) + ": " + fit.error());
    cal->sensors[n].params = fit->params;
    cal->sensors[n].stddev = fit->stddev;
    cal->fit.converged = cal->fit.converged && fit->converged;
    *max_condition = std::max(*max_condition, fit->condition);
    *rank_deficient = *rank_deficient || fit->rank_deficient;
  }
  return Status::Ok();
}

// Scalar calibration of each sensor on its own followed by a rotation onto bref.
Status FitScalarThenRotate(const Columns& c, const std::vector<Vec3>& bref,
                           std::span<const double> tmi, bool first_order,
                           Calibration* cal, double* max_condition,
                           bool* rank_deficient) {
  ScalarFitOptions so;
  so.covariance = false;
  for (int n = 0; n < kSensors; ++n) {
    Result<ScalarFit> s = first_order ? FitScalarFirstOrder(c.raw[n], tmi)
                                      : FitScalar(c.raw[n], tmi, {}, so);
    if (!s) return Error("sensor " + std::to_string(n + 1) + ": " + s.error());
    const std::vector<Vec3> ideal = ApplyScalar(*s, c.raw[n]);
    const Mat3 t = FitRotation(ideal, bref, {});
    SensorParams p = s->params;
    const Vec3 a = AttitudeAngles(t);
    p.alpha = a.x();
    p.beta = a.y();
    p.gamma = a.z();
    cal->sensors[n].params = p;
    *max_condition = std::max(*max_condition, s->condition);
    *rank_deficient = *rank_deficient || s->rank_deficient;
  }
  return Status::Ok();
}

void Judge(const Calibration& cal, const QualityGates& g, double coverage,
           const Vec3& least_axis, double condition, bool rank_deficient, Quality* q) {
  q->coverage = coverage;
  // An exactly singular system (a dead head) has an infinite condition number; the
  // largest finite one stands for it, so that calibration.json can hold it.
  q->condition = std::min(condition, std::numeric_limits<double>::max());
  auto fail = [q](std::string why) {
    q->pass = false;
    q->reasons.push_back(std::move(why));
  };
  if (coverage < g.min_coverage) {
    fail(Format("postures do not span the sphere: the field direction hardly varies "
                "along (%.2f, %.2f, %.2f) ",
                least_axis.x(), least_axis.y(), least_axis.z()) +
         Format("(spread %.4f, gate %.4f); a set of rotations about one axis cannot "
                "separate bias from scale along it",
                coverage, g.min_coverage));
  }
  if (rank_deficient || !(condition <= g.max_condition)) {
    fail(Format("the linear systems are ill-conditioned (condition number %.3g, "
                "gate %.3g): the postures do not determine all parameters",
                condition, g.max_condition) +
         (rank_deficient ? "; the undetermined directions were held at an ideal sensor's "
                           "values, so the parameters mean little"
                         : ""));
  }
  if (!cal.fit.converged) fail("the nonlinear fit did not converge");
  for (int n = 0; n < kSensors; ++n) {
    const double e = cal.fit.tmi_rmse_nT[n];
    if (!(e <= g.max_tmi_rmse_nT)) {
      fail(Format("sensor %.0f: TMI RMSE %.3f nT exceeds the gate %.3f nT", n + 1, e,
                  g.max_tmi_rmse_nT));
    }
  }
  for (int j = 0; j < 6; ++j) {
    const double e = cal.fit.tensor_rmse_nT_per_m[j];
    if (!(e <= g.max_tensor_rmse_nT_per_m)) {
      fail(std::string(kTensorNames[j]) +
           Format(" RMSE %.3f nT/m exceeds the gate %.3f nT/m", e,
                  g.max_tensor_rmse_nT_per_m));
    }
  }
  for (const SensorCalibration& s : cal.sensors) {
    const SensorParams& p = s.params;
    const double id = s.id;
    for (double a : {p.theta, p.phi, p.psi}) {
      if (!(std::abs(a) / kDeg <= g.max_nonorthogonality_deg)) {
        fail(
            Format("sensor %.0f: non-orthogonality angle %.3f° is implausible (gate "
                   "±%.1f°)",
                   id, a / kDeg, g.max_nonorthogonality_deg));
        break;
      }
    }
    for (double a : {p.alpha, p.beta, p.gamma}) {
      if (!(std::abs(a) / kDeg <= g.max_misalignment_deg)) {
        fail(
            Format("sensor %.0f: misalignment angle %.3f° is implausible (gate "
                   "±%.1f°)",
                   id, a / kDeg, g.max_misalignment_deg));
        break;
      }
    }
    for (int j = 0; j < 3; ++j) {
      if (!(p.c[j] >= g.min_scale && p.c[j] <= g.max_scale)) {
        fail(Format("sensor %.0f: scale factor %.4f is implausible (gate %.2f..%.2f)", id,
                    p.c[j], g.min_scale, g.max_scale));
        break;
      }
    }
    for (int j = 0; j < 3; ++j) {
      if (!(std::abs(p.i[j]) <= g.max_bias_nT)) {
        fail(Format("sensor %.0f: bias %.1f nT is implausible (gate ±%.0f nT)", id,
                    p.i[j], g.max_bias_nT));
        break;
      }
    }
  }
  const double frac = cal.postures ? double(cal.outliers.size()) / cal.postures : 0.0;
  if (frac > g.max_outlier_fraction) {
    fail(Format("%.0f of %.0f postures (%.1f %%) are outliers (gate %.1f %%)",
                double(cal.outliers.size()), cal.postures, 100 * frac,
                100 * g.max_outlier_fraction));
  }
}

Result<std::vector<Vec3>> VectorReference(const PostureSet& ps,
                                          const CalibrationOptions& opt) {
  std::vector<Vec3> ref;
  ref.reserve(ps.size());
  for (const Posture& p : ps) {
    if (p.ref) {
      ref.push_back(*p.ref);
    } else if (p.attitude && opt.known_field_L) {
      ref.push_back(
          AttitudeMatrix(p.attitude->x(), p.attitude->y(), p.attitude->z()).transpose() *
          *opt.known_field_L);
    } else {
      return Error("method vector needs a vector reference: posture " +
                   std::to_string(p.id) +
                   " has no ref_x/y/z columns (nor platform angles with a known field)");
    }
  }
  return ref;
}

// The joint fit's sensors and site gradient into cal.
void ApplyJoint(const JointFit& fit, Calibration* cal) {
  for (int n = 0; n < kSensors; ++n) {
    SensorCalibration& s = cal->sensors[n];
    s.params = fit.sensors[n];
    s.stddev.reset();
    if (fit.stddev) s.stddev = (*fit.stddev)[n];
    s.noise_nT = fit.noise_nT[n];
  }
  SiteGradient site;
  site.estimated = fit.gradient_estimated;
  site.g_L = fit.gradient_L;
  site.stddev = fit.gradient_sd;
  site.max_correlation = fit.gradient_correlation;
  site.confounded = fit.gradient_confounded;
  site.unmodelled_nT_per_m = fit.unmodelled_gradient_nT_per_m;
  site.unmodelled_z = fit.unmodelled_z;
  site.frame_to_platform_deg = fit.frame_to_platform_deg;
  site.platform_to_output = fit.platform_to_output;
  cal->site = site;
  cal->fit.converged = cal->fit.converged && fit.converged;
  SolvePhases& t = cal->fit.phases;
  t.identify_ms += fit.identify_ms;
  t.lm_ms += fit.lm_ms;
  t.noise_ms += fit.noise_ms;
  t.covariance_ms += fit.covariance_ms;
  t.noise_rounds += fit.solves;
  t.lm_iterations += fit.iterations;
}

// What a method's fit leaves for the temperature rounds and the verdict.
struct CoreFit {
  std::vector<double> w;   // 0/1 per posture: outliers have 0
  std::vector<Vec3> bref;  // the reference (centre) field per posture
  double condition = 0;    // the largest of the linear systems'
  bool rank_deficient = false;
  std::vector<std::string> reasons;  // the fit's own failures, for the verdict
  // joint: the artificial solution it started from, with its reference, so that
  // the verdict on poor postures keeps that solution's reasons too; and whether
  // the joint fit held undetermined parameters or fell back to that solution.
  std::optional<Calibration> artificial;
  std::vector<Vec3> artificial_bref;
  bool joint_degenerate = false;
};

std::string JoinedWith(const std::vector<std::string>& parts, const char* sep) {
  std::string s;
  for (const std::string& p : parts) s += (s.empty() ? "" : sep) + p;
  return s;
}

// The joint fit from the artificial solution in cal; core->bref becomes its
// centre field. Where the postures leave parameters undetermined the joint fit
// holds them; where it cannot fit at all the calibration stays the artificial
// solution. Either way the verdict fails and says which.
void RefineJoint(const PostureSet& ps, const CalibrationOptions& opt, Calibration* cal,
                 CoreFit* core) {
  core->artificial = *cal;
  core->artificial_bref = core->bref;
  JointStart start;
  for (int n = 0; n < kSensors; ++n) start.sensors[n] = cal->sensors[n].params;
  start.field = core->bref;
  JointFitOptions jo = opt.joint;
  jo.baseline_m = opt.baseline_m;
  jo.covariance = opt.covariance;
  jo.max_iterations = opt.max_iterations;
  Result<JointFit> fit = Error("not run");
  {
    const ScopeTimer t(&cal->fit.phases.joint_ms);
    fit = FitJoint(ps, core->w, start, jo);
  }
  if (!fit) {
    core->joint_degenerate = true;
    core->reasons.push_back("the joint fit failed (" + fit.error() +
                            "): the calibration is the artificial method's solution "
                            "it started from");
    return;
  }
  if (!fit->undetermined.empty()) {
    core->joint_degenerate = true;
    core->reasons.push_back(
        "the joint problem is singular: the postures do not determine " +
        JoinedWith(fit->undetermined, "; ") +
        "; the joint fit held them at the artificial method's values, so they mean "
        "little");
  }
  ApplyJoint(*fit, cal);
  core->bref = std::move(fit->field);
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

// The outlier search's weights, unless it cannot work on these postures: on a set
// that does not determine the fit, its misfit looks like outliers, and the search
// may leave fewer postures than the method needs. Then nothing is excluded and
// the verdict says why.
void SearchOutliers(const Columns& c, const ReferenceBuilder& build,
                    const CalibrationOptions& opt, CoreFit* out) {
  Result<std::vector<double>> found = FindOutliers(c, build, opt.outlier_sigma);
  const int need = MinPostures(opt.method);
  const double left =
      found ? std::count_if(found->begin(), found->end(), [](double x) { return x > 0; })
            : 0;
  if (found && left >= need) {
    out->w = std::move(*found);
    return;
  }
  out->reasons.push_back(
      (found ? Format("the outlier search would leave %.0f of %.0f postures, fewer than "
                      "the %.0f the method needs",
                      left, double(c.size()), need)
             : "the outlier search failed (" + found.error() + ")") +
      ": no posture was excluded; the postures do not determine the fit well enough "
      "to tell an outlier from its misfit");
}

// The methods with a reference field per posture (artificial, vector, and joint,
// which starts from artificial): outlier search, the reference, the sensors.
Status FitAgainstReference(const PostureSet& ps, const Columns& c,
                           const CalibrationOptions& opt, Calibration* cal,
                           CoreFit* out) {
  SolvePhases& t = cal->fit.phases;
  std::vector<Vec3> fixed;
  if (opt.method == Method::kVector) {
    Result<std::vector<Vec3>> r = VectorReference(ps, opt);
    if (!r) return Error(r.error());
    fixed = std::move(*r);
  }
  const ReferenceBuilder build{c, opt.method == Method::kVector ? &fixed : nullptr};
  if (opt.robust) {
    const ScopeTimer timer(&t.outliers_ms);
    SearchOutliers(c, build, opt, out);
  }
  if (opt.method == Method::kVector) {
    out->bref = std::move(fixed);
  } else {
    ScalarFitOptions so;
    so.covariance = opt.covariance;
    so.max_iterations = opt.max_iterations;
    Result<ScalarFit> ref = Error("not run");
    {
      const ScopeTimer timer(&t.reference_ms);
      ref = FitScalar(c.centre, c.tmi, out->w, so);
    }
    if (!ref) return Error("artificial reference: " + ref.error());
    cal->reference = ToReference(*ref);
    cal->fit.converged = ref->converged;
    out->condition = ref->condition;
    out->rank_deficient = out->rank_deficient || ref->rank_deficient;
    out->bref = ApplyScalar(*ref, c.centre);
  }
  CalibrationOptions start = opt;
  start.covariance = opt.covariance && opt.method != Method::kJoint;
  Status fitted = Status::Ok();
  {
    const ScopeTimer timer(&t.sensors_ms);
    fitted = FitAllSensors(c, out->bref, out->w, start, 0, cal, &out->condition,
                           &out->rank_deficient);
  }
  if (!fitted) return fitted;
  if (opt.method == Method::kJoint) RefineJoint(ps, opt, cal, out);
  return Status::Ok();
}

// The method's fit of cal's sensors (cal: method, baseline and ids set).
Result<CoreFit> FitMethod(const PostureSet& ps, const CalibrationOptions& opt,
                          Calibration* cal) {
  const Columns c(ps);
  CoreFit out;
  std::vector<double>& w = out.w;
  w.assign(c.size(), 1.0);
  std::vector<Vec3>& bref = out.bref;
  double& condition = out.condition;
  bool& rank_deficient = out.rank_deficient;
  ScalarFitOptions so;
  so.covariance = opt.covariance;
  so.max_iterations = opt.max_iterations;

  switch (opt.method) {
    case Method::kArtificial:
    case Method::kJoint:
    case Method::kVector:
      if (Status s = FitAgainstReference(ps, c, opt, cal, &out); !s) {
        return Error(s.error());
      }
      break;
    case Method::kTwoStep: {
      // Yin et al.: everything scalar against the constant mean TMI.
      const double mean_f = std::accumulate(c.tmi.begin(), c.tmi.end(), 0.0) / c.size();
      const std::vector<double> constant(c.size(), mean_f);
      so.covariance = false;
      Result<ScalarFit> ref = FitScalar(c.centre, constant, {}, so);
      if (!ref) return Error("two-step reference: " + ref.error());
      cal->reference = ToReference(*ref);
      condition = ref->condition;
      rank_deficient = ref->rank_deficient;
      bref = ApplyScalar(*ref, c.centre);
      if (Status s = FitScalarThenRotate(c, bref, constant, false, cal, &condition,
                                         &rank_deficient);
          !s) {
        return Error(s.error());
      }
      break;
    }
    case Method::kFirstOrder: {
      so.covariance = false;
      Result<ScalarFit> ref = FitScalar(c.centre, c.tmi, {}, so);
      if (!ref) return Error("first-order reference: " + ref.error());
      cal->reference = ToReference(*ref);
      condition = ref->condition;
      rank_deficient = ref->rank_deficient;
      bref = ApplyScalar(*ref, c.centre);
      if (Status s =
              FitScalarThenRotate(c, bref, c.tmi, true, cal, &condition, &rank_deficient);
          !s) {
        return Error(s.error());
      }
      break;
    }
    case Method::kSingleSensor: {
      // Pang et al.: sensor 1's scalar-calibrated output is the vector reference.
      Result<ScalarFit> s1 = FitScalar(c.raw[0], c.tmi, {}, so);
      if (!s1) return Error("sensor 1 (reference): " + s1.error());
      cal->sensors[0].params = s1->params;
      if (s1->stddev) {
        std::array<double, kSensorParams> sd{};
        std::copy(s1->stddev->begin(), s1->stddev->end(), sd.begin());
        cal->sensors[0].stddev = sd;
      }
      condition = s1->condition;
      rank_deficient = s1->rank_deficient;
      bref = ApplyScalar(*s1, c.raw[0]);
      if (Status s = FitAllSensors(c, bref, w, opt, 1, cal, &condition, &rank_deficient);
          !s) {
        return Error(s.error());
      }
      break;
    }
  }

  return out;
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

// The verdict: JudgeFit's, the fit's own reasons, and, for the joint method on
// postures that do not determine the fit, the reasons of the artificial solution
// it started from, so that falling back or holding parameters hides none of them.
void Finish(const PostureSet& ps, const CalibrationOptions& opt, const CoreFit& core,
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

// Decides from the postures' temperatures whether there is a temperature model
// and whether its coefficients are fitted; nullopt: none, the error model of
// docs/spec.md#the-sensor-error-model exactly.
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
  TemperatureModel m;
  m.min_C = m.max_C = *HeadTemp(ps[0], 0);
  double sum = 0, span = std::numeric_limits<double>::infinity();
  int narrow = 1;
  for (int n = 0; n < kSensors; ++n) {
    double lo = *HeadTemp(ps[0], n), hi = lo;
    for (const Posture& p : ps) {
      const double t = *HeadTemp(p, n);
      lo = std::min(lo, t);
      hi = std::max(hi, t);
      sum += t;
    }
    m.min_C = std::min(m.min_C, lo);
    m.max_C = std::max(m.max_C, hi);
    if (hi - lo < span) {
      span = hi - lo;
      narrow = n + 1;
    }
  }
  // T₀: the postures' mean temperature (to 0.1 °C), which decorrelates the
  // coefficients from the scale factors and biases.
  m.t0_C = std::round(sum / (kSensors * double(ps.size())) * 10) / 10;
  const bool can = opt.method == Method::kArtificial || opt.method == Method::kJoint;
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
                    narrow, span, opt.gates.min_temperature_span_C) +
                    held
              : "method " + std::string(MethodName(opt.method)) +
                    " does not fit temperature coefficients; " + held;
  return std::optional<TemperatureModel>(m);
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
  const bool joint = cal->method == Method::kJoint;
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
  Result<CoreFit> core = Error("no round");
  for (int r = 0; r < rounds; ++r) {
    const bool candidate =
        fit ? r >= (opt.method == Method::kJoint ? 2 : 1) : r + 1 == rounds;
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

}  // namespace

std::string_view MethodName(Method m) {
  switch (m) {
    case Method::kArtificial:
      return "artificial";
    case Method::kVector:
      return "vector";
    case Method::kTwoStep:
      return "two-step";
    case Method::kFirstOrder:
      return "first-order";
    case Method::kSingleSensor:
      return "single-sensor";
    case Method::kJoint:
      return "joint";
  }
  return "?";
}

std::optional<Method> ParseMethod(std::string_view name) {
  for (Method m : kAllMethods) {
    if (MethodName(m) == name) return m;
  }
  return std::nullopt;
}

// Joint: never worse than the paper's method in the tests (tests/joint_test.cc,
// tests/generalization_test.cc) and at the oracle where the paper's assumptions
// break (docs/accuracy.md); artificial stays available as the paper's method.
Method DefaultMethod() { return Method::kJoint; }

int MinPostures(Method m) { return m == Method::kVector ? 5 : 10; }

bool CalibrationOptions::IsValid(std::string* error) const {
  if (!(baseline_m > 0)) {
    *error = "baseline_m must be > 0";
    return false;
  }
  if (!(outlier_sigma > 2)) {
    *error = "outlier_sigma must be > 2";
    return false;
  }
  if (max_iterations < 0) {
    *error = "max_iterations must be ≥ 0";
    return false;
  }
  if (!joint.IsValid(error)) return false;
  return gates.IsValid(error);
}

bool QualityGates::IsValid(std::string* error) const {
  auto bad = [error](const char* field) {
    *error = std::string("quality gate ") + field + " must be positive";
    return false;
  };
  if (!(max_tmi_rmse_nT > 0)) return bad("max_tmi_rmse_nT");
  if (!(max_tensor_rmse_nT_per_m > 0)) return bad("max_tensor_rmse_nT_per_m");
  if (!(min_coverage >= 0)) return bad("min_coverage");
  if (!(max_condition > 1)) return bad("max_condition");
  if (!(min_scale > 0 && max_scale > min_scale)) {
    *error = "quality gates need 0 < min_scale < max_scale";
    return false;
  }
  if (!(max_bias_nT > 0)) return bad("max_bias_nT");
  if (!(max_outlier_fraction >= 0 && max_outlier_fraction <= 1)) {
    *error = "quality gate max_outlier_fraction must be within 0..1";
    return false;
  }
  if (!(max_gradient_sd_nT_per_m > 0)) return bad("max_gradient_sd_nT_per_m");
  if (!(max_gradient_correlation > 0 && max_gradient_correlation <= 1)) {
    *error = "quality gate max_gradient_correlation must be within 0..1";
    return false;
  }
  if (!(gradient_warning_fraction > 0)) return bad("gradient_warning_fraction");
  if (!(min_temperature_span_C >= 0)) {
    *error = "quality gate min_temperature_span_C must be ≥ 0";
    return false;
  }
  return true;
}

double Coverage(std::span<const Vec3> field, Vec3* least_axis) {
  if (field.size() < 2) {
    *least_axis = Vec3::UnitZ();
    return 0;
  }
  Vec3 mean = Vec3::Zero();
  Mat3 s = Mat3::Zero();
  for (const Vec3& b : field) {
    const Vec3 u = b.normalized();
    mean += u;
    s += u * u.transpose();
  }
  mean /= double(field.size());
  s = s / double(field.size()) - mean * mean.transpose();
  const Eigen::SelfAdjointEigenSolver<Mat3> es(s);
  *least_axis = es.eigenvectors().col(0);
  if (least_axis->cwiseAbs().maxCoeff() == std::abs(least_axis->minCoeff())) {
    *least_axis = -*least_axis;  // print the axis with its largest entry positive
  }
  return std::max(0.0, es.eigenvalues()(0));
}

Corrector::Corrector(const std::array<SensorParams, kSensors>& s) {
  for (int n = 0; n < kSensors; ++n) {
    g_[n] = CalibrationMatrix(s[n]);
    i_[n] = s[n].i;
  }
}

Corrector::Corrector(const Calibration& cal) {
  for (int n = 0; n < kSensors; ++n) {
    const SensorParams& p = cal.sensors[n].params;
    g_[n] = CalibrationMatrix(p);
    i_[n] = p.i;
    kc_[n] = p.temp.scale_per_C;
    ki_[n] = p.temp.bias_nT_per_C;
  }
  if (cal.temperature) {
    temperature_ = true;
    t0_C_ = cal.temperature->t0_C;
  }
}

TemperatureErrorModel::TemperatureErrorModel(const Calibration& cal) {
  if (!cal.temperature) return;
  const TemperatureModel& m = *cal.temperature;
  has_model_ = true;
  t0_C_ = m.t0_C;
  min_C_ = m.min_C;
  max_C_ = m.max_C;
  has_prediction_ = m.source == TemperatureModel::Source::kFitted;
  for (int n = 0; n < kSensors; ++n) {
    const SensorCalibration& s = cal.sensors[n];
    if (!s.temp_stddev) {
      has_prediction_ = false;
      continue;
    }
    for (int a = 0; a < 3; ++a) {
      auto var = [&](int j) {
        const double common = m.common_stddev ? (*m.common_stddev)[j] : 0.0;
        return (*s.temp_stddev)[j] * (*s.temp_stddev)[j] + common * common;
      };
      bias2_[n] += var(3 + a) / (3 * s.params.c[a] * s.params.c[a]);
      scale2_[n] += var(a) / 5;
    }
  }
}

double TemperatureErrorModel::Predicted(int n, double temp_C, double field_nT) const {
  if (!has_prediction_) return 0;
  const double dt = temp_C - t0_C_;
  return std::abs(dt) * std::sqrt(bias2_[n] + field_nT * field_nT * scale2_[n]);
}

TemperatureErrorModel::Assessment TemperatureErrorModel::Assess(
    const std::array<double, kSensors>& temp_C, double field_nT,
    const Limits& limits) const {
  Assessment a;
  if (!has_model_) return a;
  if (has_prediction_) a.predicted_error_nT = 0.0;
  for (int n = 0; n < kSensors; ++n) {
    const double t = temp_C[n];
    const bool beyond = t < min_C_ || t > max_C_;
    if (!has_prediction_) {
      a.out_of_range =
          a.out_of_range || t < min_C_ - limits.margin_C || t > max_C_ + limits.margin_C;
      continue;
    }
    const double e = Predicted(n, t, field_nT);
    a.predicted_error_nT = std::max(*a.predicted_error_nT, e);
    a.out_of_range = a.out_of_range || (beyond && e > limits.max_predicted_error_nT);
  }
  return a;
}

Result<Calibration> Calibrate(const PostureSet& ps, const CalibrationOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  std::string why;
  if (!opt.IsValid(&why)) return Error("invalid calibration options: " + why);
  const int need = MinPostures(opt.method);
  if (static_cast<int>(ps.size()) < need) {
    return Error("method " + std::string(MethodName(opt.method)) + " needs at least " +
                 std::to_string(need) + " postures, got " + std::to_string(ps.size()));
  }
  Result<std::optional<TemperatureModel>> model = PlanTemperature(ps, opt);
  if (!model) return Error(model.error());
  Calibration cal;
  cal.method = opt.method;
  cal.baseline_m = opt.baseline_m;
  cal.postures = static_cast<int>(ps.size());
  for (int n = 0; n < kSensors; ++n) cal.sensors[n].id = n + 1;
  Result<CoreFit> core =
      *model ? FitWithTemperature(ps, opt, **model, &cal) : FitMethod(ps, opt, &cal);
  if (!core) return Error(core.error());
  {
    const ScopeTimer t(&cal.fit.phases.verdict_ms);
    Finish(ps, opt, *core, &cal);
  }
  cal.fit.solve_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
          .count();
  return cal;
}

}  // namespace tensorcal::calib
