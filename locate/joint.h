// The joint fit (not part of the API, joint.cc): K dipoles and, for every pass
// through the window, each sensor axis' background as a line along the track,
// least squares over the four sensors' measured vectors (12 values a bin).
//
// The model is linear in the moments and the backgrounds, so each
// Levenberg–Marquardt step eliminates the backgrounds (two unknowns per pass,
// sensor and axis, each touching only its own residuals) by their Schur
// complement and solves for the 6K dipole unknowns alone; the start is the exact
// linear solution for moments and backgrounds at the seed positions.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>
#include <vector>

#include "locate/internal.h"

namespace tensorcal::locate::detail {

struct Source {
  Vec3 p = Vec3::Zero(), m = Vec3::Zero();
};

// A fit's data as the solver takes it.
struct FitData {
  std::vector<FitBin> bins;
  std::vector<std::array<Vec3, 4>> at;  // each bin's sensor positions
  std::vector<int> pass;                // each bin's pass, 0 … passes − 1
  std::vector<double> s;                // along the track from its pass's mean, m
  int passes = 0;
  double top_m = 0;  // the lowest rig centre: every dipole stays 5 cm below it
};
FitData MakeFitData(std::vector<FitBin> bins, double baseline_m);

struct JointSetup {
  std::array<double, 4> noise{1, 1, 1, 1};  // σ of each sensor axis, nT
  // Each source stays within leash_m[k] of anchor[k] horizontally (infinite: free):
  // a neighbour seen only at the edge of the window cannot wander onto the target.
  std::vector<Vec3> anchor;
  std::vector<double> leash_m;
};

struct JointSolution {
  std::vector<Source> src;
  Eigen::VectorXd bg;  // per pass, sensor and axis: level, slope
  double chi2 = 0;     // the sum of squared weighted residuals
  bool converged = false;
  int iterations = 0;
};
JointSolution SolveJoint(const FitData& d, const std::vector<Source>& seeds,
                         const JointSetup& setup);

using Mat6 = Eigen::Matrix<double, 6, 6>;
// The covariance of the first source's (p, m) from the Fisher information, the
// backgrounds and the other sources eliminated; nullopt when it is numerically
// singular. A neighbour's direction the data does not constrain (one seen only
// at the window's edge) is dropped: it has no bearing on the target.
std::optional<Mat6> TargetCovariance(const FitData& d, const std::vector<Source>& src,
                                     const std::array<double, 4>& noise);

// χ² of the backgrounds alone fitted to the data less these sources' fields.
double BackgroundOnlyChi2(const FitData& d, const std::vector<Source>& src,
                          const std::array<double, 4>& noise);

// Each sensor's robust σ (1.4826·median|r|) of the residuals, relative to
// noise_scale, with these sources and the backgrounds' best lines: the noise,
// when it is not given.
std::array<double, 4> NoiseFromResiduals(const FitData& d,
                                         const std::vector<Source>& src);

}  // namespace tensorcal::locate::detail
