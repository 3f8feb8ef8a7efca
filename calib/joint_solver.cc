// The joint fit's Levenberg–Marquardt solver: hand-written Jacobians of the
// bilinear model and Schur elimination of the posture fields.
//
// Per posture k the Jacobian splits into J_θ (the ≤ 56 global parameters) and
// J_b (its own field, 3 columns). The damped normal equations
//   [U + λD_U   W_k  ] [δθ ]   [−g_θ ]
//   [W_kᵀ       V_k  ] [δb_k] = [−g_bk]
// reduce to (U + λD_U − Σ_k W_k·V_k⁻¹·W_kᵀ)·δθ = −g_θ + Σ_k W_k·V_k⁻¹·g_bk, and
// then δb_k = −V_k⁻¹·(g_bk + W_kᵀ·δθ). Only the global parameters are damped: V_k
// is definite by itself (V_k ≥ σ_gauge⁻²·I), and undamped it leaves the reduced
// system independent of λ, so one pass over the postures per step serves both
// the trial's cost and, when the step is accepted, the next step's system.
//
// The pass does not form W_k (56×3) or its products. The model is bilinear: the
// sensor residual is linear in K and i with ∂r_a/∂K_ac = −w·z_c, z = (field at the
// sensor, 1), and ∂r/∂b = −w·K is the same for every posture. So W_k's sensor rows
// are w²·(K ⊗ z): with the field at sensor n written b + Σ_m x_n,m·u_m (u_m =
// Rᵀ·G·R·e_m, x_n,m the sensor's coordinates), every z_n is a fixed linear map of
// one vector y = (b, u_m…, 1), and Σ_k W·V⁻¹·Wᵀ over the sensor rows is a fixed
// map of Σ_k V_k⁻¹ ⊗ y·yᵀ (6 × 55 numbers with a gradient, 6 × 10 without),
// applied once per pass. The gradient and gauge rows are few and formed directly.
//
// The residuals and their Jacobians are those of calib/joint_costs.h, which the
// Ceres solve uses too.
#include "calib/joint_solver.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "calib/dense_lm.h"

