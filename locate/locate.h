// locate/: finding and locating buried magnetic targets (dipoles) from the
// calibrated vectors of a survey (docs/targets.md). Pure maths beside calib/:
// values in, values out, no I/O, no clock, no logging. Four stages, each a
// function of its own so that each can be tested and timed alone:
//
//   1. RemoveBackground: a robust running estimate along the track removes the
//      earth field and the regional gradient; leaves ΔB, ΔG in ENU per frame.
//   2. Detect: Clark's normalised source strength μ per frame, its noise floor,
//      peaks above threshold_sigma·σ, merged across passes.
//   3. FirstEstimate: the point-by-point (STAR / Euler, structural index 3)
//      solution d = −3 G⁻¹ ΔB over the frames around a peak, combined robustly.
//   4. FitDipole: the dipole (position, moment) and, per pass, each sensor axis'
//      background as a line along the track, least squares over the measured
//      vectors of every bin of the window, the four sensors at their own
//      positions (12 values a bin); covariance, SNR and dipolarity. The live
//      engine (live.h) fits a target jointly with its neighbours.
//
// FindTargets is the live engine (LiveLocator) over all the frames, then Finish.
//
//   std::vector<locate::Frame> frames = ...;    // from a survey file or the stream
//   locate::Options o;                          // defaults: docs/targets.md
//   locate::Survey s = locate::FindTargets(frames, o);
//   for (const locate::Target& t : s.targets) use(t.position_enu, t.sigma_enu);
#pragma once

#include <array>
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "calib/model.h"
#include "locate/dipole.h"

