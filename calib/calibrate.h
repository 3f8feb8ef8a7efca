// Calibration of the four-sensor cross by any of the methods of docs/method.md#methods.
//
// This is the entry point the CLI, the daemon and the benches use:
//
//   CalibrationOptions opt;                  // DefaultMethod(), robust, gates
//   opt.baseline_m = 0.5;
//   Result<Calibration> cal = Calibrate(postures, opt);
//   if (!cal) fail(cal.error());             // unusable input: too few postures,
//                                            // a wiring fault, no vector reference
//   if (!cal->quality.pass) ...              // reasons in cal->quality.reasons
//   PostureVectors b = Apply(*cal, postures[k]);
//
// A Calibration that fails its gates is still returned (so it can be inspected
// and reported); it is the caller's job never to make it the active one. Postures
// that cannot determine the parameters (rotations about one or two axes, a small
// cone, a dead head) give such a calibration, never an error: its reasons say
// what is undetermined (docs/method.md, "What a degenerate posture set gives").
#pragma once

#include <array>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calib/joint.h"
#include "calib/metrics.h"
#include "calib/model.h"
#include "calib/posture.h"
#include "calib/quality.h"
#include "calib/temperature.h"
#include "common/result.h"

namespace tensorcal::calib {

// The built-in methods; each is a row of calib/method_table.h, which says what
// it fits, and a method registered there has a value beyond these.
// kJoint: the joint maximum-likelihood fit of joint.h, started from kArtificial.
enum class Method : int {
  kArtificial,
  kVector,
  kTwoStep,
  kFirstOrder,
  kSingleSensor,
  kJoint
};
// From the method table: every method in its order, the default first; the name
// a method goes by (--method, calibration.json); how many postures it needs.
std::vector<Method> AllMethods();
std::string_view MethodName(Method m);
std::optional<Method> ParseMethod(std::string_view name);
int MinPostures(Method m);

// The method CalibrationOptions starts with, for the CLI and the daemon's sessions
// alike (defined in calibrate.cc, so that changing it rebuilds one file).
Method DefaultMethod();

struct CalibrationOptions {
  Method method = DefaultMethod();
  // Baseline d between opposite sensors, m.
  double baseline_m = 0.5;
  // Find outlier postures (robust IRLS), exclude them, refit by least squares.
  // With false, every posture is used: the paper's plain least squares.
  bool robust = true;
  // A posture is an outlier when a residual exceeds this many robust standard
  // deviations (for vector residuals ‖e‖ > k·σ per component).
  double outlier_sigma = 6.0;
  // Estimate parameter standard deviations (Ceres covariance).
  bool covariance = true;
  // LM iteration cap for every nonlinear fit.
  int max_iterations = 50;
  // For `vector` without ref columns: the known field in L (nT), used with the
  // postures' platform angles.
  std::optional<Vec3> known_field_L;
  // The joint method's own settings; its baseline, covariance and iteration cap
  // are taken from the members above.
  JointFitOptions joint;
  QualityGates gates;
  // Temperature coefficients from a lab characterisation (`--temperature-model`),
  // sensors 1..4: held, instead of zero, when the postures do not span
  // QualityGates::min_temperature_span_C or the method fits none.
  std::optional<std::array<TemperatureCoeffs, kSensors>> lab_temperature;

  bool IsValid(std::string* error) const;
};

struct SensorCalibration {
  int id = 0;
  SensorParams params;  // params.temp: the temperature coefficients in force
  std::optional<std::array<double, kSensorParams>> stddev;  // rad, 1, nT
  // σ of params.temp when fitted: scale_per_C x, y, z (1/°C), bias_nT_per_C x, y, z.
  std::optional<std::array<double, 6>> temp_stddev;
  std::optional<double> noise_nT;  // joint: the sensor's noise per axis, raw
};

// The site gradient the joint method models (constant in the level frame L).
struct SiteGradient {
  bool estimated = false;            // false: held at zero (no platform angles)
  Mat3 g_L = Mat3::Zero();           // nT/m, row i = ∂Bi/∂(x, y, z) in L
  std::optional<Mat3> stddev;        // of g_L, nT/m
  double max_correlation = 0;        // largest |ρ| of a component and a sensor parameter
  std::string confounded;            // which pair, e.g. "Gzz with sensor 3 iz"
  double unmodelled_nT_per_m = 0;    // held at zero: the gradient the residuals show
  double unmodelled_z = 0;           // ... and its significance, standard errors
  double frame_to_platform_deg = 0;  // output frame's rotation from P (with angles)
  Mat3 platform_to_output = Mat3::Identity();  // b_out = this·b_P (with angles)