namespace tensorcal::calib::detail {
namespace {

constexpr int kMaxAxes = 3;
constexpr int kMaxY = 4 + 3 * kMaxAxes;
constexpr int kMaxPacked = kMaxY * (kMaxY + 1) / 2;
constexpr int kGrad = kJointGradientParams;
using namespace lm_step;  // NOLINT: Ceres' step control (dense_lm.h)
// LmOptions of ceres_util.h, as the joint fit set them: the same stopping rules.
constexpr double kFunctionTolerance = 1e-10;
constexpr double kGradientTolerance = 1e-12;
constexpr double kParameterTolerance = 1e-10;

using Mat53 = Eigen::Matrix<double, kGrad, 3>;
using Mat55 = Eigen::Matrix<double, kGrad, kGrad>;
using Vec5 = Eigen::Matrix<double, kGrad, 1>;

struct Layout {
  int g = -1, f = -1, size = kSensors * kSensorParams;
  explicit Layout(const JointModel& m) {
    if (m.gradient) {
      g = size;
      size += kGrad;
    }
    if (m.angles) {
      f = size;
      size += 3;
    }
  }
};

// The packed index of (a, b), a ≤ b, in an upper triangle of order n.
constexpr int Packed(int a, int b, int n) { return a * n - a * (a - 1) / 2 + (b - a); }
// V⁻¹'s six distinct entries: (0,0) (0,1) (0,2) (1,1) (1,2) (2,2).
constexpr int kSym[3][3] = {{0, 1, 2}, {1, 3, 4}, {2, 4, 5}};

// What every posture's terms share in a pass at one point: the forward maps and
// weights, the products of them no posture changes, and the layout of y.
struct PassConstants {
  Layout lay;
  std::array<Mat3, kSensors> k, ktk;  // K_n and K_nᵀ·K_n
  std::array<Vec3, kSensors> i;
  std::array<double, kSensors> w{};
  Mat3 c;   // Σ_n w_n²·K_nᵀK_n + σ_g⁻²·I: every V_k but its TMI term
  Mat3 gl;  // the gradient in L
  Mat3 df = Mat3::Zero();  // δG of a trial step (TrialPass), for W_kᵀ·δθ
  int axes = 0;            // position coordinates some sensor has
  std::array<int, kMaxAxes> axis{};
  std::array<std::array<double, kMaxAxes>, kSensors> x{};  // x_n along them
  int ny = 4;                    // y = (b, u_m per axis when G ≠ 0, 1)
  std::array<Mat3, kMaxAxes> n;  // Σ_n w_n²·x_n,m·K_nᵀK_n: W_k's gradient rows
  // Σ_n w_n²·x_n,m·x_n,m'·K_nᵀK_n (m ≤ m'), and whether it is zero (on the planar
  // cross no sensor has two coordinates).
  std::array<std::array<Mat3, kMaxAxes>, kMaxAxes> o;
  std::array<std::array<bool, kMaxAxes>, kMaxAxes> o_zero{};
  PassConstants(const JointModel& m, const JointUnknowns& u);
};

PassConstants::PassConstants(const JointModel& m, const JointUnknowns& u) : lay(m) {
  const double ig = m.inv_gauge_sigma;
  c = ig * ig * Mat3::Identity();
  for (int s = 0; s < kSensors; ++s) {
    k[s] = Eigen::Map<const RowMajor3>(u.k[s].data());
    i[s] = Vec3(u.k[s][9], u.k[s][10], u.k[s][11]);
    w[s] = m.inv_sigma[s];
    ktk[s] = k[s].transpose() * k[s];
    c += w[s] * w[s] * ktk[s];
  }
  gl = GradientMatrix(u.g.data());
  for (int a = 0; a < 3; ++a) {
    bool used = false;
    for (int s = 0; s < kSensors; ++s) used = used || m.position[s][a] != 0;
    if (!used) continue;
    for (int s = 0; s < kSensors; ++s) x[s][axes] = m.position[s][a];
    n[axes].setZero();
    for (int s = 0; s < kSensors; ++s) n[axes] += w[s] * w[s] * x[s][axes] * ktk[s];
    axis[axes++] = a;
  }
  for (int a = 0; a < axes; ++a) {
    for (int b = a; b < axes; ++b) {
      o[a][b].setZero();
      for (int s = 0; s < kSensors; ++s)
        o[a][b] += w[s] * w[s] * x[s][a] * x[s][b] * ktk[s];
      o_zero[a][b] = o[a][b].isZero(0);
    }
  }
  if (!gl.isZero(0)) ny = 4 + 3 * axes;
}

// One posture at the pass's point.
struct PostureState {
  std::array<Vec3, kSensors> s;    // the field at each sensor
  std::array<Vec3, kSensors> r;    // the weighted residuals
  std::array<Vec3, kSensors> ktr;  // K_nᵀ·r_n
  std::array<Vec3, kMaxAxes> u;    // Rᵀ·G·R·e_m
  Vec3 gb, q, rg;                  // g_b, V⁻¹·g_b, the gauge residual
  Mat3 p;                          // V⁻¹
  double cost = 0;
  std::array<double, kMaxY> y{};
};

// Posture j's residuals, field gradient g_b and V⁻¹ at the pass's point.
void Linearize(const JointModel& m, const JointUnknowns& x, const PassConstants& pc,
               size_t j, PostureState* t) {
  const Mat3& rot = m.rot[j];
  const Vec3& b = x.b[j];
  const Posture& ps = m.postures[m.used[j]];
  for (int a = 0; a < pc.axes; ++a)
    t->u[a] = rot.transpose() * (pc.gl * rot.col(pc.axis[a]));
  t->gb.setZero();
  t->cost = 0;
  for (int n = 0; n < kSensors; ++n) {
    Vec3 s = b;
    for (int a = 0; a < pc.axes; ++a) s += pc.x[n][a] * t->u[a];
    t->s[n] = s;
    t->r[n] = pc.w[n] * (ps.raw[n] - pc.k[n] * s - pc.i[n]);
    t->ktr[n] = pc.k[n].transpose() * t->r[n];
    t->cost += 0.5 * t->r[n].squaredNorm();
    t->gb -= pc.w[n] * t->ktr[n];
  }
  Vec3 jt;
  const double rt = TmiTerm(b, ps.tmi, m.inv_tmi_sigma, &jt);
  const Vec3 to = m.angles ? Vec3(rot.transpose() * x.f) : m.target[m.used[j]];
  t->rg = GaugeTerm(b, to, m.inv_gauge_sigma);
  t->cost += 0.5 * (rt * rt + t->rg.squaredNorm());
  t->gb += jt * rt + m.inv_gauge_sigma * t->rg;
  t->p = (pc.c + jt * jt.transpose()).inverse();  // V ≥ σ_g⁻²·I: definite
  t->q = t->p * t->gb;
  for (int a = 0; a < 3; ++a) t->y[a] = b[a];
  if (pc.ny > 4) {
    for (int a = 0; a < pc.axes; ++a) {
      for (int d = 0; d < 3; ++d) t->y[3 + 3 * a + d] = t->u[a][d];
    }
  }
  t->y[pc.ny - 1] = 1;
}

// The sums of one pass, from which Assemble forms the system.
struct Sums {
  double cost = 0, max_gb = 0;
  std::array<double, 6 * kMaxPacked> ty{};  // Σ V⁻¹ ⊗ y·yᵀ (V⁻¹'s 6, packed y·yᵀ)
  std::array<double, kMaxPacked> yy{};  // Σ y·yᵀ
  Eigen::Matrix<double, 3, kMaxY> qy = Eigen::Matrix<double, 3, kMaxY>::Zero();
  std::array<Eigen::Matrix<double, 4, 3>, kSensors> zr;  // Σ z_n·r_nᵀ
  std::array<std::array<Mat35, 4>, kSensors> zl;         // Σ z_n,c·Λ_n
  Mat55 ugg = Mat55::Zero(), sgg = Mat55::Zero();
  Vec5 gg = Vec5::Zero(), eg = Vec5::Zero();
  Eigen::Matrix<double, 3 * kGrad, kMaxY> sgy;  // Σ (W_g·V⁻¹)(p, i)·y, rows 3p + i
  Mat3 sff = Mat3::Zero();                      // Σ R·V⁻¹·Rᵀ
  Eigen::Matrix<double, 3, kGrad> sfg = Eigen::Matrix<double, 3, kGrad>::Zero();
  Eigen::Matrix<double, 9, kMaxY> sfy;  // Σ (R·V⁻¹)(f, i)·y, rows 3f + i
  Vec3 ef = Vec3::Zero(), gf = Vec3::Zero();
  Mat3 p_sum = Mat3::Zero();
  std::array<double, kSensors> rss{};
  Sums() {
    for (auto& z : zr) z.setZero();
    for (auto& zs : zl) {
      for (Mat35& z : zs) z.setZero();
    }
    sgy.setZero();
    sfy.setZero();
  }
};

// The field-side sums: V⁻¹ ⊗ y·yᵀ, y·yᵀ, q·yᵀ, z·rᵀ and the noise levels'.
void AddFieldSums(const PassConstants& pc, const PostureState& t, Sums* acc) {
  const int ny = pc.ny;
  std::array<double, kMaxPacked> yy;
  int o = 0;
  for (int a = 0; a < ny; ++a) {
    for (int b = a; b < ny; ++b) yy[o++] = t.y[a] * t.y[b];
  }
  const double pv[6] = {t.p(0, 0), t.p(0, 1), t.p(0, 2), t.p(1, 1), t.p(1, 2), t.p(2, 2)};
  for (int e = 0; e < o; ++e) acc->yy[e] += yy[e];
  for (int v = 0; v < 6; ++v) {
    double* ty = &acc->ty[v * kMaxPacked];
    for (int e = 0; e < o; ++e) ty[e] += pv[v] * yy[e];
  }
  for (int a = 0; a < ny; ++a) acc->qy.col(a) += t.y[a] * t.q;
  for (int n = 0; n < kSensors; ++n) {
    const Eigen::Vector4d z(t.s[n].x(), t.s[n].y(), t.s[n].z(), 1.0);
    acc->zr[n].noalias() += z * t.r[n].transpose();
    acc->rss[n] += t.r[n].squaredNorm() / (pc.w[n] * pc.w[n]);
  }
  acc->p_sum += t.p;
  acc->cost += t.cost;
  acc->max_gb = std::max(acc->max_gb, t.gb.lpNorm<Eigen::Infinity>());
}

// W_k's gradient rows, W_g = Σ_m Λ_mᵀ·N_m, and the gradient's sums. With
// Λ_n = Σ_m x_n,m·Λ_m (Λ_m = ∂(Rᵀ·G·R·e_m)/∂g) every sum over the sensors is one
// over the position axes with the weights' products of PassConstants.
void AddGradientSums(const PassConstants& pc, const Mat3& rot, const PostureState& t,
                     Mat53* wg, Sums* acc) {
  std::array<Mat35, kMaxAxes> lam;
  wg->setZero();
  for (int a = 0; a < pc.axes; ++a) {
    lam[a] = GradientLever(rot, rot.col(pc.axis[a]));
    wg->noalias() += lam[a].transpose() * pc.n[a];
    Vec3 v = Vec3::Zero();
    for (int n = 0; n < kSensors; ++n) {
      if (pc.x[n][a] == 0) continue;
      v += pc.w[n] * pc.x[n][a] * t.ktr[n];
      const Eigen::Vector4d z(t.s[n].x(), t.s[n].y(), t.s[n].z(), 1.0);
      for (int c = 0; c < 4; ++c) acc->zl[n][c] += (z(c) * pc.x[n][a]) * lam[a];
    }
    acc->gg.noalias() -= lam[a].transpose() * v;
  }
  for (int a = 0; a < pc.axes; ++a) {
    for (int b = a; b < pc.axes; ++b) {
      if (pc.o_zero[a][b]) continue;
      const Mat55 q = lam[a].transpose() * (pc.o[a][b] * lam[b]);
      acc->ugg += q;
      if (b != a) acc->ugg += q.transpose();
    }
  }
  const Mat53 wp = *wg * t.p;
  acc->sgg.noalias() += wp * wg->transpose();
  acc->eg.noalias() += *wg * t.q;
  for (int a = 0; a < pc.ny; ++a) {
    for (int p = 0; p < kGrad; ++p) {
      for (int i = 0; i < 3; ++i) acc->sgy(3 * p + i, a) += wp(p, i) * t.y[a];
    }
  }
}

// The gauge field's sums (with angles); W_k's f rows are −σ_g⁻²·R.
void AddGaugeSums(const PassConstants& pc, const JointModel& m, const Mat3& rot,
                  const PostureState& t, const Mat53* wg, Sums* acc) {
  const Mat3 rp = rot * t.p;
  acc->sff.noalias() += rp * rot.transpose();
  if (wg) acc->sfg.noalias() += rp * wg->transpose();
  for (int a = 0; a < pc.ny; ++a) {
    for (int f = 0; f < 3; ++f) {
      for (int i = 0; i < 3; ++i) acc->sfy(3 * f + i, a) += rp(f, i) * t.y[a];
    }
  }
  acc->ef.noalias() += rot * t.q;
  acc->gf.noalias() -= m.inv_gauge_sigma * (rot * t.rg);
}

void AddPosture(const JointModel& m, const PassConstants& pc, size_t j,
                const PostureState& t, Sums* acc) {
  AddFieldSums(pc, t, acc);
  Mat53 wg;
  if (pc.lay.g >= 0) AddGradientSums(pc, m.rot[j], t, &wg, acc);
  if (pc.lay.f >= 0) AddGaugeSums(pc, m, m.rot[j], t, pc.lay.g >= 0 ? &wg : nullptr, acc);
}

// X: row (sensor n, a, c) of W's sensor rows as a map of the vector (i, y_α):
// W_k(row, i) = Σ_α X(row, 3·α + i)… stored with column i·ny + α.
Eigen::MatrixXd SensorMap(const PassConstants& pc) {
  const int ny = pc.ny;
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(kSensors * kSensorParams, 3 * ny);
  for (int n = 0; n < kSensors; ++n) {
    const double w2 = pc.w[n] * pc.w[n];
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 4; ++c) {
        const int row = n * kSensorParams + BlockIndex(a, c);
        for (int i = 0; i < 3; ++i) {
          const double kw = w2 * pc.k[n](a, i);
          if (c == 3) {
            x(row, i * ny + ny - 1) = kw;
            continue;
          }
          x(row, i * ny + c) = kw;
          if (ny == 4) continue;
          for (int m = 0; m < pc.axes; ++m)
            x(row, i * ny + 3 + 3 * m + c) = kw * pc.x[n][m];
        }
      }
    }
  }
  return x;
}

