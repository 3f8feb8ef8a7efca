// The joint fit's Levenberg–Marquardt solver: hand-written Jacobians of the
// bilinear model and Schur elimination of the posture fields.
//
// Per posture k the Jacobian splits into J_θ (the ≤ 56 global parameters) and
// J_b (its own field, 3 columns). The damped normal equations
//   [U + λD_U   W_k        ] [δθ ]   [−g_θ ]
//   [W_kᵀ       V_k + λD_V ] [δb_k] = [−g_bk]
// reduce to (U + λD_U − Σ_k W_k·Ṽ_k⁻¹·W_kᵀ)·δθ = −g_θ + Σ_k W_k·Ṽ_k⁻¹·g_bk, and
// then δb_k = −Ṽ_k⁻¹·(g_bk + W_kᵀ·δθ). With Ṽ_k = L·Lᵀ, W_k·Ṽ_k⁻¹·W_kᵀ = Y·Yᵀ,
// Y = W_k·L⁻ᵀ; the Y of 32 postures go into one rank update (a SYRK of 96
// columns), several times faster than 32 small outer products.
//
// The residuals and their Jacobians are those of calib/joint_costs.h, which the
// Ceres solve uses too. The sensor residual is linear in K and i with
// ∂r_a/∂K_ac = −w·z_c, z = (field at the sensor, 1), so U's sensor blocks are
// Kronecker products of the 4×4 moments Σ w²·z·zᵀ with I₃, accumulated as those
// moments.
#include "calib/joint_solver.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace tensorcal::calib::detail {
namespace {

constexpr int kMaxGlobal = kSensors * kSensorParams + kJointGradientParams + 3;
constexpr int kBatch = 32;  // postures per rank update
// Ceres' LM constants (Solver::Options defaults and LmOptions of ceres_util.h,
// as the joint fit set them): the same steps and stopping rules.
constexpr double kInitialLambda = 1e-4;  // 1 / initial_trust_region_radius
constexpr double kMinLambda = 1e-16;     // 1 / max_trust_region_radius
constexpr double kMaxLambda = 1e32;      // 1 / min_trust_region_radius
constexpr double kMinDiagonal = 1e-6, kMaxDiagonal = 1e32;
constexpr double kMinRelativeDecrease = 1e-3;
constexpr double kFunctionTolerance = 1e-10;
constexpr double kGradientTolerance = 1e-12;
constexpr double kParameterTolerance = 1e-10;

using GlobalBy3 = Eigen::Matrix<double, Eigen::Dynamic, 3, 0, kMaxGlobal, 3>;

struct Layout {
  int g = -1, f = -1, size = kSensors * kSensorParams;
  explicit Layout(const JointModel& m) {
    if (m.gradient) {
      g = size;
      size += kJointGradientParams;
    }
    if (m.angles) {
      f = size;
      size += 3;
    }
  }
};

// Sensor n's reading in fitted posture j.
SensorSite SiteOf(const JointModel& m, size_t j, int n) {
  return {m.postures[m.used[j]].raw[n], m.rot[j], m.rot[j] * m.position[n],
          m.inv_sigma[n]};
}

// The gauge prior's residual: (b − Rᵀ·f)/σ with angles, else (b − target)/σ.
Vec3 GaugeResidual(const JointModel& m, const JointUnknowns& x, size_t j) {
  const Vec3 to = m.angles ? Vec3(m.rot[j].transpose() * x.f) : m.target[m.used[j]];
  return GaugeTerm(x.b[j], to, m.inv_gauge_sigma);
}

// ½·Σ r² of fitted posture j.
double PostureCost(const JointModel& m, const JointUnknowns& x, const Mat3& gl,
                   size_t j) {
  double c = 0;
  for (int n = 0; n < kSensors; ++n)
    c += SensorResidual(SiteOf(m, j, n), x.k[n].data(), gl, x.b[j]).squaredNorm();
  const double t = TmiTerm(x.b[j], m.postures[m.used[j]].tmi, m.inv_tmi_sigma);
  return 0.5 * (c + t * t + GaugeResidual(m, x, j).squaredNorm());
}

// The global side of the normal equations, and the eliminated posture terms.
struct Reduced {
  Eigen::MatrixXd u;  // J_θᵀJ_θ
  Eigen::VectorXd g;  // J_θᵀr
  Eigen::MatrixXd s;  // Σ_k W_k·Ṽ_k⁻¹·W_kᵀ (lower triangle)
  Eigen::VectorXd e;  // Σ_k W_k·Ṽ_k⁻¹·g_bk
  std::array<Eigen::Matrix4d, kSensors> z;  // Σ w²·z·zᵀ per sensor
  double cost = 0;
  double max_gradient = 0;  // of every parameter, fields included
  void Reset(int size) {
    u.setZero(size, size);
    g.setZero(size);
    s.setZero(size, size);
    e.setZero(size);
    for (Eigen::Matrix4d& m : z) m.setZero();
    cost = max_gradient = 0;
  }
};

// One posture's share: its field's V = J_bᵀJ_b, g_b = J_bᵀr and W = J_θᵀJ_b.
struct PostureTerms {
  Mat3 v;
  Vec3 gb;
  GlobalBy3 w;
  double cost = 0;
};

// The sensors' part of posture j's terms, and (acc not null) of U and g_θ.
void AddSensors(const JointModel& m, const JointUnknowns& x, const Mat3& gl,
                const Layout& lay, size_t j, PostureTerms* t, Reduced* acc) {
  SensorTerms st;
  for (int n = 0; n < kSensors; ++n) {
    EvaluateSensor(SiteOf(m, j, n), x.k[n].data(), gl, x.b[j], lay.g >= 0, &st);
    const Vec3& r = st.r;
    const Mat3& jb = st.jb;
    const Eigen::Vector4d& z = st.z;
    const double w = m.inv_sigma[n];
    t->cost += 0.5 * r.squaredNorm();
    t->v.noalias() += jb.transpose() * jb;
    t->gb.noalias() += jb.transpose() * r;
    const int o = n * kSensorParams;
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 4; ++c) t->w.row(o + BlockIndex(a, c)) = -w * z(c) * jb.row(a);
    }
    const Mat35& jg = st.jg;
    if (lay.g >= 0)
      t->w.middleRows<kJointGradientParams>(lay.g).noalias() += jg.transpose() * jb;
    if (!acc) continue;
    acc->z[n].noalias() += (w * w) * z * z.transpose();
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 4; ++c) {
        acc->g(o + BlockIndex(a, c)) -= w * z(c) * r(a);
        if (lay.g >= 0) {
          acc->u.block<1, kJointGradientParams>(o + BlockIndex(a, c), lay.g) -=
              w * z(c) * jg.row(a);
        }
      }
    }
    if (lay.g >= 0) {
      acc->u.block<kJointGradientParams, kJointGradientParams>(lay.g, lay.g).noalias() +=
          jg.transpose() * jg;
      acc->g.segment<kJointGradientParams>(lay.g).noalias() += jg.transpose() * r;
    }
  }
}