namespace tensorcal::locate {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One frame of a survey. Positions are local east-north-up metres from an origin
// on the ground surface (the caller projects lat/lon); the rig centre's up is
// the sensors' height above the ground (height_m).
struct Frame {
  int64_t utc_ns = 0;
  Vec3 centre_enu = Vec3::Constant(kNaN);  // NaN: no fix
  double heading_deg = kNaN;               // NaN: no heading
  double roll_deg = 0, pitch_deg = 0;
  std::array<Vec3, 4> b = Zeros4();  // calibrated vectors of sensors 1..4 in P, nT
};

struct Options {
  double baseline_m = 0.5;
  // Each sensor's white noise per axis, nT (the calibration's noise_nT); unset:
  // the detection floor comes from a running median of μ (detect.cc).
  std::optional<std::array<double, 4>> noise_nT;
  double window_m = 20;         // background window, and the fit's window
  double threshold_sigma = 6;   // detection threshold, in σ of μ's floor
  double min_separation_m = 2;  // between two targets
  double max_depth_m = 5;       // below the ground; deeper fits are rejected
  double bin_m = 0.05;          // frames are averaged into bins this long
};

// Stage 1's output for one (binned) frame: the anomaly in ENU.
struct AnomalyFrame {
  size_t first = 0, count = 0;  // the input frames averaged into this one
  int64_t utc_ns = 0;
  double along_m = 0;  // distance travelled along the track
  Vec3 centre_enu = Vec3::Zero();
  Mat3 platform_to_enu = Mat3::Identity();
  std::array<Vec3, 4> db = Zeros4();  // anomaly at each sensor, ENU, nT
  Vec3 dB = Vec3::Zero();             // anomaly at the centre (mean of the four), nT
  Mat3 dG = Mat3::Zero();             // anomaly gradient (symmetric, trace-free), nT/m
  double noise_scale = 1;             // 1/√count: the bin's noise relative to one frame
  // The RMS offset of the averaged frames' centres from centre_enu, along the
  // track: the fit and the bound take the field at centre ± spread (two-point
  // Gauss rule), since near a shallow target the mean of the field over a bin is
  // not the field at the bin's mean position.
  Vec3 spread_enu = Vec3::Zero();
  int segment = 0;  // the pass (straight piece of track) this bin belongs to
  // What stage 1 took off each sensor, ENU, nT: db + background is the bin's
  // measured vector in ENU, from which the fit re-estimates the background.
  std::array<Vec3, 4> background = Zeros4();
};

struct Background {
  std::vector<AnomalyFrame> frames;
  size_t skipped_no_fix = 0, skipped_no_heading = 0;  // input frames
  // Input frames on turns: the ends of a pass while the heading still changes by
  // more than 1° within a metre, and passes left shorter than window_m/4.
  size_t skipped_turning = 0;
  int segments = 0;  // passes kept: AnomalyFrame::segment is 0 … segments − 1
};
Background RemoveBackground(const std::vector<Frame>& frames, const Options& o);

// μ = √(−λ2² − λ1·λ3) of a symmetric trace-free tensor, λ1 ≥ λ2 ≥ λ3.
double SourceStrength(const Mat3& g);

// σ_G, nT/m: the noise of one diagonal component of the rig's tensor for one
// frame, √((σ1² + σ2² + σ3² + σ4²)/2)/d (that of Bxx = (b1x − b2x)/d when the four
// are equal); a bin's is σ_G·noise_scale.
double TensorNoise(const std::array<double, 4>& noise_nT, double baseline_m);
// μ of pure white noise in units of σ_G: mean, standard deviation and median of
// a Monte Carlo (2·10⁶ draws) of four sensors' equal white noise made into the
// tensor as the rig makes it. Detect's threshold is mean + threshold_sigma·sd.
inline constexpr double kMuNoiseMean = 1.852;
inline constexpr double kMuNoiseSd = 0.651;
inline constexpr double kMuNoiseMedian = 1.795;

struct Candidate {
  size_t frame = 0;           // index into Background::frames of the peak
  double mu = 0;              // μ at the peak, nT/m
  double floor = 0;           // μ's noise σ there, nT/m
  std::vector<size_t> peaks;  // every pass's peak merged into this candidate
};
struct Detection {
  std::vector<double> mu;  // per Background frame
  double floor = 0;        // the noise σ of μ used for the threshold, nT/m
  std::vector<Candidate> candidates;
};
Detection Detect(const Background& bg, const Options& o);

// Stage 3: the STAR estimate of the source position (ENU, m) near a candidate.
struct FirstGuess {
  Vec3 position_enu = Vec3::Zero();
  Vec3 moment_enu = Vec3::Zero();  // from ΔB at that position, A·m²
  bool ok = false;
};
FirstGuess FirstEstimate(const Background& bg, const Candidate& c, const Options& o);

// Stage 4. snr: ‖ΔG‖_F of the fitted dipole at the closest approach, as the rig
// would measure it there, over 3·σ_G of one frame (TensorNoise). dipolarity: with
// E0 the weighted residual energy of the window's backgrounds alone and E1 the
// fit's, the fields of the neighbours resolved from the target (farther apart
// than the sum of their ranges below the sensors) taken off both, and ν0, ν1
// their expectations for noise alone, 1 − (E1 − ν1)/(E0 − ν0), clamped to 0..1.
struct Target {
  int id = 0;                           // 1, 2, … in the order first reported
  int64_t utc_ns = 0;                   // time of the closest approach (any pass)
  Vec3 position_enu = Vec3::Zero();     // U < 0 below the ground surface
  Vec3 moment_enu = Vec3::Zero();       // A·m²
  Vec3 sigma_enu = Vec3::Zero();        // 1σ of E, N, U (= depth), m
  Vec3 sigma_moment = Vec3::Zero();     // A·m²
  Vec3 first_guess_enu = Vec3::Zero();  // stage 3's position
  double snr = 0;                       // ‖ΔG‖ at closest approach / (3 σ_G)
  double dipolarity = 0;   // 0..1: the share of the window's signal one dipole explains
  size_t frames_used = 0;  // binned frames in the fit
  int passes = 1;          // the passes those bins are from
  double depth_m() const { return -position_enu.z(); }
};
struct FitResult {
  std::optional<Target> target;
  std::string rejected;  // why not, when target is empty
};
FitResult FitDipole(const Background& bg, const Candidate& c, const FirstGuess& g,
                    const Options& o);

// The Cramér–Rao bound of (E, N, U) for the fit's model of one dipole (a line
// along the track per pass, sensor and axis for the background) over these
// frames' sensor positions (each sensor axis' noise σ scaled by the frame's
// noise_scale): the 3×3 position block of the inverse Fisher information, the
// backgrounds eliminated.
Mat3 PositionBound(const std::vector<AnomalyFrame>& frames, const Vec3& p, const Vec3& m,
                   const std::array<double, 4>& noise_nT, double baseline_m);

// The whole chain: LiveLocator (live.h) over every frame, then Finish.
struct Survey {
  std::vector<Target> targets;
  size_t candidates = 0, rejected = 0;
  size_t skipped_no_fix = 0, skipped_no_heading = 0;
  std::vector<std::string> reasons;  // one per candidate without a target
};
Survey FindTargets(const std::vector<Frame>& frames, const Options& o);

}  // namespace tensorcal::locate