// y's map into z_n = (field at sensor n, 1): z_n = B_n·y.
Eigen::Matrix<double, 4, Eigen::Dynamic, 0, 4, kMaxY> ZMap(const PassConstants& pc,
                                                           int n) {
  Eigen::Matrix<double, 4, Eigen::Dynamic, 0, 4, kMaxY> bn =
      Eigen::MatrixXd::Zero(4, pc.ny);
  for (int c = 0; c < 3; ++c) {
    bn(c, c) = 1;
    if (pc.ny == 4) continue;
    for (int m = 0; m < pc.axes; ++m) bn(c, 3 + 3 * m + c) = pc.x[n][m];
  }
  bn(3, pc.ny - 1) = 1;
  return bn;
}

// The sensors' blocks of U, g, S and e from the sums.
void AssembleSensors(const PassConstants& pc, const Sums& acc,
                     const Eigen::MatrixXd& xmap, JointSystem* r) {
  const int ny = pc.ny, ks = kSensors * kSensorParams;
  Eigen::MatrixXd ty(3 * ny, 3 * ny), yy(ny, ny);
  for (int a = 0; a < ny; ++a) {
    for (int b = 0; b < ny; ++b) {
      const int e = Packed(std::min(a, b), std::max(a, b), ny);
      yy(a, b) = acc.yy[e];
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j)
          ty(i * ny + a, j * ny + b) = acc.ty[kSym[i][j] * kMaxPacked + e];
      }
    }
  }
  r->s.topLeftCorner(ks, ks).noalias() = xmap * ty * xmap.transpose();
  Eigen::VectorXd qy(3 * ny);
  for (int i = 0; i < 3; ++i) qy.segment(i * ny, ny) = acc.qy.row(i).head(ny).transpose();
  r->e.head(ks).noalias() = xmap * qy;
  for (int n = 0; n < kSensors; ++n) {
    const auto bn = ZMap(pc, n);
    const Eigen::Matrix4d z = pc.w[n] * pc.w[n] * bn * yy * bn.transpose();
    const int o = n * kSensorParams;
    for (int a = 0; a < 3; ++a) {
      for (int c = 0; c < 4; ++c) {
        r->g(o + BlockIndex(a, c)) = -pc.w[n] * acc.zr[n](c, a);
        for (int d = 0; d < 4; ++d)
          r->u(o + BlockIndex(a, c), o + BlockIndex(a, d)) = z(c, d);
      }
    }
  }
}

