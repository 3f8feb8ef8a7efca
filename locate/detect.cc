// Stage 2: the normalised source strength μ per bin, its noise floor, the peaks
// above threshold, and one candidate per target however many passes saw it.
//
// Floor: μ of pure noise scales with the tensor's per-component noise σ_G (its
// distribution is fixed by the rig's finite differences: kMuNoise*). With the
// sensors' noise known, a bin's σ_G is TensorNoise·noise_scale; unknown, it is
// the running median of μ/noise_scale's block medians over the last 5·window_m
// divided by kMuNoiseMedian (the median is the most stable robust statistic of
// μ, and a target covers only a few per cent of that track).
//
// Peaks: maxima of μ averaged over half a metre of its pass, above
// (kMuNoiseMean + threshold_sigma·kMuNoiseSd)·σ_G (at 6σ one bin of pure noise
// crosses it about once in 10⁶, the average far less often), standing out by
// threshold_sigma·kMuNoiseSd·σ_G from what lies within window_m/8 along the
// track (prominence), with no stronger maximum above threshold within
// min_separation_m. A bin is tested once the track is that far past it, so the
// stream's delay is bounded.
//
// Merging: a peak is an earlier cluster's target seen again when its STAR
// position is within min_separation_m of the cluster's, or when one of the two,
// its μ falling as 1/r⁴ from its own peak, accounts for at least half of the
// other's (a pass farther off, where STAR is poor).
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "locate/locate.h"
#include "locate/stream.h"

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

