// Stage 2: the normalised source strength μ per bin, its noise floor, the peaks
// above threshold, and one candidate per target however many passes saw it.
//
// Floor: μ of pure noise scales with the tensor's per-component noise σ_G (its
// distribution is fixed by the rig's finite differences: kMuNoise*). With the
// sensors' noise known, a bin's σ_G is TensorNoise·noise_scale; unknown, it is a
// running median of μ/noise_scale over 5·window_m divided by kMuNoiseMedian (the
// median is the most stable robust statistic of μ, and a target covers only a
// few per cent of that window).
//
// Peaks: maxima of μ averaged over half a metre of its pass, above
// (kMuNoiseMean + threshold_sigma·kMuNoiseSd)·σ_G (at 6σ one bin of pure noise
// crosses it about once in 10⁶, the average far less often), standing out from
// their surroundings (prominence) by threshold_sigma·kMuNoiseSd·σ_G, and at least
// min_separation_m along the track from a stronger one.
//
// Merging: a peak is a stronger cluster's target seen again when its STAR
// position is within min_separation_m of the cluster's, or when that target's μ,
// falling as 1/r⁴ from its own peak, accounts for at least half of this one's (a
// pass farther off, where STAR is poor).
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "locate/internal.h"
#include "locate/locate.h"

namespace tensorcal::locate {

double SourceStrength(const Mat3& g) {
  Eigen::SelfAdjointEigenSolver<Mat3> es;
  es.computeDirect(g, Eigen::EigenvaluesOnly);
  const Vec3& l = es.eigenvalues();  // ascending: λ3, λ2, λ1
  return std::sqrt(std::max(-l(1) * l(1) - l(2) * l(0), 0.0));
}

double TensorNoise(const std::array<double, 4>& noise_nT, double baseline_m) {
  double sum = 0;
  for (double s : noise_nT) sum += s * s;
  return std::sqrt(sum / 2) / baseline_m;
}

namespace {

// σ_G of each bin.
std::vector<double> BinTensorNoise(const Background& bg, const std::vector<double>& mu,
                                   const Options& o) {
  const size_t n = bg.frames.size();
  std::vector<double> sg(n);
  if (o.noise_nT) {
    const double s = TensorNoise(*o.noise_nT, o.baseline_m);
    for (size_t k = 0; k < n; ++k) sg[k] = s * bg.frames[k].noise_scale;
    return sg;
  }
  // Running median by blocks: the median of block medians over the window.
  const size_t block = std::max<size_t>(1, std::lround(o.window_m / 20 / o.bin_m));
  const size_t half = std::max<size_t>(
      1, std::lround(2.5 * o.window_m / (static_cast<double>(block) * o.bin_m)));
  std::vector<double> med, v;
  for (size_t b = 0; b < n; b += block) {
    v.clear();
    for (size_t k = b; k < std::min(n, b + block); ++k) {
      v.push_back(mu[k] / bg.frames[k].noise_scale);
    }
    med.push_back(detail::Median(v));
  }
  std::vector<double> running(med.size());
  for (size_t i = 0; i < med.size(); ++i) {
    v.assign(
        med.begin() + static_cast<std::ptrdiff_t>(i > half ? i - half : 0),
        med.begin() + static_cast<std::ptrdiff_t>(std::min(med.size(), i + half + 1)));
    running[i] = detail::Median(v) / kMuNoiseMedian;
  }
  for (size_t k = 0; k < n; ++k) sg[k] = running[k / block] * bg.frames[k].noise_scale;
  return sg;
}

// μ averaged over half a metre of its pass: the peaks are those of this curve,
// on which noise no longer makes wiggles on the flank of a strong anomaly.
std::vector<double> Smoothed(const Background& bg, const std::vector<double>& mu,
                             const Options& o) {
  const auto& f = bg.frames;
  const size_t half = static_cast<size_t>(std::lround(0.25 / o.bin_m));
  std::vector<double> out(mu.size()), sum(mu.size() + 1, 0.0);
  for (size_t k = 0; k < mu.size(); ++k) sum[k + 1] = sum[k] + mu[k];
  size_t begin = 0;
  for (size_t k = 0; k < mu.size(); ++k) {
    if (f[k].segment != f[begin].segment) begin = k;
    size_t end = k;
    while (end < mu.size() && f[end].segment == f[k].segment && end <= k + half) ++end;
    const size_t lo = std::max(begin, k > half ? k - half : 0);
    out[k] = (sum[end] - sum[lo]) / static_cast<double>(end - lo);
  }
  return out;
}

// How far m must descend from bin k, along its pass, before it can rise above
// m[k] (topographic prominence): two targets along a pass are two peaks only
// if the curve dips between them.
double Prominence(const Background& bg, const std::vector<double>& m, size_t k) {
  const auto& f = bg.frames;
  double col = -1, lowest = m[k];
  for (int dir : {-1, 1}) {
    double low = m[k];
    size_t j = k;
    bool higher = false;
    while (!(dir < 0 ? j == 0 : j + 1 >= f.size())) {
      j = dir < 0 ? j - 1 : j + 1;
      if (f[j].segment != f[k].segment) break;
      if (m[j] > m[k]) {
        higher = true;
        break;
      }
      low = std::min(low, m[j]);
    }
    lowest = std::min(lowest, low);
    if (higher) col = std::max(col, low);
  }
  return m[k] - (col < 0 ? lowest : col);
}

// The bin of largest raw μ within half a metre of k in its pass.
size_t RawPeak(const Background& bg, const std::vector<double>& mu, size_t k,
               const Options& o) {
  const size_t half = static_cast<size_t>(std::lround(0.25 / o.bin_m));
  size_t best = k;
  for (size_t j = k > half ? k - half : 0; j <= k + half && j < mu.size(); ++j) {
    if (bg.frames[j].segment == bg.frames[k].segment && mu[j] > mu[best]) best = j;
  }
  return best;
}

// Peaks of smoothed μ above threshold that stand out by threshold_sigma of μ's
// noise, strongest first, none within min_separation_m along the track of a
// stronger one; each placed at its largest raw μ.
std::vector<size_t> Peaks(const Background& bg, const std::vector<double>& mu,
                          const std::vector<double>& sg, const Options& o) {
  const auto& f = bg.frames;
  const std::vector<double> m = Smoothed(bg, mu, o);
  std::vector<size_t> above;
  for (size_t k = 0; k < f.size(); ++k) {
    if (!(m[k] > (kMuNoiseMean + o.threshold_sigma * kMuNoiseSd) * sg[k])) continue;
    const bool left = k > 0 && f[k - 1].segment == f[k].segment && m[k - 1] > m[k];
    const bool right =
        k + 1 < f.size() && f[k + 1].segment == f[k].segment && m[k + 1] >= m[k];
    if (left || right) continue;
    if (Prominence(bg, m, k) > o.threshold_sigma * kMuNoiseSd * sg[k]) above.push_back(k);
  }
  std::sort(above.begin(), above.end(), [&](size_t a, size_t b) { return m[a] > m[b]; });
  std::vector<size_t> peaks;
  for (size_t k : above) {
    const bool near = std::any_of(peaks.begin(), peaks.end(), [&](size_t p) {
      return std::abs(f[p].along_m - f[k].along_m) < o.min_separation_m;
    });
    if (!near) peaks.push_back(RawPeak(bg, mu, k, o));
  }
  return peaks;
}

struct Cluster {
  Candidate c;
  Vec3 where;  // the strongest peak's STAR position
  bool star = false;
};

// Whether peak k is the cluster's target seen again: its STAR position lies
// within min_separation_m of the cluster's, horizontally, or the cluster's
// target alone, its μ falling as 1/r⁴ from its strongest peak, accounts for at
// least half of k's μ (a pass farther off, where STAR is poor).
bool Same(const Background& bg, const Cluster& cl, size_t k, const Vec3& p,
          const std::vector<double>& mu, const Options& o) {
  if (detail::HorizontalDistance(cl.where, p) < o.min_separation_m) return true;
  if (!cl.star) return false;
  const double r0 = (bg.frames[cl.c.frame].centre_enu - cl.where).norm();
  const double r = (bg.frames[k].centre_enu - cl.where).norm();
  return 2 * cl.c.mu * std::pow(r0 / r, 4) >= mu[k];
}

// Peaks, strongest first, gathered into one candidate per target.
std::vector<Candidate> Merge(const Background& bg, const std::vector<size_t>& peaks,
                             const std::vector<double>& mu, const std::vector<double>& sg,
                             const Options& o) {
  std::vector<Cluster> clusters;
  for (size_t k : peaks) {
    Candidate single{k, mu[k], kMuNoiseSd * sg[k], {k}};
    const FirstGuess g = FirstEstimate(bg, single, o);
    const Vec3 p = g.ok ? g.position_enu : bg.frames[k].centre_enu;
    const auto same =
        std::find_if(clusters.begin(), clusters.end(),
                     [&](const Cluster& cl) { return Same(bg, cl, k, p, mu, o); });
    if (same == clusters.end()) {
      clusters.push_back({single, p, g.ok});
    } else {
      same->c.peaks.push_back(k);
    }
  }
  std::vector<Candidate> out;
  for (Cluster& cl : clusters) {
    std::sort(cl.c.peaks.begin(), cl.c.peaks.end());
    out.push_back(cl.c);
  }
  std::sort(out.begin(), out.end(),
            [](const Candidate& a, const Candidate& b) { return a.frame < b.frame; });
  return out;
}

}  // namespace

Detection Detect(const Background& bg, const Options& o) {
  Detection d;
  d.mu.resize(bg.frames.size());
  for (size_t k = 0; k < bg.frames.size(); ++k) d.mu[k] = SourceStrength(bg.frames[k].dG);
  if (bg.frames.empty()) return d;
  const std::vector<double> sg = BinTensorNoise(bg, d.mu, o);
  std::vector<double> floors(sg.size());
  for (size_t k = 0; k < sg.size(); ++k) floors[k] = kMuNoiseSd * sg[k];
  d.floor = detail::Median(floors);
  d.candidates = Merge(bg, Peaks(bg, d.mu, sg, o), d.mu, sg, o);
  return d;
}

}  // namespace tensorcal::locate