// The gradient's blocks of U, g, S and e.
void AssembleGradient(const PassConstants& pc, const Sums& acc,
                      const Eigen::MatrixXd& xmap, JointSystem* r) {
  const int g = pc.lay.g, ny = pc.ny, ks = kSensors * kSensorParams;
  for (int n = 0; n < kSensors; ++n) {
    const int o = n * kSensorParams;
    for (int c = 0; c < 4; ++c) {
      const Mat35 kz = pc.w[n] * pc.w[n] * pc.k[n] * acc.zl[n][c];
      for (int a = 0; a < 3; ++a)
        r->u.block<1, kGrad>(o + BlockIndex(a, c), g) = kz.row(a);
    }
  }
  r->u.block(g, 0, kGrad, ks) = r->u.block(0, g, ks, kGrad).transpose();
  r->u.block<kGrad, kGrad>(g, g) = acc.ugg;
  r->g.segment<kGrad>(g) = acc.gg;
  Eigen::MatrixXd sgy(kGrad, 3 * ny);
  for (int p = 0; p < kGrad; ++p) {
    for (int i = 0; i < 3; ++i)
      sgy.block(p, i * ny, 1, ny) = acc.sgy.row(3 * p + i).head(ny);
  }
  r->s.block(g, 0, kGrad, ks).noalias() = sgy * xmap.transpose();
  r->s.block(0, g, ks, kGrad) = r->s.block(g, 0, kGrad, ks).transpose();
  r->s.block<kGrad, kGrad>(g, g) = acc.sgg;
  r->e.segment<kGrad>(g) = acc.eg;
}

