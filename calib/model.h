// The sensor error model of docs/spec.md#the-sensor-error-model: parameters, forward
// model, correction, decomposition.
//
// A triaxial fluxgate reads r = C·A·Tᵀ·b + i for a field b in the platform frame P.
// Calibration inverts it: b̂ = T·M·(r − i), M = (C·A)⁻¹ (upper triangular).
//
//   SensorParams p = SensorParams::Ideal();
//   p.c = {1.01, 0.99, 1.0};
//   Eigen::Vector3d r = Forward(p, b);          // what the sensor reads
//   Eigen::Vector3d b_hat = Correct(p, r);      // == b up to rounding
//
// Angles are held in radians here; the files (docs/formats.md#calibration-json) use
// degrees, and the conversion happens only in formats/. A common mistake is to mix the
// two: every member that is an angle says so in its comment.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <string>

namespace tensorcal::calib {

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDeg = kPi / 180.0;
inline constexpr int kSensors = 4;
inline constexpr int kSensorParams = 12;

// How one sensor drifts with temperature (docs/spec.md#the-sensor-error-model). At
// temperature T, with T₀ the calibration's reference temperature
// (Calibration::temperature):
//   c(T) = c ∘ (1 + scale_per_C·(T − T₀)),   i(T) = i + bias_nT_per_C·(T − T₀);
// the angles do not depend on T. All zero: the model without temperature exactly.
struct TemperatureCoeffs {
  Vec3 scale_per_C = Vec3::Zero();  // relative scale change per °C, 1/°C (files: ppm/°C)
  Vec3 bias_nT_per_C = Vec3::Zero();  // bias change per °C, nT/°C
  bool IsZero() const { return scale_per_C.isZero(0) && bias_nT_per_C.isZero(0); }
};

// The 12 error parameters of one sensor (docs/spec.md#the-sensor-error-model), in file
// order, and its temperature coefficients (not among the 12: ToArray leaves them out).
struct SensorParams {
  double theta = 0.0;      // non-orthogonality θ, rad
  double phi = 0.0;        // non-orthogonality φ, rad
  double psi = 0.0;        // non-orthogonality ψ, rad
  Vec3 c = Vec3::Ones();   // scale factors cx, cy, cz (dimensionless)
  Vec3 i = Vec3::Zero();   // biases ix, iy, iz, nT
  double alpha = 0.0;      // misalignment roll α, rad
  double beta = 0.0;       // misalignment pitch β, rad
  double gamma = 0.0;      // misalignment yaw γ, rad
  TemperatureCoeffs temp;  // drift with temperature; zero: none

