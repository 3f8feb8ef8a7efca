// The joint in-situ calibration: maximum likelihood over sensors, fields, gradient.
//
// Layout of the Ceres problem. Parameter blocks: the four sensors' forward maps
// k_n = (K_n row-major, i_n) (12 each), the gradient g (5), the gauge's field
// vector f in L (3, with angles only), and one centre field b_k (3) per posture.
// Residual blocks per posture (calib/joint_costs.h, analytic Jacobians): four
// JointSensorCost (k_n, g, b_k) and one tie, TMI and gauge prior (f, b_k, or
// b_k alone). Every residual block holds one b_k at the most, so with the b_k in
// elimination group 0 DENSE_SCHUR reduces each LM step to a 56×56 system,
// whatever the number of postures. That Ceres problem is only built with
// JointFitOptions::ceres_solver: by default calib/joint_solver.h solves the same
// cost from the same Jacobian code with the same Schur elimination, 2.5–5×
// faster and without Ceres' 4 kB per posture (docs/performance.md says why).
//
// Noise levels. A sensor's σ_n² is its residual sum of squares over its degrees
// of freedom. Because b_k is free, each posture's field absorbs three degrees of
// freedom, shared between the sensors by their leverage h_nk = tr(w_n·K_n·J_k⁻¹·
// K_nᵀ), J_k the information of b_k: a heavily weighted (quiet) sensor pulls b_k
// to itself and its residuals shrink. Plain ML (dividing by 3N) therefore
// underestimates the quiet sensors' noise and over-weights them further; dividing
// by 3N − Σ_k h_nk − 12 removes that bias.
#include "calib/joint.h"

#include <ceres/ceres.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <cmath>
#include <deque>
#include <memory>

#include "calib/ceres_util.h"
#include "calib/joint_costs.h"
#include "calib/joint_solver.h"
#include "calib/residuals.h"
#include "calib/sensor_fit.h"
#include "calib/stopwatch.h"