// The gauge field's blocks: W_k's f rows are −σ_g⁻²·R, so its S and e are the
// sums' with that factor.
void AssembleGauge(const PassConstants& pc, const Sums& acc, const Eigen::MatrixXd& xmap,
                   size_t postures, double ig, JointSystem* r) {
  const int f = pc.lay.f, ny = pc.ny, ks = kSensors * kSensorParams;
  const double w = -ig * ig;
  r->u.block<3, 3>(f, f) = ig * ig * double(postures) * Mat3::Identity();
  r->g.segment<3>(f) = acc.gf;
  Eigen::MatrixXd sfy(3, 3 * ny);
  for (int a = 0; a < 3; ++a) {
    for (int i = 0; i < 3; ++i)
      sfy.block(a, i * ny, 1, ny) = acc.sfy.row(3 * a + i).head(ny);
  }
  r->s.block(f, 0, 3, ks).noalias() = w * sfy * xmap.transpose();
  r->s.block(0, f, ks, 3) = r->s.block(f, 0, 3, ks).transpose();
  r->s.block<3, 3>(f, f) = w * w * acc.sff;
  if (pc.lay.g >= 0) {
    r->s.block<3, kGrad>(f, pc.lay.g) = w * acc.sfg;
    r->s.block<kGrad, 3>(pc.lay.g, f) = w * acc.sfg.transpose();
  }
  r->e.segment<3>(f) = w * acc.ef;
}