  // The gradient's share of sensor n's field in a posture of attitude r (P → L),
  // in the output frame, nT.
  Vec3 AtSensor(int n, const Mat3& r, double baseline_m) const {
    return platform_to_output * r.transpose() * g_L * r * SensorPosition(n, baseline_m);
  }
};

// The calibration's temperature model (docs/accuracy.md#temperature-compensation): its
// reference temperature and where the coefficients in every SensorParams::temp came from.
struct TemperatureModel {
  enum class Source { kFitted, kLab, kHeldZero };
  double t0_C = 20.0;  // reference temperature T₀, °C
  Source source = Source::kHeldZero;
  double min_C = 0, max_C = 0;  // the temperature range of the postures, °C
  std::string why{};            // when not fitted: why not, in words
  // When fitted with covariance: σ of the reference's own drift, which every
  // sensor's coefficients were fitted against, so its error is in all of them
  // alike (SensorCalibration::temp_stddev is conditional on it); same order.
  std::optional<std::array<double, 6>> common_stddev{};
};

struct ReferenceCalibration {
  SensorParams params;  // θ, φ, ψ, c, i of the virtual centre sensor
  std::optional<std::array<double, 9>> stddev;
  double condition = 0;
};

// Where solve_ms went, ms, each phase summed over the temperature rounds. In
// memory only (the calibration JSON has solve_ms): calibration_bench reports it,
// and docs/performance.md's breakdown of the rounds comes from it.
struct SolvePhases {
  double outliers_ms = 0;      // the outlier search (IRLS, hard rejection)
  double reference_ms = 0;     // the artificial reference's scalar fit
  double sensors_ms = 0;       // the 12-parameter fits
  double joint_ms = 0;         // the whole joint fit, of which:
  double identify_ms = 0;      //   what the postures determine
  double lm_ms = 0;            //   the LM solves, one per noise round
  double noise_ms = 0;         //   the noise weights, re-estimated after each solve
  double covariance_ms = 0;    //   the joint fit's covariance
  double temperature_ms = 0;   // the temperature coefficients' fits
  double verdict_ms = 0;       // RMSEs and quality gates
  int temperature_rounds = 0;  // rounds of a fit with a temperature model
  int noise_rounds = 0;        // the joint fit's LM solves
  int lm_iterations = 0;       // over all of them
};

struct FitSummary {
  std::array<double, kSensors> tmi_rmse_nT{};
  std::array<double, 6> tensor_rmse_nT_per_m{};
  bool converged = true;
  double solve_ms = 0;
  SolvePhases phases{};
};

struct Calibration {
  Method method = Method::kArtificial;
  std::string layout = "planar-cross";
  double baseline_m = 0.5;
  int postures = 0;                               // postures in the input
  std::vector<int> outliers;                      // posture ids excluded from the fit
  std::optional<ReferenceCalibration> reference;  // methods with a scalar reference
  std::optional<SiteGradient> site;               // joint
  // Set when the postures carried temperatures (or a lab model was given);
  // nullopt: no temperature model, the error model of docs/spec.md#the-sensor-error-model
  // as it is.
  std::optional<TemperatureModel> temperature;
  std::array<SensorCalibration, kSensors> sensors;
  FitSummary fit;
  Quality quality;
};

Result<Calibration> Calibrate(const PostureSet& postures, const CalibrationOptions& opt);

// Applies four sensors' parameters to raw readings: b̂_n = G_n·(r_n − i_n), with the
// G_n = T·M computed once (the trigonometry stays out of the per-frame path).
class Corrector {
 public:
  explicit Corrector(const std::array<SensorParams, kSensors>& s);
  explicit Corrector(const Calibration& cal);
  PostureVectors operator()(const std::array<Vec3, kSensors>& raw) const {
    PostureVectors b;
    for (int n = 0; n < kSensors; ++n) b[n] = g_[n] * (raw[n] - i_[n]);
    return b;
  }
  // A posture is corrected at its heads' temperatures when it has them.
  PostureVectors operator()(const Posture& p) const {
    if (!temperature_ || !HeadTemp(p, 0)) return (*this)(p.raw);
    std::array<double, kSensors> t;
    for (int n = 0; n < kSensors; ++n) t[n] = *HeadTemp(p, n);
    return (*this)(p.raw, t);
  }
  // With the heads' temperatures (°C), when the calibration has a temperature
  // model: G(T) = G·diag(1/(1 + k_c·dT)) and i(T) = i + k_i·dT, dT = T − T₀. Without
  // a model this is operator()(raw).
  PostureVectors operator()(const std::array<Vec3, kSensors>& raw,
                            const std::array<double, kSensors>& temp_C) const {
    if (!temperature_) return (*this)(raw);
    PostureVectors b;
    for (int n = 0; n < kSensors; ++n) {
      const double dt = temp_C[n] - t0_C_;
      const Vec3 d =
          (raw[n] - i_[n] - ki_[n] * dt).cwiseQuotient(Vec3::Ones() + kc_[n] * dt);
      b[n] = g_[n] * d;
    }
    return b;
  }
  bool has_temperature() const { return temperature_; }