  static SensorParams Ideal() { return {}; }
  std::array<double, kSensorParams> ToArray() const;
  static SensorParams FromArray(const double* p);
};

// The 12 parameters in file order (SensorParams::ToArray's): the one table of
// their names, file keys (calibration.json, scenario TOML), symbols and units.
struct ParamInfo {
  const char* name;      // "theta"
  const char* file_key;  // "theta_deg": in the unit of the files
  const char* symbol;    // "θ" (the report)
  const char* unit;      // "°", "" or "nT": angles in files are degrees
  bool angle;            // radians in memory
};
inline constexpr std::array<ParamInfo, kSensorParams> kParams = {{
    {"theta", "theta_deg", "θ", "°", true},
    {"phi", "phi_deg", "φ", "°", true},
    {"psi", "psi_deg", "ψ", "°", true},
    {"cx", "cx", "cx", "", false},
    {"cy", "cy", "cy", "", false},
    {"cz", "cz", "cz", "", false},
    {"ix", "ix_nT", "ix", "nT", false},
    {"iy", "iy_nT", "iy", "nT", false},
    {"iz", "iz_nT", "iz", "nT", false},
    {"alpha", "alpha_deg", "α", "°", true},
    {"beta", "beta_deg", "β", "°", true},
    {"gamma", "gamma_deg", "γ", "°", true},
}};
inline constexpr std::array<const char*, kSensorParams> kParamNames = [] {
  std::array<const char*, kSensorParams> names{};
  for (int k = 0; k < kSensorParams; ++k) names[k] = kParams[k].name;
  return names;
}();
inline constexpr bool IsAngleParam(int k) { return kParams[k].angle; }

// Active right-handed rotations (docs/spec.md#frames-and-geometry).
Mat3 Rx(double a);
Mat3 Ry(double a);
Mat3 Rz(double a);
// R = Rz(yaw)·Ry(pitch)·Rx(roll): platform frame P to the level frame L.
Mat3 AttitudeMatrix(double roll, double pitch, double yaw);
// Inverse of AttitudeMatrix (roll, pitch, yaw), pitch in [−π/2, π/2].
Vec3 AttitudeAngles(const Mat3& r);
// Earth field in L from total F (nT), inclination and declination (rad).
Vec3 EarthField(double total, double inclination, double declination);

// Sensor n's (0-based) position in P on the planar cross
// (docs/spec.md#frames-and-geometry), m.
Vec3 SensorPosition(int n, double baseline_m);

// Misalignment rotation T = Rz(γ)·Ry(β)·Rx(α).
Mat3 Misalignment(const SensorParams& p);
// Correction matrix M = (C·A)⁻¹ in the closed form (docs/spec.md#the-sensor-error-model).
Mat3 CorrectionMatrix(const SensorParams& p);
// G = T·M, so that b̂ = G·(r − i).
Mat3 CalibrationMatrix(const SensorParams& p);

Vec3 Forward(const SensorParams& p, const Vec3& b);
Vec3 Correct(const SensorParams& p, const Vec3& r);

// The sensor's parameters dT = T − T₀ °C away from the reference temperature:
// c and i moved by the temperature coefficients (which the result keeps).
SensorParams AtTemperature(const SensorParams& p, double dT);

// Parameters from an upper-triangular M with positive diagonal (T = I).
SensorParams IntrinsicsFromM(const Mat3& m);

// Decomposes the affine map b̂ = G·r + h into the 12 parameters
// (docs/spec.md#the-12-parameter-fit): M = upper Cholesky factor of GᵀG, T = G·M⁻¹, i =
// −G⁻¹h. Returns nullopt when det G ≤ 0 (a reflection: an axis wired with the wrong sign)
// or G is singular.
std::optional<SensorParams> Decompose(const Mat3& g, const Vec3& h);

// Angle (rad) of the rotation Ra·Rbᵀ; 0 when the two rotations are equal.
double RotationAngle(const Mat3& ra, const Mat3& rb);

// Templated G = T·M (row-major g[9]) from p in SensorParams::ToArray order, for
// Ceres functors: computing it once per residual block keeps the trigonometry
// out of the per-posture loop.
template <typename T>
void CalibrationMatrixT(const T* p, T* g) {
  using std::cos;
  using std::sin;
  using std::tan;
  const T ct = cos(p[0]), cf = cos(p[1]), cp = cos(p[2]);
  const T kx = T(1) / (p[3] * cf * ct);
  const T ky = T(1) / (p[4] * cp);
  const T kz = T(1) / p[5];
  const T m = -tan(p[0]);
  const T n = -tan(p[2]);
  const T gg = (sin(p[0]) * sin(p[2]) * cf - sin(p[1]) * cp) / (ct * cp * cf);
  // M = [[kx, m·ky, g·kz], [0, ky, n·kz], [0, 0, kz]]
  const T m00 = kx, m01 = m * ky, m02 = gg * kz, m11 = ky, m12 = n * kz, m22 = kz;
  const T sa = sin(p[9]), ca = cos(p[9]);
  const T sb = sin(p[10]), cb = cos(p[10]);
  const T sg = sin(p[11]), cg = cos(p[11]);
  // T = Rz(γ)·Ry(β)·Rx(α)
  const T t00 = cg * cb, t01 = cg * sb * sa - sg * ca, t02 = cg * sb * ca + sg * sa;
  const T t10 = sg * cb, t11 = sg * sb * sa + cg * ca, t12 = sg * sb * ca - cg * sa;
  const T t20 = -sb, t21 = cb * sa, t22 = cb * ca;
  g[0] = t00 * m00;
  g[1] = t00 * m01 + t01 * m11;
  g[2] = t00 * m02 + t01 * m12 + t02 * m22;
  g[3] = t10 * m00;
  g[4] = t10 * m01 + t11 * m11;
  g[5] = t10 * m02 + t11 * m12 + t12 * m22;
  g[6] = t20 * m00;
  g[7] = t20 * m01 + t21 * m11;
  g[8] = t20 * m02 + t21 * m12 + t22 * m22;
}

// Templated correction b̂ = T·M·(r − i) for one reading.
template <typename T>
void CorrectT(const T* p, const T* r, T* out) {
  T g[9];
  CalibrationMatrixT(p, g);
  const T x = r[0] - p[6], y = r[1] - p[7], z = r[2] - p[8];
  out[0] = g[0] * x + g[1] * y + g[2] * z;
  out[1] = g[3] * x + g[4] * y + g[5] * z;
  out[2] = g[6] * x + g[7] * y + g[8] * z;
}

}  // namespace tensorcal::calib