JointSystem Assemble(const JointModel& m, const PassConstants& pc, const Sums& acc) {
  JointSystem r;
  const int size = pc.lay.size;
  r.u.setZero(size, size);
  r.s.setZero(size, size);
  r.g.setZero(size);
  r.e.setZero(size);
  const Eigen::MatrixXd xmap = SensorMap(pc);
  AssembleSensors(pc, acc, xmap, &r);
  if (pc.lay.g >= 0) AssembleGradient(pc, acc, xmap, &r);
  if (pc.lay.f >= 0) AssembleGauge(pc, acc, xmap, m.used.size(), m.inv_gauge_sigma, &r);
  r.cost = acc.cost;
  r.max_gradient = std::max(acc.max_gb, r.g.lpNorm<Eigen::Infinity>());
  r.rss = acc.rss;
  r.v_inv_sum = acc.p_sum;
  return r;
}

double DampingOf(double diagonal) {
  return std::clamp(diagonal, kMinDiagonal, kMaxDiagonal);
}

// Solves the damped reduced system, within the span of `free` when it has
// columns; false when it is not positive definite. Confined to a subspace the
// step is that subspace's own LM step, so the predicted decrease keeps its form.
bool GlobalStep(const JointSystem& r, const Eigen::MatrixXd& free, double lambda,
                Eigen::VectorXd* dtheta) {
  Eigen::MatrixXd s = r.u - r.s;
  for (int c = 0; c < s.rows(); ++c) s(c, c) += lambda * DampingOf(r.u(c, c));
  if (free.cols() > 0) {
    const Eigen::MatrixXd sf = free.transpose() * s * free;
    const Eigen::LLT<Eigen::MatrixXd> llt(sf);
    if (llt.info() != Eigen::Success) return false;
    *dtheta = free * llt.solve(free.transpose() * (r.e - r.g));
    return dtheta->allFinite();
  }
  const Eigen::LLT<Eigen::MatrixXd> llt(s);
  if (llt.info() != Eigen::Success) return false;
  *dtheta = llt.solve(r.e - r.g);
  return dtheta->allFinite();
}