// Posture j's terms at x: sensors, the TMI tie and the gauge prior.
void Linearize(const JointModel& m, const JointUnknowns& x, const Mat3& gl,
               const Layout& lay, size_t j, PostureTerms* t, Reduced* acc) {
  t->v.setZero();
  t->gb.setZero();
  t->w.setZero(lay.size, 3);
  t->cost = 0;
  AddSensors(m, x, gl, lay, j, t, acc);
  Vec3 jt;
  const double rt = TmiTerm(x.b[j], m.postures[m.used[j]].tmi, m.inv_tmi_sigma, &jt);
  const double ig = m.inv_gauge_sigma;
  const Vec3 rg = GaugeResidual(m, x, j);
  t->cost += 0.5 * (rt * rt + rg.squaredNorm());
  t->v.noalias() += jt * jt.transpose();
  t->v.diagonal().array() += ig * ig;
  t->gb += jt * rt + ig * rg;
  if (lay.f >= 0) {
    t->w.middleRows<3>(lay.f) = -ig * ig * m.rot[j];
    if (acc) {
      acc->g.segment<3>(lay.f) -= ig * (m.rot[j] * rg);
      acc->u.block<3, 3>(lay.f, lay.f).diagonal().array() += ig * ig;
    }
  }
}

double DampingOf(double diagonal) {
  return std::clamp(diagonal, kMinDiagonal, kMaxDiagonal);
}