namespace detail {

FloorTracker::FloorTracker(const Options& o) {
  block_ = std::max<size_t>(1, std::lround(o.window_m / 20 / o.bin_m));
  const size_t half = std::max<size_t>(
      1, std::lround(2.5 * o.window_m / (static_cast<double>(block_) * o.bin_m)));
  keep_ = 2 * half + 1;
}

void FloorTracker::Add(double v) {
  open_.push_back(v);
  if (open_.size() == block_) {
    medians_.push_back(Median(open_));
    open_.clear();
    if (medians_.size() > keep_) medians_.pop_front();
    cached_.reset();
  }
  if (medians_.empty()) cached_.reset();
}

double FloorTracker::SigmaG() const {
  if (!cached_) {
    std::vector<double> v(medians_.begin(), medians_.end());
    if (v.empty()) v = open_;  // the survey's first block: what there is
    cached_ = Median(v) / kMuNoiseMedian;
  }
  return *cached_;
}

PassDetector::PassDetector(const Options& o, FloorTracker* floor)
    : o_(o),
      floor_(floor),
      half_(static_cast<size_t>(std::lround(0.25 / o.bin_m))),
      reach_m_(std::max(o.window_m / 8, o.min_separation_m)) {}

double PassDetector::Sg(const AnomalyFrame& a) const {
  const double sg =
      o_.noise_nT ? TensorNoise(*o_.noise_nT, o_.baseline_m) : floor_->SigmaG();
  return sg * a.noise_scale;
}

void PassDetector::Add(const AnomalyFrame& a, std::vector<Peak>* out) {
  Entry e;
  e.a = a;
  e.mu = SourceStrength(a.dG);
  if (!o_.noise_nT) floor_->Add(e.mu / a.noise_scale);
  buf_.push_back(e);
  ++end_;
  Smooth(false);
  Test(false, out);
}

void PassDetector::EndPass(std::vector<Peak>* out) {
  Smooth(true);
  Test(true, out);
  buf_.clear();
  base_ = pass_first_ = smoothed_ = tested_ = end_;
}

// μ averaged over half a metre of its pass: the peaks are those of this curve,
// on which noise no longer makes wiggles on the flank of a strong anomaly.
void PassDetector::Smooth(bool at_end) {
  for (; smoothed_ < end_ && (at_end || smoothed_ + half_ < end_); ++smoothed_) {
    const size_t k = smoothed_;
    const size_t lo = std::max(pass_first_, k > half_ ? k - half_ : 0);
    const size_t hi = std::min(end_, k + half_ + 1);
    double sum = 0;
    for (size_t j = lo; j < hi; ++j) sum += E(j).mu;
    E(k).sm = sum / static_cast<double>(hi - lo);
  }
}

void PassDetector::Test(bool at_end, std::vector<Peak>* out) {
  for (; tested_ < smoothed_; ++tested_) {
    const size_t k = tested_;
    if (!at_end && !(E(smoothed_ - 1).a.along_m > E(k).a.along_m + reach_m_)) break;
    E(k).sg = Sg(E(k).a);
    if (sigma_g) sigma_g->push_back(E(k).sg);
    if (IsPeak(k)) out->push_back(MakePeak(k));
  }
  // What no test, smoothing or peak still to come can reach.
  if (buf_.empty()) return;
  const double ref = E(std::min(tested_, end_ - 1)).a.along_m - reach_m_ - 1;
  while (!buf_.empty() && base_ + 2 * half_ + 2 < std::min(tested_, smoothed_) &&
         buf_.front().a.along_m < ref) {
    buf_.pop_front();
    ++base_;
  }
}

double PassDetector::Threshold(size_t k) const {
  return (kMuNoiseMean + o_.threshold_sigma * kMuNoiseSd) * E(k).sg;
}

bool PassDetector::LocalMax(size_t k) const {
  const double m = E(k).sm;
  if (k > base_ && E(k - 1).sm > m) return false;
  return !(k + 1 < smoothed_ && E(k + 1).sm >= m);
}

// How far smoothed μ must descend from bin k, within window_m/8 along its pass,
// before it can rise above it (topographic prominence): two targets along a pass
// are two peaks only if the curve dips between them.
double PassDetector::Prominence(size_t k) const {
  const double m = E(k).sm, at = E(k).a.along_m;
  double col = -1, lowest = m;
  for (int dir : {-1, 1}) {
    double low = m;
    bool higher = false;
    for (size_t j = k;;) {
      if (dir < 0 ? j <= base_ : j + 1 >= smoothed_) break;
      j = dir < 0 ? j - 1 : j + 1;
      if (std::abs(E(j).a.along_m - at) > reach_m_) break;
      if (E(j).sm > m) {
        higher = true;
        break;
      }
      low = std::min(low, E(j).sm);
    }
    lowest = std::min(lowest, low);
    if (higher) col = std::max(col, low);
  }
  return m - (col < 0 ? lowest : col);
}

bool PassDetector::IsPeak(size_t k) const {
  const double thr = Threshold(k), m = E(k).sm;
  if (!(m > thr) || !LocalMax(k)) return false;
  if (!(Prominence(k) > o_.threshold_sigma * kMuNoiseSd * E(k).sg)) return false;
  for (size_t j = base_; j < smoothed_; ++j) {
    if (j == k || !(std::abs(E(j).a.along_m - E(k).a.along_m) < o_.min_separation_m))
      continue;
    const double mj = E(j).sm;
    if ((mj > m || (mj == m && j < k)) && mj > thr && LocalMax(j)) return false;
  }
  return true;
}

// The peak at the bin of largest raw μ within half a metre of k, with the STAR
// points of the bins around it where μ exceeds half its peak.
Peak PassDetector::MakePeak(size_t k) const {
  const size_t lo = std::max(base_, k > half_ ? k - half_ : 0);
  size_t p = k;
  for (size_t j = lo; j <= k + half_ && j < end_; ++j) {
    if (E(j).mu > E(p).mu) p = j;
  }
  Peak peak;
  peak.bin = p;
  peak.at = E(p).a;
  peak.mu = E(p).mu;
  peak.floor = kMuNoiseSd * Sg(E(p).a);
  std::vector<const AnomalyFrame*> around{&E(p).a};
  const double half = E(p).mu / 2, at = E(p).a.along_m;
  for (size_t j = p;
       j > base_ && E(j - 1).mu > half && at - E(j - 1).a.along_m <= reach_m_;) {
    around.push_back(&E(--j).a);
  }
  for (size_t j = p + 1; j < end_ && E(j).mu > half && E(j).a.along_m - at <= reach_m_;
       ++j) {
    around.push_back(&E(j).a);
  }
  AddStarPoints(around, o_.window_m / 2, &peak.star);
  peak.where = StarPosition(peak.star);
  if (peak.where) {
    if (auto m = MomentAt(around, *peak.where, o_.baseline_m)) {
      peak.moment = *m;
      peak.moment_ok = true;
    }
  }
  return peak;
}

Cluster NewCluster(const Peak& p) {
  Cluster c;
  c.peaks = {p.bin};
  c.best = p.bin;
  c.mu = p.mu;
  c.floor = p.floor;
  c.peak_centre = p.at.centre_enu;
  c.star = p.where.has_value() && p.moment_ok;
  c.where = p.where.value_or(p.at.centre_enu);
  c.moment = p.moment;
  c.points = p.star;
  return c;
}

bool SameTarget(const Cluster& c, const Vec3& at, const Peak& p, const Options& o) {
  const bool star = p.where.has_value() && p.moment_ok;
  const Vec3 where = p.where.value_or(p.at.centre_enu);
  if (HorizontalDistance(at, where) < o.min_separation_m) return true;
  if (c.star) {
    const double r0 = (c.peak_centre - c.where).norm();
    const double r = (p.at.centre_enu - c.where).norm();
    if (2 * c.mu * std::pow(r0 / r, 4) >= p.mu) return true;
  }
  if (star) {
    const double r0 = (p.at.centre_enu - where).norm();
    const double r = (c.peak_centre - where).norm();
    if (2 * p.mu * std::pow(r0 / r, 4) >= c.mu) return true;
  }
  return false;
}

void Join(Cluster* c, const Peak& p) {
  c->peaks.push_back(p.bin);
  c->points.insert(c->points.end(), p.star.begin(), p.star.end());
  if (p.mu > c->mu) {
    Cluster strongest = NewCluster(p);
    strongest.peaks = std::move(c->peaks);
    strongest.points = std::move(c->points);
    *c = std::move(strongest);
  }
}

}  // namespace detail

