// The temperature fits (see temperature.h).
//
// Both fits are small dense least-squares problems over many postures, solved by
// the LM of dense_lm.h from normal equations formed in one pass. The vector fit's
// residual e = G·u − t, u = (r − i − k_i·dT) ⊘ (1 + k_c·dT), is linear in G, and
// its Jacobian in (i, k_i, k_c) is −G·diag(λ) with λ = (1, dT, u·dT) ⊘ (1 + k_c·dT)
// per axis: JᵀJ is made of the moments Σu·uᵀ, Σu·λᵀ and Σλ·λᵀ (about 120 flops a
// posture) with G's products applied once, in place of 54 Jacobian entries and
// their 171 products per posture. The scalar fit's rows are 15 numbers a posture.
#include "calib/temperature.h"

#include <ceres/jet.h>

#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "calib/dense_lm.h"
#include "calib/residuals.h"

namespace tensorcal::calib {
namespace {

constexpr int kTempParams = kSensorParams + 6;
constexpr double kPpm = 1e-6;
// The 18 parameters: SensorParams::ToArray order, then k_c x, y, z in ppm/°C (so
// that every column of the Jacobian has a similar size) and k_i x, y, z in nT/°C.
constexpr int kScale = kSensorParams, kBias = kSensorParams + 3;

// The postures with weight > 0 (weights empty: all), gathered: the readings, their
// dT and what they are fitted to (the reference vectors, or the TMI).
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

using Mat99 = Eigen::Matrix<double, 9, 9>;
using Mat39 = Eigen::Matrix<double, 3, 9>;
using Vec9 = Eigen::Matrix<double, 9, 1>;

// G = T·M of the parameters, and ∂G (row-major entries) / ∂(the 12 parameters).
void MatrixAndJacobian(const Eigen::VectorXd& p, Mat3* g,
                       Eigen::Matrix<double, 9, kSensorParams>* dg) {
  using J = ceres::Jet<double, kSensorParams>;
  J pj[kSensorParams], gj[9];
  for (int j = 0; j < kSensorParams; ++j) pj[j] = J(p(j), j);
  CalibrationMatrixT(pj, gj);
  for (int e = 0; e < 9; ++e) {
    (*g)(e / 3, e % 3) = gj[e].a;
    dg->row(e) = gj[e].v.transpose();
  }
}

// The vector fit's moments over the postures at p (file comment): the λ columns
// are ordered (i, k_i, k_c) by axis, 3·q + a.
struct VectorMoments {
  Mat3 uu = Mat3::Zero();    // Σ u·uᵀ
  Mat39 ul = Mat39::Zero();  // Σ u·λᵀ
  Mat99 ll = Mat99::Zero();  // Σ λ·λᵀ
  Mat3 eu = Mat3::Zero();    // Σ e·uᵀ
  Vec9 lg = Vec9::Zero();    // Σ λ ∘ (Gᵀe) by axis
  double cost = 0;
};

bool Moments(const Used<Vec3>& d, const Eigen::VectorXd& p, const Mat3& g,
             VectorMoments* m) {
  for (size_t k = 0; k < d.raw.size(); ++k) {
    const double dt = d.dt[k];
    Vec3 u;
    Vec9 l;
    for (int a = 0; a < 3; ++a) {
      const double inv = 1 / (1 + p(kScale + a) * kPpm * dt);
      u(a) = (d.raw[k](a) - p(6 + a) - p(kBias + a) * dt) * inv;
      l(a) = inv;
      l(3 + a) = dt * inv;
      l(6 + a) = u(a) * kPpm * dt * inv;
    }
    const Vec3 e = g * u - d.to[k];
    const Vec3 gte = g.transpose() * e;
    m->uu.noalias() += u * u.transpose();
    m->ul.noalias() += u * l.transpose();
    m->ll.noalias() += l * l.transpose();
    m->eu.noalias() += e * u.transpose();
    for (int q = 0; q < 3; ++q)
      m->lg.segment<3>(3 * q) += l.segment<3>(3 * q).cwiseProduct(gte);
    m->cost += 0.5 * e.squaredNorm();
  }
  return std::isfinite(m->cost);
}

// The normal equations in the 18 parameters from the moments: first in (G
// row-major, i, k_i, k_c), then through ∂G/∂(12 parameters).
void VectorNormalEquations(const VectorMoments& m, const Mat3& g,
                           const Eigen::Matrix<double, 9, kSensorParams>& dg,
                           detail::NormalEquations* ne) {
  Eigen::Matrix<double, 18, 18> h = Eigen::Matrix<double, 18, 18>::Zero();
  Eigen::Matrix<double, 18, 1> gr;
  const Mat3 gtg = g.transpose() * g;
  for (int i = 0; i < 3; ++i) {
    h.block<3, 3>(3 * i, 3 * i) = m.uu;
    for (int j = 0; j < 3; ++j) {
      gr(3 * i + j) = m.eu(i, j);
      for (int c = 0; c < 9; ++c) h(3 * i + j, 9 + c) = -g(i, c % 3) * m.ul(j, c);
    }
  }
  for (int c = 0; c < 9; ++c) {
    gr(9 + c) = -m.lg(c);
    for (int c2 = 0; c2 < 9; ++c2) h(9 + c, 9 + c2) = gtg(c % 3, c2 % 3) * m.ll(c, c2);
  }
  h.block<9, 9>(9, 0) = h.block<9, 9>(0, 9).transpose();
  // (G, i, k_i, k_c) ↦ the parameters' order: G through dg, the rest by index.
  Eigen::Matrix<double, 18, kTempParams> t =
      Eigen::Matrix<double, 18, kTempParams>::Zero();
  t.topLeftCorner<9, kSensorParams>() = dg;
  for (int a = 0; a < 3; ++a) {
    t(9 + a, 6 + a) = 1;
    t(12 + a, kBias + a) = 1;
    t(15 + a, kScale + a) = 1;
  }
  ne->h = t.transpose() * h * t;
  ne->g = t.transpose() * gr;
  ne->cost = m.cost;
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
  Eigen::VectorXd p(kTempParams);
  const std::array<double, kSensorParams> p12 = start.ToArray();
  for (int j = 0; j < kSensorParams; ++j) p(j) = p12[j];
  for (int a = 0; a < 3; ++a) {
    p(kScale + a) = start.temp.scale_per_C[a] / kPpm;
    p(kBias + a) = start.temp.bias_nT_per_C[a];
  }
  const int rows = static_cast<int>(3 * u.raw.size());
  const detail::NormalEquationsFn f = [&u, rows](const Eigen::VectorXd& x,
                                                 detail::NormalEquations* ne) {
    Mat3 g;
    Eigen::Matrix<double, 9, kSensorParams> dg;
    MatrixAndJacobian(x, &g, &dg);
    VectorMoments m;
    if (!Moments(u, x, g, &m)) return false;
    VectorNormalEquations(m, g, dg, ne);
    ne->residuals = rows;
    return true;
  };
  const detail::DenseLmResult r = detail::SolveDenseLm(f, p, options.max_iterations);
  if (r.at_x.residuals == 0) return Error("temperature fit: the start is not finite");
  TemperatureSensorFit fit;
  fit.converged = r.converged;
  fit.params = SensorParams::FromArray(r.x.data());
  for (int a = 0; a < 3; ++a) {
    fit.params.temp.scale_per_C[a] = r.x(kScale + a) * kPpm;
    fit.params.temp.bias_nT_per_C[a] = r.x(kBias + a);
  }
  if (!options.covariance) return fit;
  const std::optional<Eigen::MatrixXd> cov = detail::DenseCovariance(r.at_x);
  if (!cov) return fit;
  auto sd = [&cov](int j) { return std::sqrt(std::max(0.0, (*cov)(j, j))); };
  std::array<double, kSensorParams> s12;
  for (int j = 0; j < kSensorParams; ++j) s12[j] = sd(j);
  std::array<double, 6> s6;
  for (int a = 0; a < 3; ++a) {
    s6[a] = sd(kScale + a) * kPpm;
    s6[3 + a] = sd(kBias + a);
  }
  fit.stddev = s12;
  fit.temp_stddev = s6;
  return fit;
}

namespace {

// The scalar fit's 15 parameters: Mo's upper triangle (00 01 02 11 12 22), io,
// then k_c x, y, z (ppm/°C) and k_i x, y, z (nT/°C) of the centre.
constexpr int kRefParams = 15, kRefScale = 9, kRefBias = 12;

// Its normal equations at q: the residual ‖Mo·u‖ − F and its row of 15 per posture.
bool ScalarNormalEquations(const Used<double>& d, const Eigen::VectorXd& q,
                           detail::NormalEquations* ne) {
  Mat3 mo;
  mo << q(0), q(1), q(2), 0, q(3), q(4), 0, 0, q(5);
  Eigen::Matrix<double, kRefParams, kRefParams> h;
  Eigen::Matrix<double, kRefParams, 1> g = Eigen::Matrix<double, kRefParams, 1>::Zero();
  h.setZero();
  ne->cost = 0;
  Eigen::Matrix<double, kRefParams, 1> row;
  for (size_t k = 0; k < d.raw.size(); ++k) {
    const double dt = d.dt[k];
    Vec3 u, inv;
    for (int a = 0; a < 3; ++a) {
      inv(a) = 1 / (1 + q(kRefScale + a) * kPpm * dt);
      u(a) = (d.raw[k](a) - q(6 + a) - q(kRefBias + a) * dt) * inv(a);
    }
    const Vec3 v = mo * u;
    const double norm = v.norm(), e = norm - d.to[k];
    const Vec3 nh = v / norm, nm = mo.transpose() * nh;
    row << nh(0) * u(0), nh(0) * u(1), nh(0) * u(2), nh(1) * u(1), nh(1) * u(2),
        nh(2) * u(2), 0, 0, 0, 0, 0, 0, 0, 0, 0;
    for (int a = 0; a < 3; ++a) {
      row(6 + a) = -nm(a) * inv(a);
      row(kRefScale + a) = -nm(a) * u(a) * kPpm * dt * inv(a);
      row(kRefBias + a) = -nm(a) * dt * inv(a);
    }
    h.selfadjointView<Eigen::Lower>().rankUpdate(row);
    g += e * row;
    ne->cost += 0.5 * e * e;
  }
  ne->h = h.selfadjointView<Eigen::Lower>();
  ne->g = g;
  ne->residuals = static_cast<int>(d.raw.size());
  return std::isfinite(ne->cost);
}

}  // namespace

Result<TemperatureReference> FitReferenceTemperature(
    std::span<const Vec3> centre, std::span<const double> dt, std::span<const double> tmi,
    std::span<const double> weights, const Mat3& mo, const Vec3& io, int max_iterations) {
  if (centre.size() != dt.size() || centre.size() != tmi.size()) {
    return Error("temperature reference: inputs differ in length");
  }
  const Used<double> u = Gather(centre, dt, tmi, weights);
  if (u.raw.size() < 10) return Error("temperature reference: fewer than 10 postures");
  Eigen::VectorXd q = Eigen::VectorXd::Zero(kRefParams);
  q.head<9>() << mo(0, 0), mo(0, 1), mo(0, 2), mo(1, 1), mo(1, 2), mo(2, 2), io.x(),
      io.y(), io.z();
  const detail::NormalEquationsFn f = [&u](const Eigen::VectorXd& x,
                                           detail::NormalEquations* ne) {
    return ScalarNormalEquations(u, x, ne);
  };
  const detail::DenseLmResult r = detail::SolveDenseLm(f, q, max_iterations);
  const Eigen::VectorXd& x = r.x;
  if (r.at_x.residuals == 0 || !(x(0) > 0 && x(3) > 0 && x(5) > 0)) {
    return Error("temperature reference: Mo came out with a non-positive diagonal");
  }
  TemperatureReference out;
  out.converged = r.converged;
  Mat3 m;
  m << x(0), x(1), x(2), 0, x(3), x(4), 0, 0, x(5);
  SensorParams centre_p;
  centre_p.i = x.segment<3>(6);
  centre_p.temp.scale_per_C = x.segment<3>(kRefScale) * kPpm;
  centre_p.temp.bias_nT_per_C = x.segment<3>(kRefBias);
  out.temp = centre_p.temp;
  if (const std::optional<Eigen::MatrixXd> cov = detail::DenseCovariance(r.at_x)) {
    std::array<double, 6> s;
    for (int a = 0; a < 3; ++a) {
      s[a] = std::sqrt(std::max(0.0, (*cov)(kRefScale + a, kRefScale + a))) * kPpm;
      s[3 + a] = std::sqrt(std::max(0.0, (*cov)(kRefBias + a, kRefBias + a)));
    }
    out.temp_stddev = s;
  }
  out.field.reserve(centre.size());
  for (size_t k = 0; k < centre.size(); ++k) {
    out.field.push_back(
        m * (AtReferenceTemperature(centre_p, centre[k], dt[k]) - centre_p.i));
  }
  return out;
}

}  // namespace tensorcal::calib
