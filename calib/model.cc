// The sensor error model (docs/spec.md#the-sensor-error-model).
#include "calib/model.h"

#include <Eigen/Cholesky>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

namespace tensorcal::calib {

std::array<double, kSensorParams> SensorParams::ToArray() const {
  return {theta, phi, psi, c.x(), c.y(), c.z(), i.x(), i.y(), i.z(), alpha, beta, gamma};
}

SensorParams SensorParams::FromArray(const double* p) {
  SensorParams s;
  s.theta = p[0];
  s.phi = p[1];
  s.psi = p[2];
  s.c = Vec3(p[3], p[4], p[5]);
  s.i = Vec3(p[6], p[7], p[8]);
  s.alpha = p[9];
  s.beta = p[10];
  s.gamma = p[11];
  return s;
}

Mat3 Rx(double a) {
  Mat3 r;
  r << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
  return r;
}
Mat3 Ry(double a) {
  Mat3 r;
  r << std::cos(a), 0, std::sin(a), 0, 1, 0, -std::sin(a), 0, std::cos(a);
  return r;
}
Mat3 Rz(double a) {
  Mat3 r;
  r << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
  return r;
}

Mat3 AttitudeMatrix(double roll, double pitch, double yaw) {
  return Rz(yaw) * Ry(pitch) * Rx(roll);
}

Vec3 AttitudeAngles(const Mat3& r) {
  const double pitch = -std::asin(std::clamp(r(2, 0), -1.0, 1.0));
  const double roll = std::atan2(r(2, 1), r(2, 2));
  const double yaw = std::atan2(r(1, 0), r(0, 0));
  return {roll, pitch, yaw};
}

Vec3 EarthField(double total, double inclination, double declination) {
  return total * Vec3(std::cos(inclination) * std::cos(declination),
                      std::cos(inclination) * std::sin(declination),
                      std::sin(inclination));
}

Vec3 SensorPosition(int n, double baseline_m) {
  const double h = baseline_m / 2;
  const Vec3 pos[kSensors] = {{h, 0, 0}, {-h, 0, 0}, {0, h, 0}, {0, -h, 0}};
  return pos[n];
}

Mat3 Misalignment(const SensorParams& p) {
  return AttitudeMatrix(p.alpha, p.beta, p.gamma);
}

Mat3 CorrectionMatrix(const SensorParams& p) {
  const double kx = 1.0 / (p.c.x() * std::cos(p.phi) * std::cos(p.theta));
  const double ky = 1.0 / (p.c.y() * std::cos(p.psi));
  const double kz = 1.0 / p.c.z();
  const double m = -std::tan(p.theta);
  const double n = -std::tan(p.psi);
  const double g = (std::sin(p.theta) * std::sin(p.psi) * std::cos(p.phi) -
                    std::sin(p.phi) * std::cos(p.psi)) /
                   (std::cos(p.theta) * std::cos(p.psi) * std::cos(p.phi));
  Mat3 mm;
  mm << kx, m * ky, g * kz, 0, ky, n * kz, 0, 0, kz;
  return mm;
}

Mat3 CalibrationMatrix(const SensorParams& p) {
  return Misalignment(p) * CorrectionMatrix(p);
}

Vec3 Forward(const SensorParams& p, const Vec3& b) {
  Mat3 a;
  a << std::cos(p.theta) * std::cos(p.phi), std::sin(p.theta) * std::cos(p.phi),
      std::sin(p.phi), 0, std::cos(p.psi), std::sin(p.psi), 0, 0, 1;
  return p.c.asDiagonal() * a * Misalignment(p).transpose() * b + p.i;
}

Vec3 Correct(const SensorParams& p, const Vec3& r) {
  Vec3 out;
  const auto q = p.ToArray();
  CorrectT(q.data(), r.data(), out.data());
  return out;
}

SensorParams AtTemperature(const SensorParams& p, double dT) {
  SensorParams q = p;
  q.c = p.c.cwiseProduct(Vec3::Ones() + p.temp.scale_per_C * dT);
  q.i = p.i + p.temp.bias_nT_per_C * dT;
  return q;
}

SensorParams IntrinsicsFromM(const Mat3& mm) {
  const double kx = mm(0, 0), ky = mm(1, 1), kz = mm(2, 2);
  const double m = mm(0, 1) / ky;
  const double n = mm(1, 2) / kz;
  const double g = mm(0, 2) / kz;
  SensorParams p;
  p.theta = std::atan(-m);
  p.psi = std::atan(-n);
  p.phi = std::atan(std::cos(p.theta) * (std::tan(p.theta) * std::tan(p.psi) - g));
  p.c = Vec3(1.0 / (kx * std::cos(p.theta) * std::cos(p.phi)),
             1.0 / (ky * std::cos(p.psi)), 1.0 / kz);
  return p;
}

std::optional<SensorParams> Decompose(const Mat3& g, const Vec3& h) {
  const double det = g.determinant();
  if (!(det > 0.0) || !std::isfinite(det)) return std::nullopt;
  const Eigen::LLT<Mat3> llt(g.transpose() * g);
  if (llt.info() != Eigen::Success) return std::nullopt;
  const Mat3 mm = llt.matrixU();  // GᵀG = MᵀM, M upper triangular, positive diagonal
  const Mat3 t = g * mm.inverse();
  SensorParams p = IntrinsicsFromM(mm);
  p.i = -g.inverse() * h;
  const Vec3 angles = AttitudeAngles(t);
  p.alpha = angles.x();
  p.beta = angles.y();
  p.gamma = angles.z();
  return p;
}

double RotationAngle(const Mat3& ra, const Mat3& rb) {
  // atan2 of the skew and symmetric parts stays accurate for tiny angles, where
  // acos((trace − 1)/2) loses half the digits.
  const Mat3 d = ra * rb.transpose();
  const Vec3 axis(d(2, 1) - d(1, 2), d(0, 2) - d(2, 0), d(1, 0) - d(0, 1));
  return std::atan2(axis.norm() / 2.0, (d.trace() - 1.0) / 2.0);
}

}  // namespace tensorcal::calib