 private:
  std::array<Mat3, kSensors> g_;
  std::array<Vec3, kSensors> i_;
  bool temperature_ = false;  // the calibration has a temperature model
  double t0_C_ = 20.0;
  std::array<Vec3, kSensors> kc_{}, ki_{};  // scale_per_C, bias_nT_per_C
};

// The error a calibration's temperature model is predicted to make at the heads'
// temperatures, from its coefficients' σ: each sensor's (temp_stddev) and the
// common one of the reference they were fitted against (common_stddev), taken as
// independent. For sensor n at dT = T − T₀ in a field F,
//   σ_n(T)² = dT²·(Σ_a s_i,a² / (3·c_a²) + F²·Σ_a s_c,a² / 5),
// s_i and s_c the bias and scale drifts' σ per axis: the RMS over field directions
// of the TMI error their errors make (a bias drift reaches the field through 1/c_a
// and the direction's share, a scale drift through the field's component along
// the axis; ⟨u_a²⟩ = 1/3, ⟨u_a⁴⟩ = 1/5 on the sphere). tests/temperature_test.cc
// holds it to the error measured beyond the calibrated range. A head beyond that
// range is an extrapolation to flag when its predicted error exceeds a limit;
// without σ (a lab model, coefficients held at zero, a fit without covariance)
// there is no prediction, and a head is flagged beyond the range widened by a
// margin instead.
//
//   TemperatureErrorModel model(cal);
//   auto [error_nT, flag] = model.Assess(head_temp_C, tmi_nT, {0.5, 5});
class TemperatureErrorModel {
 public:
  explicit TemperatureErrorModel(const Calibration& cal);
  bool has_model() const { return has_model_; }            // a temperature model
  bool has_prediction() const { return has_prediction_; }  // ... with σ
  // Sensor n's predicted error at temp_C in a field of field_nT, nT (0 without σ).
  double Predicted(int n, double temp_C, double field_nT) const;

  struct Limits {
    double max_predicted_error_nT = 0.5;  // beyond the range: flag above this
    double margin_C = 5;                  // without σ: flag beyond the range ± this
  };
  struct Assessment {
    std::optional<double> predicted_error_nT;  // the worst head's, with σ
    bool out_of_range = false;                 // an extrapolation to flag
  };
  Assessment Assess(const std::array<double, kSensors>& temp_C, double field_nT,
                    const Limits& limits) const;

 private:
  bool has_model_ = false, has_prediction_ = false;
  double t0_C_ = 20, min_C_ = 0, max_C_ = 0;
  std::array<double, kSensors> bias2_{}, scale2_{};  // the two sums of σ_n(T)²
};

// The field directions' coverage of the sphere (QualityGates::min_coverage),
// with the least-covered direction.
double Coverage(std::span<const Vec3> field, Vec3* least_axis);

}  // namespace tensorcal::calib
