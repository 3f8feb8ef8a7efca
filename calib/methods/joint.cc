// The joint method: the joint maximum-likelihood fit of calib/joint.h (the 48
// parameters, the site gradient, each sensor's noise), started from the
// artificial method's solution.
#include "calib/methods/methods.h"
#include "calib/stopwatch.h"

namespace tensorcal::calib::methods {
namespace {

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

}  // namespace

Status Joint(const MethodInput& in, Calibration* cal, CoreFit* out) {
  if (Status s = FitAgainstReference(in, nullptr, false, cal, out); !s) return s;
  RefineJoint(in.postures, in.opt, cal, out);
  return Status::Ok();
}

}  // namespace tensorcal::calib::methods