// A trial step: its unknowns, its cost and, for when it is accepted, its system.
struct Trial {
  std::array<JointSensorBlock, kSensors> k;
  std::array<double, kGrad> g;
  Vec3 f;
  std::vector<Vec3> b;
  JointSystem system;
  double model_decrease = 0;  // the linearised model's predicted decrease
  double step_norm2 = 0, x_norm2 = 0;
};

// The trial's global parameters: x's moved by δθ.
void MoveGlobals(const Layout& lay, const JointUnknowns& x, const Eigen::VectorXd& d,
                 Trial* t) {
  t->k = x.k;
  t->g = x.g;
  t->f = x.f;
  for (int n = 0; n < kSensors; ++n) {
    for (int p = 0; p < kSensorParams; ++p) t->k[n][p] += d(n * kSensorParams + p);
  }
  if (lay.g >= 0) {
    for (int p = 0; p < kGrad; ++p) t->g[p] += d(lay.g + p);
  }
  if (lay.f >= 0) t->f += d.segment<3>(lay.f);
}

// W_kᵀ·δθ: the change δθ makes to posture j's field gradient, per unit field.
Vec3 WTransposeStep(const JointModel& m, const PassConstants& pc, size_t j,
                    const PostureState& t, const Eigen::VectorXd& d) {
  Vec3 out = Vec3::Zero();
  for (int n = 0; n < kSensors; ++n) {
    const double* dk = d.data() + n * kSensorParams;
    const Vec3 dz =
        Eigen::Map<const RowMajor3>(dk) * t.s[n] + Vec3(dk[9], dk[10], dk[11]);
    out.noalias() += pc.w[n] * pc.w[n] * (pc.k[n].transpose() * dz);
  }
  const Mat3& rot = m.rot[j];
  if (pc.lay.g >= 0) {
    for (int a = 0; a < pc.axes; ++a)
      out.noalias() += pc.n[a] * (rot.transpose() * (pc.df * rot.col(pc.axis[a])));
  }
  if (pc.lay.f >= 0) {
    const double ig = m.inv_gauge_sigma;
    out.noalias() -= ig * ig * (rot.transpose() * d.segment<3>(pc.lay.f));
  }
  return out;
}