Mat3 Damped(const Mat3& v, double lambda) {
  Mat3 d = v;
  for (int a = 0; a < 3; ++a) d(a, a) += lambda * DampingOf(v(a, a));
  return d;
}

// U's sensor blocks from the moments, and its lower sensor-gradient block.
void FinishGlobal(const Layout& lay, Reduced* r) {
  for (int n = 0; n < kSensors; ++n) {
    const int o = n * kSensorParams;
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 4; ++c) {
        for (int d = 0; d < 4; ++d) {
          r->u(o + BlockIndex(a, c), o + BlockIndex(a, d)) = r->z[n](c, d);
        }
      }
    }
  }
  if (lay.g >= 0) {
    const int ks = kSensors * kSensorParams;
    r->u.block(lay.g, 0, kJointGradientParams, ks) =
        r->u.block(0, lay.g, ks, kJointGradientParams).transpose();
  }
  r->max_gradient = std::max(r->max_gradient, r->g.lpNorm<Eigen::Infinity>());
}

// One pass over the postures at x with damping λ (0: the plain reduced system).
void Reduce(const JointModel& m, const JointUnknowns& x, double lambda, Reduced* r) {
  const Layout lay(m);
  const Mat3 gl = GradientMatrix(x.g.data());
  r->Reset(lay.size);
  Eigen::MatrixXd batch(lay.size, 3 * kBatch);
  int filled = 0;
  PostureTerms t;
  for (size_t j = 0; j < m.used.size(); ++j) {
    Linearize(m, x, gl, lay, j, &t, r);
    r->cost += t.cost;
    r->max_gradient = std::max(r->max_gradient, t.gb.lpNorm<Eigen::Infinity>());
    const Eigen::LLT<Mat3> llt(Damped(t.v, lambda));  // V ≥ σ_gauge⁻²·I: definite
    auto y = batch.middleCols<3>(3 * filled);
    y = llt.matrixL().solve(t.w.transpose()).transpose();
    r->e.noalias() += y * llt.matrixL().solve(t.gb);
    if (++filled == kBatch) {
      r->s.selfadjointView<Eigen::Lower>().rankUpdate(batch);
      filled = 0;
    }
  }
  if (filled > 0)
    r->s.selfadjointView<Eigen::Lower>().rankUpdate(batch.leftCols(3 * filled));
  FinishGlobal(lay, r);
}

// A trial step and the cost there.
struct Trial {
  std::array<JointSensorBlock, kSensors> k;
  std::array<double, kJointGradientParams> g;
  Vec3 f;
  std::vector<Vec3> b;
  double cost = 0;
  double model_decrease = 0;  // the linearised model's predicted decrease
  double step_norm2 = 0, x_norm2 = 0;
};

// Solves the damped reduced system, within the span of `free` when it has
// columns; false when it is not positive definite. Confined to a subspace the
// step is that subspace's own LM step, so the predicted decrease keeps its form.
bool GlobalStep(const Reduced& r, const Eigen::MatrixXd& free, double lambda,
                Eigen::VectorXd* dtheta) {
  Eigen::MatrixXd s = r.u;
  s.triangularView<Eigen::Lower>() -= r.s;
  for (int c = 0; c < s.rows(); ++c) s(c, c) += lambda * DampingOf(r.u(c, c));
  if (free.cols() > 0) {
    const Eigen::MatrixXd sf =
        free.transpose() * s.selfadjointView<Eigen::Lower>() * free;
    const Eigen::LLT<Eigen::MatrixXd> llt(sf);
    if (llt.info() != Eigen::Success) return false;
    *dtheta = free * llt.solve(free.transpose() * (r.e - r.g));
    return dtheta->allFinite();
  }
  const Eigen::LLT<Eigen::MatrixXd, Eigen::Lower> llt(s);
  if (llt.info() != Eigen::Success) return false;
  *dtheta = llt.solve(r.e - r.g);
  return dtheta->allFinite();
}

// The trial's global parameters: x's moved by δθ.
void MoveGlobals(const JointModel& m, const JointUnknowns& x, const Eigen::VectorXd& d,
                 Trial* t) {
  const Layout lay(m);
  t->k = x.k;
  t->g = x.g;
  t->f = x.f;
  for (int n = 0; n < kSensors; ++n) {
    for (int p = 0; p < kSensorParams; ++p) t->k[n][p] += d(n * kSensorParams + p);
  }
  if (lay.g >= 0) {
    for (int p = 0; p < kJointGradientParams; ++p) t->g[p] += d(lay.g + p);
  }
  if (lay.f >= 0) t->f += d.segment<3>(lay.f);
}