namespace tensorcal::calib {
namespace {

constexpr int kGradientParams = 5;
using SensorBlock = std::array<double, kSensorParams>;

Mat3 ForwardMatrix(const SensorBlock& k) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(k.data());
}

// The forward map of parameters p seen from a frame rotated by q (b = q·b'):
// r = K·b + i = (K·q)·b' + i.
SensorBlock ToBlock(const SensorParams& p, const Mat3& q) {
  SensorBlock k;
  Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(k.data()) =
      CalibrationMatrix(p).inverse() * q;
  for (int a = 0; a < 3; ++a) k[9 + a] = p.i[a];
  return k;
}

// The 12 parameters of a forward map seen from the frame b' = qᵀ·b.
std::optional<SensorParams> FromBlock(const SensorBlock& k, const Mat3& q) {
  const Mat3 kq = ForwardMatrix(k) * q;
  if (!(kq.determinant() > 0)) return std::nullopt;
  const Mat3 g = kq.inverse();
  const Vec3 i(k[9], k[10], k[11]);
  return Decompose(g, -g * i);
}

Mat3 AttitudeOf(const Posture& p) {
  return AttitudeMatrix(p.attitude->x(), p.attitude->y(), p.attitude->z());
}

// The rotation q (P → the start's frame) and the constant field f in L that best
// explain the start's reference vectors as b_ref,k = q·R_kᵀ·f; alternating
// Procrustes and averaging converges in a few steps from q = I for the few
// degrees by which a sensor frame differs from the platform's.
void PlatformGauge(std::span<const Mat3> rot, std::span<const Vec3> ref, Mat3* q,
                   Vec3* f) {
  *q = Mat3::Identity();
  std::vector<Vec3> a(rot.size());
  for (int it = 0; it < 8; ++it) {
    *f = Vec3::Zero();
    for (size_t k = 0; k < rot.size(); ++k) *f += rot[k] * q->transpose() * ref[k];
    *f /= double(rot.size());
    for (size_t k = 0; k < rot.size(); ++k) a[k] = rot[k].transpose() * *f;
    *q = FitRotation(a, ref, {});
  }
}

// The problem and the arrays its parameter blocks live in (Ceres keeps pointers).
struct JointProblem {
  bool angles = false;
  std::array<SensorBlock, kSensors> k{};
  std::array<double, kGradientParams> g{};
  Vec3 f = Vec3::Zero();
  std::vector<Vec3> b;  // one per used posture
  std::array<double, kSensors> inv_sigma{};
  std::vector<size_t> used;  // index into the posture set of each b
  std::vector<Mat3> rot;     // R_k of each used posture (I without angles)
  // The joint solver's view of the above (calib/joint_solver.h).
  detail::JointModel model;
  // With JointFitOptions::ceres_solver only: the Ceres problem and its cost
  // functions (per posture four sensors and the tie), owned here, in deques so
  // that they neither move nor need a heap allocation each.
  std::unique_ptr<ceres::Problem> problem;
  std::deque<detail::JointSensorCost> sensor_costs;     // posture-major
  std::deque<detail::JointTieCost> tie_costs;           // with angles
  std::deque<detail::JointTargetTieCost> target_costs;  // without
  // The own solver's system at the solution, with the weights it was found with:
  // the covariance's information.
  std::optional<detail::JointSystem> last;
};

void Build(std::span<const Posture> ps, const JointFitOptions& opt, JointProblem* jp,
           std::span<const Vec3> prior_target) {
  ceres::Problem::Options po;
  po.cost_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  po.enable_fast_removal = false;
  // The blocks are laid out by the loop below, so the checks AddResidualBlock
  // makes of each (distinct blocks, sizes matching earlier uses) cannot fail;
  // they cost a sort and a map lookup per block, 500 000 blocks at 100 000.
  po.disable_all_safety_checks = true;
  jp->problem = std::make_unique<ceres::Problem>(po);
  ceres::Problem& pr = *jp->problem;
  const double inv_t = 1.0 / opt.tmi_sigma_nT, inv_g = 1.0 / opt.gauge_sigma_nT;
  std::array<Vec3, kSensors> pos;
  for (int n = 0; n < kSensors; ++n) pos[n] = SensorPosition(n, opt.baseline_m);
  for (size_t j = 0; j < jp->used.size(); ++j) {
    const Posture& p = ps[jp->used[j]];
    double* b = jp->b[j].data();
    for (int n = 0; n < kSensors; ++n) {
      pr.AddResidualBlock(&jp->sensor_costs.emplace_back(&p.raw[n], &jp->rot[j], pos[n],
                                                         &jp->inv_sigma[n]),
                          nullptr, jp->k[n].data(), jp->g.data(), b);
    }
    if (jp->angles) {
      pr.AddResidualBlock(&jp->tie_costs.emplace_back(p.tmi, &jp->rot[j], inv_t, inv_g),
                          nullptr, jp->f.data(), b);
    } else {
      pr.AddResidualBlock(
          &jp->target_costs.emplace_back(p.tmi, &prior_target[jp->used[j]], inv_t, inv_g),
          nullptr, b);
    }
  }
  if (!(jp->angles && opt.estimate_gradient)) pr.SetParameterBlockConstant(jp->g.data());
}

ceres::Solver::Options SchurOptions(JointProblem& jp, int max_iterations) {
  ceres::Solver::Options o = detail::LmOptions(max_iterations);
  o.linear_solver_type = ceres::DENSE_SCHUR;
  o.function_tolerance = 1e-10;
  o.gradient_tolerance = 1e-12;
  o.parameter_tolerance = 1e-10;
  // Spelled out, though they are Ceres' defaults, because each costs a pass over
  // the problem per iteration when on: progress lines, the parameters written
  // back every iteration, finite-difference checks of every cost function.
  o.num_threads = 1;
  o.minimizer_progress_to_stdout = false;
  o.logging_type = ceres::SILENT;
  o.update_state_every_iteration = false;
  o.check_gradients = false;
  o.use_inner_iterations = false;
  o.dense_linear_algebra_library_type = ceres::EIGEN;
  auto ordering = std::make_shared<ceres::ParameterBlockOrdering>();
  for (Vec3& b : jp.b) ordering->AddElementToGroup(b.data(), 0);
  for (SensorBlock& k : jp.k) ordering->AddElementToGroup(k.data(), 1);
  ordering->AddElementToGroup(jp.g.data(), 1);
  if (jp.angles) ordering->AddElementToGroup(jp.f.data(), 1);
  o.linear_solver_ordering = ordering;
  return o;
}

// The field at sensor n of used posture j, in the fit's frame.
Vec3 FieldAtSensor(const JointProblem& jp, size_t j, int n, double baseline_m) {
  Mat3 gl;
  GradientFromParams(jp.g.data(), gl.data());  // symmetric: row/column order alike
  return jp.b[j] + jp.rot[j].transpose() * gl * jp.rot[j] * SensorPosition(n, baseline_m);
}

// What a noise estimate needs per sensor: its residual sum of squares and its
// leverage Σ_k w²·tr(J_k⁻¹·KᵀK) (file comment).
struct NoiseSums {
  std::array<double, kSensors> rss{}, lev{};
};

// The sums at the problem's point, by a pass over the postures (the oracle's
// rounds and the first estimate).
NoiseSums SumsFor(std::span<const Posture> ps, const JointFitOptions& opt,
                  const JointProblem& jp) {
  std::array<Mat3, kSensors> kk, ktk;
  Mat3 info = Mat3::Zero();
  for (int n = 0; n < kSensors; ++n) {
    kk[n] = ForwardMatrix(jp.k[n]);
    ktk[n] = kk[n].transpose() * kk[n];
    info += jp.inv_sigma[n] * jp.inv_sigma[n] * ktk[n];
  }
  const double wt = 1 / (opt.tmi_sigma_nT * opt.tmi_sigma_nT);
  const double wg = 1 / (opt.gauge_sigma_nT * opt.gauge_sigma_nT);
  NoiseSums out;
  for (size_t j = 0; j < jp.used.size(); ++j) {
    const Posture& p = ps[jp.used[j]];
    const Vec3 u = jp.b[j].normalized();
    const Mat3 jinv = (info + wt * u * u.transpose() + wg * Mat3::Identity()).inverse();
    for (int n = 0; n < kSensors; ++n) {
      const Vec3 i(jp.k[n][9], jp.k[n][10], jp.k[n][11]);
      out.rss[n] +=
          (p.raw[n] - kk[n] * FieldAtSensor(jp, j, n, opt.baseline_m) - i).squaredNorm();
      out.lev[n] += jp.inv_sigma[n] * jp.inv_sigma[n] * (jinv.cwiseProduct(ktk[n])).sum();
    }
  }
  return out;
}

// The same from the joint solver's last pass (its J_k is V_k there), no new pass.
NoiseSums SumsFor(const detail::JointSystem& s, const JointProblem& jp) {
  NoiseSums out;
  out.rss = s.rss;
  for (int n = 0; n < kSensors; ++n) {
    const Mat3 kn = ForwardMatrix(jp.k[n]);
    out.lev[n] = jp.inv_sigma[n] * jp.inv_sigma[n] *
                 (s.v_inv_sum.cwiseProduct(kn.transpose() * kn)).sum();
  }
  return out;
}

// Re-estimates every sensor's σ from the sums; returns the largest relative change.
double EstimateNoise(const NoiseSums& sums, JointProblem* jp) {
  double change = 0;
  const double rows = 3.0 * double(jp->used.size());
  for (int n = 0; n < kSensors; ++n) {
    const double dof = std::max(1.0, rows - sums.lev[n] - kSensorParams);
    const double sigma = std::max(std::sqrt(sums.rss[n] / dof), 1e-3);
    const double old = jp->inv_sigma[n] > 0 ? 1 / jp->inv_sigma[n] : 0;
    change = std::max(change, std::abs(sigma - old) / sigma);
    jp->inv_sigma[n] = 1 / sigma;
  }
  return change;
}

// The noise levels before the first solve. The start's fields (the artificial
// method's reference vectors) are not the fields its forward maps imply, and the
// residuals at them put a first estimate 5–50 % off, which cost a whole extra
// solve. So each round moves every posture's field to its optimum for the start's
// maps, gradient and present weights (a Gauss–Newton step of its 3 unknowns)
// and re-estimates the weights there, until they change by less than 1 %
// (two to four rounds of a cheap pass).
void SettleNoise(std::span<const Posture> ps, const JointFitOptions& opt,
                 std::span<const Vec3> targets, JointProblem* jp) {
  std::array<Mat3, kSensors> kk, ktk;
  std::array<Vec3, kSensors> bias;
  const Mat3 gl = detail::GradientMatrix(jp->g.data());
  const bool held = !gl.isZero(0);  // a gradient held at a value
  const double wt = 1 / (opt.tmi_sigma_nT * opt.tmi_sigma_nT);
  const double wg = 1 / (opt.gauge_sigma_nT * opt.gauge_sigma_nT);
  for (int n = 0; n < kSensors; ++n) {
    kk[n] = ForwardMatrix(jp->k[n]);
    ktk[n] = kk[n].transpose() * kk[n];
    bias[n] = Vec3(jp->k[n][9], jp->k[n][10], jp->k[n][11]);
  }
  for (int round = 0; round < 4; ++round) {
    Mat3 info = wg * Mat3::Identity();
    for (int n = 0; n < kSensors; ++n)
      info += jp->inv_sigma[n] * jp->inv_sigma[n] * ktk[n];
    NoiseSums sums;
    for (size_t j = 0; j < jp->used.size(); ++j) {
      const Posture& p = ps[jp->used[j]];
      const Mat3& rot = jp->rot[j];
      const Vec3 to = jp->angles ? Vec3(rot.transpose() * jp->f) : targets[jp->used[j]];
      std::array<Vec3, kSensors> lever;  // the gradient's share at each sensor
      for (int n = 0; n < kSensors; ++n) {
        lever[n] =
            held
                ? Vec3(rot.transpose() * (gl * (rot * SensorPosition(n, opt.baseline_m))))
                : Vec3::Zero();
      }
      Vec3& b = jp->b[j];
      std::array<Vec3, kSensors> e;
      Mat3 v;
      for (int step = 0; step <= 1; ++step) {
        const Vec3 u = b.normalized();
        Vec3 g = wt * (b.norm() - p.tmi) * u + wg * (b - to);
        for (int n = 0; n < kSensors; ++n) {
          e[n] = p.raw[n] - kk[n] * (b + lever[n]) - bias[n];
          g -= jp->inv_sigma[n] * jp->inv_sigma[n] * (kk[n].transpose() * e[n]);
        }
        v = info + wt * u * u.transpose();
        if (step == 0) b -= v.llt().solve(g);
      }
      const Mat3 vinv = v.inverse();
      for (int n = 0; n < kSensors; ++n) {
        sums.rss[n] += e[n].squaredNorm();
        sums.lev[n] +=
            jp->inv_sigma[n] * jp->inv_sigma[n] * vinv.cwiseProduct(ktk[n]).sum();
      }
    }
    if (EstimateNoise(sums, jp) < 0.01) return;
  }
}

// Column offsets of the global parameters in the covariance (−1: not a parameter).
struct GlobalLayout {
  int g = -1, f = -1, size = kSensors * kSensorParams;
  explicit GlobalLayout(const JointProblem& jp, bool gradient) {
    if (gradient) {
      g = size;
      size += kGradientParams;
    }
    if (jp.angles) {
      f = size;
      size += 3;
    }
  }
};

template <int kRows, int kCols>
using RowMajor = Eigen::Matrix<double, kRows, kCols, Eigen::RowMajor>;

// The information of the global parameters with every posture field eliminated
// (the Schur complement Ceres solves with), accumulated posture by posture from
// each residual block's Jacobians at the solution.
Eigen::MatrixXd ReducedInformation(const JointProblem& jp, const GlobalLayout& lay) {
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(lay.size, lay.size);
  Eigen::Matrix<double, Eigen::Dynamic, 3> fb(lay.size, 3);
  RowMajor<3, kSensorParams> jk;
  RowMajor<3, kGradientParams> jg;
  RowMajor<3, 3> jb;
  RowMajor<4, 3> tf, tb;
  double r[4];
  for (size_t j = 0; j < jp.used.size(); ++j) {
    fb.setZero();
    Mat3 bb = Mat3::Zero();
    const double* b = jp.b[j].data();
    for (int n = 0; n < kSensors; ++n) {
      const double* pp[] = {jp.k[n].data(), jp.g.data(), b};
      double* jac[] = {jk.data(), jg.data(), jb.data()};
      jp.sensor_costs[kSensors * j + n].Evaluate(pp, r, jac);
      const int o = n * kSensorParams;
      s.block<kSensorParams, kSensorParams>(o, o) += jk.transpose() * jk;
      fb.middleRows<kSensorParams>(o) += jk.transpose() * jb;
      if (lay.g >= 0) {
        const auto kg = (jk.transpose() * jg).eval();
        s.block<kSensorParams, kGradientParams>(o, lay.g) += kg;
        s.block<kGradientParams, kSensorParams>(lay.g, o) += kg.transpose();
        s.block<kGradientParams, kGradientParams>(lay.g, lay.g) += jg.transpose() * jg;
        fb.middleRows<kGradientParams>(lay.g) += jg.transpose() * jb;
      }
      bb += jb.transpose() * jb;
    }
    if (jp.angles) {
      const double* pf[] = {jp.f.data(), b};
      double* jfp[] = {tf.data(), tb.data()};
      jp.tie_costs[j].Evaluate(pf, r, jfp);
      s.block<3, 3>(lay.f, lay.f) += tf.transpose() * tf;
      fb.middleRows<3>(lay.f) += tf.transpose() * tb;
    } else {
      const double* pb[] = {b};
      double* jbp[] = {tb.data()};
      jp.target_costs[j].Evaluate(pb, r, jbp);
    }
    bb += tb.transpose() * tb;
    s.noalias() -= fb * bb.inverse() * fb.transpose();
  }
  return s;
}

// The same from the joint solver's analytic Jacobians.
Eigen::MatrixXd ReducedInformationOf(JointProblem& jp) {
  detail::JointModel m = jp.model;
  m.inv_sigma = jp.inv_sigma;  // as re-estimated after the last solve
  return detail::JointReducedInformation(m, {jp.k, jp.g, jp.f, jp.b});
}

// d(12 physical parameters)/d(forward-map block) by central differences.
Eigen::Matrix<double, kSensorParams, kSensorParams> PhysicalJacobian(const SensorBlock& k,
                                                                     const Mat3& q) {
  Eigen::Matrix<double, kSensorParams, kSensorParams> d;
  for (int c = 0; c < kSensorParams; ++c) {
    SensorBlock kp = k, km = k;
    const double h = 1e-7 * std::max(1.0, std::abs(k[c]));
    kp[c] += h;
    km[c] -= h;
    const auto pp = FromBlock(kp, q), pm = FromBlock(km, q);
    if (!pp || !pm) return Eigen::Matrix<double, kSensorParams, kSensorParams>::Zero();
    const auto ap = pp->ToArray(), am = pm->ToArray();
    for (int r = 0; r < kSensorParams; ++r) d(r, c) = (ap[r] - am[r]) / (2 * h);
  }
  return d;
}

// Standard deviations of the sensors' parameters and the gradient, and the
// gradient's worst confounding with a sensor parameter.
void Covariance(JointProblem& jp, bool gradient, const Mat3& q, JointFit* fit) {
  const GlobalLayout lay(jp, gradient);
  const Eigen::MatrixXd info = jp.problem ? ReducedInformation(jp, lay)
                               : jp.last  ? jp.last->Information()
                                          : ReducedInformationOf(jp);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(info);
  const Eigen::VectorXd& l = es.eigenvalues();
  if (!(l(0) > 1e-14 * l(lay.size - 1))) return;
  const Eigen::MatrixXd cov =
      es.eigenvectors() * l.cwiseInverse().asDiagonal() * es.eigenvectors().transpose();
  // Physical parameters of all sensors, then the gradient, as one linear map.
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(lay.size, lay.size);
  for (int n = 0; n < kSensors; ++n) {
    const int o = n * kSensorParams;
    t.block(o, o, kSensorParams, kSensorParams) = PhysicalJacobian(jp.k[n], q);
  }
  for (int c = kSensors * kSensorParams; c < lay.size; ++c) t(c, c) = 1;
  const Eigen::MatrixXd pc = t * cov * t.transpose();
  std::array<std::array<double, kSensorParams>, kSensors> sd;
  for (int n = 0; n < kSensors; ++n) {
    for (int j = 0; j < kSensorParams; ++j) {
      const int c = n * kSensorParams + j;
      sd[n][j] = std::sqrt(std::max(0.0, pc(c, c)));
    }
  }
  fit->stddev = sd;
  if (!gradient) return;
  // Gzz = −Gxx − Gyy: its row of the map from the 5 parameters.
  Eigen::Matrix<double, 6, kGradientParams> gm = Eigen::Matrix<double, 6, 5>::Zero();
  for (int j = 0; j < kGradientParams; ++j) gm(j, j) = 1;
  gm(5, 0) = gm(5, 3) = -1;
  const Eigen::MatrixXd gg = gm * pc.block(lay.g, lay.g, 5, 5) * gm.transpose();
  const Eigen::MatrixXd gs = gm * pc.block(lay.g, 0, 5, kSensors * kSensorParams);
  const int idx[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
  const char* names[6] = {"Gxx", "Gxy", "Gxz", "Gyy", "Gyz", "Gzz"};
  Mat3 gsd;
  fit->gradient_correlation = 0;
  for (int j = 0; j < 6; ++j) {
    const double s = std::sqrt(std::max(0.0, gg(j, j)));
    gsd(idx[j][0], idx[j][1]) = gsd(idx[j][1], idx[j][0]) = s;
    for (int c = 0; c < kSensors * kSensorParams; ++c) {
      const double rho = std::abs(gs(j, c)) / std::max(1e-300, s * std::sqrt(pc(c, c)));
      if (rho > fit->gradient_correlation) {
        fit->gradient_correlation = rho;
        fit->gradient_confounded = std::string(names[j]) + " with sensor " +
                                   std::to_string(c / kSensorParams + 1) + " " +
                                   kParamNames[c % kSensorParams];
      }
    }
  }
  fit->gradient_sd = gsd;
}

// Without a gradient term, a gradient shows in the residuals of opposite sensors:
// under noise alone E‖e_a − e_b‖² is the same for every pair of sensors whatever
// their noise levels, while a gradient G adds d²·‖G·û‖² more to the opposite
// pairs (1, 2), (3, 4) than to the adjacent ones. Returns the apparent gradient.
void UnmodelledGradient(std::span<const Posture> ps, const JointProblem& jp,
                        double baseline_m, JointFit* fit) {
  const size_t m = jp.used.size();
  std::vector<double> t(m);
  double mean = 0;
  for (size_t j = 0; j < m; ++j) {
    std::array<Vec3, kSensors> e;
    for (int n = 0; n < kSensors; ++n) {
      const Mat3 kn = ForwardMatrix(jp.k[n]);
      const Vec3 i(jp.k[n][9], jp.k[n][10], jp.k[n][11]);
      e[n] = kn.inverse() * (ps[jp.used[j]].raw[n] - kn * jp.b[j] - i);
    }
    auto d2 = [&e](int a, int b) { return (e[a] - e[b]).squaredNorm(); };
    t[j] = d2(0, 1) + d2(2, 3) - 0.5 * (d2(0, 2) + d2(1, 3) + d2(0, 3) + d2(1, 2));
    mean += t[j] / double(m);
  }
  double var = 0;
  for (double x : t) var += (x - mean) * (x - mean) / double(std::max<size_t>(1, m - 1));
  const double se = std::sqrt(var / double(m));
  fit->unmodelled_z = se > 0 ? mean / se : 0;
  fit->unmodelled_gradient_nT_per_m = std::sqrt(std::max(0.0, mean)) / baseline_m;
}

// The output frame: the artificial method's, the ideal orthogonal frame of the
// virtual centre sensor (docs/spec.md#the-artificial-reference). The centre reads ro =
// K̄·b + ī (K̄ = mean_n K_n), and its frame is the one in which ro = Mo⁻¹·b' + ī with Mo
// upper triangular: Mo = the upper Cholesky factor of (K̄·K̄ᵀ)⁻¹ and b' = Mo·K̄·b. Returns q
// with b' = qᵀ·b.
Mat3 ArtificialFrame(const JointProblem& jp) {
  Mat3 mean = Mat3::Zero();
  for (const SensorBlock& k : jp.k) mean += ForwardMatrix(k) / double(kSensors);
  const Mat3 s = (mean * mean.transpose()).inverse();
  const Mat3 mo = s.llt().matrixL().transpose();
  return (mo * mean).transpose();
}

}  // namespace

bool JointFitOptions::IsValid(std::string* error) const {
  auto bad = [error](const char* m) {
    *error = m;
    return false;
  };
  if (!(baseline_m > 0)) return bad("baseline_m must be > 0");
  if (!(tmi_sigma_nT > 0)) return bad("tmi_sigma_nT must be > 0");
  if (!(gauge_sigma_nT > 0)) return bad("gauge_sigma_nT must be > 0");
  if (noise_rounds < 1) return bad("noise_rounds must be ≥ 1");
  if (max_iterations < 0) return bad("max_iterations must be ≥ 0");
  return true;
}

namespace {

// The start in the fit's frame: P with platform angles (the gauge ties the field
// to them), else the start's own frame.
Status Start(std::span<const Posture> ps, std::span<const double> w,
             const JointStart& start, JointProblem* jp) {
  for (size_t k = 0; k < ps.size(); ++k) {
    if (w.empty() || w[k] > 0) jp->used.push_back(k);
  }
  if (jp->used.size() < 5) return Error("the joint fit needs at least 5 postures");
  jp->angles = true;
  for (size_t k : jp->used) jp->angles = jp->angles && ps[k].attitude.has_value();
  std::vector<Vec3> ref;
  for (size_t k : jp->used) {
    jp->rot.push_back(jp->angles ? AttitudeOf(ps[k]) : Mat3::Identity());
    ref.push_back(start.field[k]);
  }
  Mat3 q = Mat3::Identity();
  if (jp->angles) PlatformGauge(jp->rot, ref, &q, &jp->f);
  for (int n = 0; n < kSensors; ++n) jp->k[n] = ToBlock(start.sensors[n], q);
  for (const Vec3& r : ref) jp->b.push_back(q.transpose() * r);
  jp->inv_sigma.fill(1.0);
  return Status::Ok();
}

// Moves the solution to the output frame and fills the result.
Status Finish(std::span<const Posture> ps, const JointStart& start,
              const JointFitOptions& opt, bool gradient, JointProblem* jp,
              JointFit* fit) {
  const Mat3 q = ArtificialFrame(*jp);
  for (int n = 0; n < kSensors; ++n) {
    const std::optional<SensorParams> p = FromBlock(jp->k[n], q);
    if (!p) {
      return Error("sensor " + std::to_string(n + 1) +
                   ": the joint fit's forward map became singular");
    }
    fit->sensors[n] = *p;
    fit->noise_nT[n] = 1 / jp->inv_sigma[n];
  }
  fit->gradient_estimated = gradient;
  GradientFromParams(jp->g.data(), fit->gradient_L.data());
  fit->frame_to_platform_deg = jp->angles ? RotationAngle(q, Mat3::Identity()) / kDeg : 0;
  if (jp->angles) fit->platform_to_output = q.transpose();
  // Postures left out keep the start's field, turned by the same frame change.
  const Mat3 to_out = q.transpose();
  fit->field.assign(start.field.begin(), start.field.end());
  for (size_t j = 0; j < jp->used.size(); ++j)
    fit->field[jp->used[j]] = to_out * jp->b[j];
  if (opt.covariance) {
    const ScopeTimer t(&fit->covariance_ms);
    Covariance(*jp, gradient, q, fit);
  }
  if (!gradient) UnmodelledGradient(ps, *jp, opt.baseline_m, fit);
  return Status::Ok();
}

// A direction of the global parameters whose eigenvalue in the equilibrated
// information (physical parameters, unit diagonal) is below this share of the
// largest is undetermined. Measured on simulated sets: a well-spread plan's least
// share is ≈ 1e-4 (the frame's rotation, fixed by the gauge prior alone), a plan
// mostly about yaw that confounds the gradient 2e-6 to 6e-6, a cone of ±1° tilts
// ≈ 1e-9, rotations about one axis ≈ 1e-12 (what noise leaves of an exact
// ambiguity).
constexpr double kUndeterminedShare = 1e-7;
// An undetermined direction names the parameters with at least this share of it.
constexpr double kNamedShare = 0.3;
constexpr std::array<const char*, kGradientParams> kGradientNames = {"Gxx", "Gxy", "Gxz",
                                                                     "Gyy", "Gyz"};

// The undetermined parameters of `und` (indices as GlobalLayout's), in words:
// one entry per sensor, then the gradient, then the gauge field.
std::vector<std::string> Describe(const std::vector<bool>& und,
                                  const std::array<bool, kSensors>& dead,
                                  const GlobalLayout& lay) {
  std::vector<std::string> out;
  auto list = [&und](int from, int count, auto name) {
    std::string s;
    for (int j = 0; j < count; ++j) {
      if (und[from + j]) s += (s.empty() ? "" : ", ") + std::string(name(j));
    }
    return s;
  };
  for (int n = 0; n < kSensors; ++n) {
    const std::string s = dead[n] ? "(every parameter: its output is constant)"
                                  : list(n * kSensorParams, kSensorParams,
                                         [](int j) { return kParamNames[j]; });
    if (!s.empty()) out.push_back("sensor " + std::to_string(n + 1) + " " + s);
  }
  if (lay.g >= 0) {
    const std::string s =
        list(lay.g, kGradientParams, [](int j) { return kGradientNames[j]; });
    if (!s.empty()) out.push_back("the site gradient's " + s);
  }
  if (lay.f >= 0) {
    const std::string s = list(lay.f, 3, [](int j) { return std::string(1, "xyz"[j]); });
    if (!s.empty()) out.push_back("the gauge field's " + s + " in L");
  }
  return out;
}

// d(global parameters)/d(physical ones): the sensors' 12 parameters in the fit's
// frame for their forward-map blocks; gradient, field and the dead heads' blocks
// as they are. False when a live sensor's forward map is singular.
bool FromPhysical(const JointProblem& jp, int size,
                  const std::array<bool, kSensors>& dead, Eigen::MatrixXd* t_inv) {
  *t_inv = Eigen::MatrixXd::Identity(size, size);
  for (int n = 0; n < kSensors; ++n) {
    if (dead[n]) continue;
    const Eigen::FullPivLU<Eigen::Matrix<double, kSensorParams, kSensorParams>> lu(
        PhysicalJacobian(jp.k[n], Mat3::Identity()));
    if (!lu.isInvertible()) return false;
    const int o = n * kSensorParams;
    t_inv->block(o, o, kSensorParams, kSensorParams) = lu.inverse();
  }
  return true;
}

// Finds what the postures leave undetermined at the start: a dead head's forward
// map (OutputSpreadRatio), and the directions of the equilibrated information in
// physical parameters below kUndeterminedShare. Sets the model's free directions
// (in block coordinates) and names the rest in fit->undetermined; with nothing
// undetermined the model stays unconstrained.
void Identify(std::span<const Posture> ps, bool gradient, const Eigen::MatrixXd& reduced,
              JointProblem* jp, JointFit* fit) {
  const GlobalLayout lay(*jp, gradient);
  std::vector<double> w(ps.size(), 0.0);
  for (size_t k : jp->used) w[k] = 1;
  const std::array<double, kSensors> ratio = OutputSpreadRatio(ps, w);
  std::array<bool, kSensors> dead{};
  for (int n = 0; n < kSensors; ++n) dead[n] = ratio[n] < kDeadOutputRatio;
  Eigen::MatrixXd t_inv;
  if (!FromPhysical(*jp, lay.size, dead, &t_inv)) return;
  std::vector<int> keep;  // the parameters not held with a dead head
  for (int c = 0; c < lay.size; ++c) {
    if (c >= kSensors * kSensorParams || !dead[c / kSensorParams]) keep.push_back(c);
  }
  const Eigen::MatrixXd info = t_inv.transpose() * reduced * t_inv;
  const int m = static_cast<int>(keep.size());
  Eigen::VectorXd d(m);  // the equilibration of the kept parameters
  for (int a = 0; a < m; ++a) {
    const double diag = info(keep[a], keep[a]);
    d(a) = diag > 0 ? 1 / std::sqrt(diag) : 1;
  }
  const Eigen::MatrixXd sub = d.asDiagonal() * info(keep, keep) * d.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(sub);
  const Eigen::VectorXd& l = es.eigenvalues();  // ascending
  int null = 0;
  while (null < m && !(l(null) > kUndeterminedShare * l(m - 1))) ++null;
  if (null == 0 && keep.size() == size_t(lay.size)) return;
  std::vector<bool> und(lay.size, false);
  for (int j = 0; j < null; ++j) {
    const Eigen::VectorXd u = es.eigenvectors().col(j).cwiseAbs();
    for (int a = 0; a < m; ++a) und[keep[a]] = und[keep[a]] || u(a) >= kNamedShare;
  }
  fit->undetermined = Describe(und, dead, lay);
  // The free directions, physical (equilibrated) back to block coordinates.
  Eigen::MatrixXd phys = Eigen::MatrixXd::Zero(lay.size, m - null);
  phys(keep, Eigen::all) = d.asDiagonal() * es.eigenvectors().rightCols(m - null);
  jp->model.free = t_inv * phys;
}

// One LM solve at the present weights; the own solver's first starts from the
// pass Identify made, and keeps its last system for the noise and covariance.
void SolveOnce(const JointFitOptions& opt, const ceres::Solver::Options& so,
               detail::JointSystem* first, JointProblem* jp, JointFit* fit) {
  const ScopeTimer t(&fit->lm_ms);
  ++fit->solves;
  if (opt.ceres_solver) {
    ceres::Solver::Summary summary;
    ceres::Solve(so, jp->problem.get(), &summary);
    fit->converged = summary.termination_type == ceres::CONVERGENCE;
    fit->iterations += static_cast<int>(summary.iterations.size()) - 1;
    return;
  }
  detail::JointModel& m = jp->model;
  m.inv_sigma = jp->inv_sigma;
  detail::JointLmResult r =
      detail::SolveJointLm(m, opt.max_iterations, {jp->k, jp->g, jp->f, jp->b},
                           fit->solves == 1 ? first : nullptr);
  fit->converged = r.converged;
  fit->iterations += r.iterations;
  jp->last = std::move(r.last);
}

// The LM solves, with the noise levels settled before and re-estimated in between.
// The solution keeps the weights its last solve had: the estimate after it differs
// by less than 1 % (or the rounds ran out), and the covariance is then that of the
// estimate those weights gave.
void Solve(std::span<const Posture> ps, const JointFitOptions& opt,
           std::span<const Vec3> targets, bool gradient, JointProblem* jp,
           JointFit* fit) {
  detail::JointModel& m = jp->model;
  m.postures = ps;
  m.used = jp->used;
  m.rot = jp->rot;
  m.target = targets;
  m.angles = jp->angles;
  m.gradient = gradient;
  m.inv_tmi_sigma = 1 / opt.tmi_sigma_nT;
  m.inv_gauge_sigma = 1 / opt.gauge_sigma_nT;
  for (int n = 0; n < kSensors; ++n) m.position[n] = SensorPosition(n, opt.baseline_m);
  ceres::Solver::Options so;
  if (opt.ceres_solver) {
    Build(ps, opt, jp, targets);
    so = SchurOptions(*jp, opt.max_iterations);
  }
  {
    const ScopeTimer t(&fit->noise_ms);
    SettleNoise(ps, opt, targets, jp);
  }
  // The own solver's first pass serves Identify and the first solve alike; the
  // Ceres oracle fits the full problem as it is.
  detail::JointSystem first;
  if (!opt.ceres_solver) {
    const ScopeTimer t(&fit->identify_ms);
    m.inv_sigma = jp->inv_sigma;
    first = detail::JointReduce(m, {jp->k, jp->g, jp->f, jp->b});
    Identify(ps, gradient, first.Information(), jp, fit);
  }
  std::array<double, kSensors> weights = jp->inv_sigma;
  for (int round = 0; round < opt.noise_rounds; ++round) {
    weights = jp->inv_sigma;
    SolveOnce(opt, so, &first, jp, fit);
    const ScopeTimer t(&fit->noise_ms);
    const NoiseSums sums =
        opt.ceres_solver ? SumsFor(ps, opt, *jp) : SumsFor(*jp->last, *jp);
    if (EstimateNoise(sums, jp) < 0.01) break;
  }
  jp->inv_sigma = weights;
}

}  // namespace

Result<JointFit> FitJoint(std::span<const Posture> ps, std::span<const double> weights,
                          const JointStart& start, const JointFitOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) return Error("invalid joint fit options: " + why);
  if (start.field.size() != ps.size() ||
      (!weights.empty() && weights.size() != ps.size())) {
    return Error("joint fit: start, weights and postures differ in count");
  }
  JointProblem jp;
  if (Status s = Start(ps, weights, start, &jp); !s) return Error(s.error());
  const bool gradient = jp.angles && opt.estimate_gradient;
  const std::vector<Vec3> targets(start.field.begin(), start.field.end());
  JointFit fit;
  Solve(ps, opt, targets, gradient, &jp, &fit);
  if (Status s = Finish(ps, start, opt, gradient, &jp, &fit); !s) return Error(s.error());
  return fit;
}

}  // namespace tensorcal::calib