// Back-substitutes the fields' steps, and evaluates the trial point and its system
// in the same pass.
void TrialPass(const JointModel& m, const JointUnknowns& x, const JointSystem& r,
               double lambda, const Eigen::VectorXd& dtheta, Trial* t) {
  PassConstants at_x(m, x);
  if (at_x.lay.g >= 0) at_x.df = GradientMatrix(dtheta.data() + at_x.lay.g);
  MoveGlobals(at_x.lay, x, dtheta, t);
  t->b.resize(x.b.size());
  const JointUnknowns tx{t->k, t->g, t->f, t->b};
  const PassConstants at_t(m, tx);
  double decrease = -0.5 * r.g.dot(dtheta);
  for (int c = 0; c < at_x.lay.size; ++c)
    decrease += 0.5 * lambda * DampingOf(r.u(c, c)) * dtheta(c) * dtheta(c);
  t->step_norm2 = dtheta.squaredNorm();
  t->x_norm2 = 0;
  Sums acc;
  PostureState ps;
  for (size_t j = 0; j < m.used.size(); ++j) {
    Linearize(m, x, at_x, j, &ps);
    const Vec3 db = -(ps.p * (ps.gb + WTransposeStep(m, at_x, j, ps, dtheta)));
    t->b[j] = x.b[j] + db;
    decrease -= 0.5 * ps.gb.dot(db);
    t->step_norm2 += db.squaredNorm();
    t->x_norm2 += x.b[j].squaredNorm();
    Linearize(m, tx, at_t, j, &ps);
    AddPosture(m, at_t, j, ps, &acc);
  }
  t->system = Assemble(m, at_t, acc);
  t->model_decrease = decrease;
}

void Accept(Trial* t, JointUnknowns x, JointSystem* r) {
  x.k = t->k;
  x.g = t->g;
  x.f = t->f;
  x.b.swap(t->b);
  *r = std::move(t->system);
}

}  // namespace

int JointGlobalSize(const JointModel& m) { return Layout(m).size; }

JointSystem JointReduce(const JointModel& m, JointUnknowns x) {
  const PassConstants pc(m, x);
  Sums acc;
  PostureState ps;
  for (size_t j = 0; j < m.used.size(); ++j) {
    Linearize(m, x, pc, j, &ps);
    AddPosture(m, pc, j, ps, &acc);
  }
  return Assemble(m, pc, acc);
}

JointLmResult SolveJointLm(const JointModel& m, int max_iterations, JointUnknowns x,
                           JointSystem* start) {
  JointLmResult res;
  double lambda = kInitialLambda, nu = 2;
  JointSystem& r = res.last;
  r = start ? std::move(*start) : JointReduce(m, x);
  Trial t;
  Eigen::VectorXd dtheta;
  res.cost = r.cost;
  while (res.iterations < max_iterations) {
    if (r.max_gradient <= kGradientTolerance) {
      res.converged = true;
      return res;
    }
    ++res.iterations;
    const bool solved = GlobalStep(r, m.free, lambda, &dtheta);
    if (solved) TrialPass(m, x, r, lambda, dtheta, &t);
    const double cost = solved ? t.system.cost : 0;
    const double actual = solved ? res.cost - cost : 0;
    const double rho = solved && t.model_decrease > 0 ? actual / t.model_decrease : -1;
    // As Ceres, the tolerances are tested on every trial, before its acceptance:
    // at the optimum of a large problem the predicted decrease is below the
    // rounding of the cost's sum, and ρ is noise.
    const bool done =
        solved && std::isfinite(cost) &&
        (std::abs(actual) <= kFunctionTolerance * res.cost ||
         std::sqrt(t.step_norm2) <=
             kParameterTolerance *
                 (std::sqrt(t.x_norm2 + x.f.squaredNorm()) + kParameterTolerance));
    if (done || (rho > kMinRelativeDecrease && std::isfinite(cost))) {
      if (actual > 0 || rho > kMinRelativeDecrease) {
        Accept(&t, x, &r);
        res.cost = cost;
      }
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
  }
  return res;
}

Eigen::MatrixXd JointReducedInformation(const JointModel& m, JointUnknowns x) {
  return JointReduce(m, x).Information();
}

}  // namespace tensorcal::calib::detail