// Back-substitutes the fields' steps and evaluates the cost at the trial.
void EvaluateTrial(const JointModel& m, const JointUnknowns& x, const Reduced& r,
                   double lambda, const Eigen::VectorXd& dtheta, Trial* t) {
  const Layout lay(m);
  MoveGlobals(m, x, dtheta, t);
  t->b.resize(x.b.size());
  const JointUnknowns tx{t->k, t->g, t->f, t->b};
  const Mat3 gl = GradientMatrix(x.g.data()), tgl = GradientMatrix(t->g.data());
  double decrease = -0.5 * r.g.dot(dtheta);
  for (int c = 0; c < lay.size; ++c)
    decrease += 0.5 * lambda * DampingOf(r.u(c, c)) * dtheta(c) * dtheta(c);
  t->step_norm2 = dtheta.squaredNorm();
  t->x_norm2 = 0;
  t->cost = 0;
  PostureTerms pt;
  for (size_t j = 0; j < m.used.size(); ++j) {
    Linearize(m, x, gl, lay, j, &pt, nullptr);
    const Mat3 vd = Damped(pt.v, lambda);
    const Vec3 db = -vd.llt().solve(pt.gb + pt.w.transpose() * dtheta);
    t->b[j] = x.b[j] + db;
    decrease +=
        -0.5 * pt.gb.dot(db) + 0.5 * db.dot((vd - pt.v).diagonal().cwiseProduct(db));
    t->step_norm2 += db.squaredNorm();
    t->x_norm2 += x.b[j].squaredNorm();
    t->cost += PostureCost(m, tx, tgl, j);
  }
  t->model_decrease = decrease;
}

void Accept(Trial* t, JointUnknowns x) {
  x.k = t->k;
  x.g = t->g;
  x.f = t->f;
  x.b.swap(t->b);
}

}  // namespace

int JointGlobalSize(const JointModel& m) { return Layout(m).size; }

JointLmResult SolveJointLm(const JointModel& m, int max_iterations, JointUnknowns x) {
  JointLmResult res;
  double lambda = kInitialLambda, nu = 2;
  Reduced r;
  Trial t;
  Eigen::VectorXd dtheta;
  Reduce(m, x, lambda, &r);
  res.cost = r.cost;
  while (res.iterations < max_iterations) {
    if (r.max_gradient <= kGradientTolerance) {
      res.converged = true;
      return res;
    }
    ++res.iterations;
    const bool solved = GlobalStep(r, m.free, lambda, &dtheta);
    if (solved) EvaluateTrial(m, x, r, lambda, dtheta, &t);
    const double actual = solved ? res.cost - t.cost : 0;
    const double rho = solved && t.model_decrease > 0 ? actual / t.model_decrease : -1;
    if (rho > kMinRelativeDecrease && std::isfinite(t.cost)) {
      const double norm_x = std::sqrt(t.x_norm2 + x.f.squaredNorm());
      const bool done =
          actual <= kFunctionTolerance * res.cost ||
          std::sqrt(t.step_norm2) <= kParameterTolerance * (norm_x + kParameterTolerance);
      Accept(&t, x);
      res.cost = t.cost;
      lambda =
          std::max(kMinLambda, lambda * std::max(1.0 / 3, 1 - std::pow(2 * rho - 1, 3)));
      nu = 2;
      if (done) {
        res.converged = true;
        return res;
      }
    } else {
      lambda *= nu;
      nu *= 2;
      if (lambda > kMaxLambda) return res;
    }
    Reduce(m, x, lambda, &r);
  }
  return res;
}

Eigen::MatrixXd JointReducedInformation(const JointModel& m, JointUnknowns x) {
  Reduced r;
  Reduce(m, x, 0, &r);
  Eigen::MatrixXd info = r.u;
  info.triangularView<Eigen::Lower>() -= r.s;
  return info.selfadjointView<Eigen::Lower>();
}

}  // namespace tensorcal::calib::detail