Detection Detect(const Background& bg, const Options& o) {
  Detection d;
  d.mu.resize(bg.frames.size());
  for (size_t k = 0; k < bg.frames.size(); ++k) d.mu[k] = SourceStrength(bg.frames[k].dG);
  if (bg.frames.empty()) return d;
  detail::FloorTracker floor(o);
  detail::PassDetector detector(o, &floor);
  std::vector<double> sg;
  detector.sigma_g = &sg;
  std::vector<detail::Peak> peaks;
  for (size_t k = 0; k < bg.frames.size(); ++k) {
    if (k > 0 && bg.frames[k].segment != bg.frames[k - 1].segment)
      detector.EndPass(&peaks);
    detector.Add(bg.frames[k], &peaks);
  }
  detector.EndPass(&peaks);
  for (double& s : sg) s *= kMuNoiseSd;
  d.floor = detail::Median(sg);
  std::vector<detail::Cluster> clusters;
  for (const detail::Peak& p : peaks) {
    const auto same = std::find_if(clusters.begin(), clusters.end(), [&](const auto& c) {
      return detail::SameTarget(c, c.where, p, o);
    });
    if (same == clusters.end()) {
      clusters.push_back(detail::NewCluster(p));
    } else {
      detail::Join(&*same, p);
    }
  }
  for (detail::Cluster& c : clusters) {
    std::sort(c.peaks.begin(), c.peaks.end());
    d.candidates.push_back({c.best, c.mu, c.floor, c.peaks});
  }
  std::sort(d.candidates.begin(), d.candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.frame < b.frame; });
  return d;
}

}  // namespace tensorcal::locate
