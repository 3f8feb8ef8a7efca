// The outlier search (calib/outliers.h).
#include "calib/outliers.h"

#include <algorithm>
#include <cmath>

#include "calib/linalg.h"
#include "calib/sensor_fit.h"

namespace tensorcal::calib {
namespace {

// Median of ‖e‖ for a 3-D standard Gaussian (the Maxwell distribution): turns the
// median residual norm into a per-component σ.
constexpr double kMaxwellMedian = 1.5381722;
constexpr double kMadToSigma = 1.482602218505602;
// Postures the soft phase of the outlier search looks at, at the most.
constexpr size_t kIrlsSample = 4096;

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

}  // namespace

Result<std::vector<Vec3>> ReferenceBuilder::operator()(
    const std::vector<double>& w) const {
  if (fixed_ref) return *fixed_ref;
  ScalarFitOptions o;
  o.refine = false;
  o.covariance = false;
  Result<ScalarFit> fit = FitScalar(c.centre, c.tmi, w, o);
  if (!fit) return Error(fit.error());
  return ApplyScalar(*fit, c.centre);
}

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
      (found ? detail::Format(
                   "the outlier search would leave %.0f of %.0f postures, fewer than "
                   "the %.0f the method needs",
                   left, double(c.size()), need)
             : "the outlier search failed (" + found.error() + ")") +
      ": no posture was excluded; the postures do not determine the fit well enough "
      "to tell an outlier from its misfit");
}

}  // namespace tensorcal::calib
