// The robust running background of one pass, and the anomaly that is left.
//
// The four sensors' ENU vectors are first recombined into their mean, the two
// differences along the rig's arms and the difference of the arms' means (12
// series). The backgrounds of the differences are the regional gradient and the
// sensors' own offsets, nearly constant along a pass, and a target's anomaly in
// them falls off as 1/r⁴ or faster: their running estimate stays clear of even a
// strong target's skirt, so the tensor, and μ, come out without ripples. Only
// the mean carries the slow 1/r³ tails; what its background takes of them the
// fit gives back (fit.cc re-estimates the background without the dipole).
//
// Each series is cut into blocks window_m/20 long and reduced to its block
// medians, each taken about the local slope (a block of a steep series is a
// ramp, whose plain median is one noisy sample). The background at a block is
// the Theil–Sen line (median of pairwise slopes, median intercept) through the
// medians of the window's worth of blocks nearest to it, evaluated there, and
// interpolated linearly between blocks: a median ignores what a target adds to a
// few blocks, and a line follows the regional gradient to the ends of a pass,
// where the window can only lie to one side.
#include <algorithm>
#include <cmath>

#include "locate/internal.h"

namespace tensorcal::locate::detail {
namespace {

struct Block {
  size_t begin = 0, end = 0;  // bins, relative to the pass
  double s = 0;               // mean along-track position, m
};

// One series: its value per bin, each block's median, the line at each block.
struct Series {
  std::vector<double> v, med, level, slope;
};

std::vector<Block> Blocks(const std::vector<AnomalyFrame>& f, double block_m) {
  std::vector<Block> blocks;
  size_t b = 0;
  while (b < f.size()) {
    Block k{b, b, 0};
    while (k.end < f.size() && f[k.end].along_m - f[b].along_m < block_m) {
      k.s += f[k.end].along_m;
      ++k.end;
    }
    k.s /= static_cast<double>(k.end - k.begin);
    blocks.push_back(k);
    b = k.end;
  }
  return blocks;
}

// Each block's median about the block's current slope.
void BlockMedians(const std::vector<AnomalyFrame>& f, const std::vector<Block>& blocks,
                  Series* x, std::vector<double>* scratch) {
  for (size_t k = 0; k < blocks.size(); ++k) {
    scratch->clear();
    for (size_t b = blocks[k].begin; b < blocks[k].end; ++b) {
      scratch->push_back(x->v[b] - x->slope[k] * (f[b].along_m - blocks[k].s));
    }
    x->med[k] = Median(*scratch);
  }
}

// The 12 series of a pass: per ENU component j, the mean of the four sensors,
// b1 − b2, b3 − b4 and (b1 + b2 − b3 − b4)/2.
std::array<Series, 12> MakeSeries(const std::vector<AnomalyFrame>& f, size_t blocks) {
  std::array<Series, 12> x;
  for (Series& s : x) {
    s.v.resize(f.size());
    s.med.assign(blocks, 0);
    s.level.assign(blocks, 0);
    s.slope.assign(blocks, 0);
  }
  for (size_t b = 0; b < f.size(); ++b) {
    const auto& d = f[b].db;
    for (int j = 0; j < 3; ++j) {
      x[j].v[b] = (d[0](j) + d[1](j) + d[2](j) + d[3](j)) / 4;
      x[3 + j].v[b] = d[0](j) - d[1](j);
      x[6 + j].v[b] = d[2](j) - d[3](j);
      x[9 + j].v[b] = (d[0](j) + d[1](j) - d[2](j) - d[3](j)) / 2;
    }
  }
  return x;
}

// The `want` blocks nearest to block k along the track: a window_m-long window,
// slid inwards at the ends of the pass so that it keeps its length.
void Support(const std::vector<double>& s, size_t k, size_t want,
             std::vector<size_t>* out) {
  out->clear();
  size_t left = k, right = k;  // the next candidates are left − 1 and right
  while (out->size() < want && (left > 0 || right < s.size())) {
    const bool take_right =
        left == 0 || (right < s.size() && s[right] - s[k] <= s[k] - s[left - 1]);
    out->push_back(take_right ? right++ : --left);
  }
}

// The Theil–Sen slope through the support's (s, v): the median of pairwise slopes.
double TheilSenSlope(const std::vector<double>& s, const std::vector<double>& v,
                     const std::vector<size_t>& idx, std::vector<double>* scratch) {
  scratch->clear();
  for (size_t a = 0; a < idx.size(); ++a) {
    for (size_t b = a + 1; b < idx.size(); ++b) {
      const double ds = s[idx[b]] - s[idx[a]];
      if (std::abs(ds) > 1e-9) scratch->push_back((v[idx[b]] - v[idx[a]]) / ds);
    }
  }
  return scratch->empty() ? 0.0 : Median(*scratch);
}

// The line at each block through the medians of its support: a new slope when
// asked (else the last one), and the median intercept at the block.
void FitLines(const std::vector<double>& s, size_t want, bool slopes,
              std::array<Series, 12>* x, std::vector<double>* scratch) {
  std::vector<size_t> idx;
  for (size_t k = 0; k < s.size(); ++k) {
    Support(s, k, want, &idx);
    for (Series& series : *x) {
      if (slopes) series.slope[k] = TheilSenSlope(s, series.med, idx, scratch);
      scratch->clear();
      for (size_t i : idx)
        scratch->push_back(series.med[i] - series.slope[k] * (s[i] - s[k]));
      series.level[k] = Median(*scratch);
    }
  }
}

// The background of series x at along-track position t.
double BackgroundAt(const std::vector<double>& s, const Series& x, size_t k, double t) {
  if (t <= s[k] || k + 1 == s.size()) {
    return x.level[k] +
           x.slope[k] * (t - s[k]);  // before the first, after the last centre
  }
  return x.level[k] + (x.level[k + 1] - x.level[k]) * (t - s[k]) / (s[k + 1] - s[k]);
}

// Takes the backgrounds of the 12 series off the sensors' vectors.
void Subtract(std::vector<AnomalyFrame>& f, const std::vector<double>& s,
              const std::array<Series, 12>& x) {
  size_t k = 0;
  for (AnomalyFrame& a : f) {
    while (k + 1 < s.size() && s[k + 1] <= a.along_m) ++k;
    for (int j = 0; j < 3; ++j) {
      const double m = BackgroundAt(s, x[j], k, a.along_m);
      const double dx = BackgroundAt(s, x[3 + j], k, a.along_m) / 2;
      const double dy = BackgroundAt(s, x[6 + j], k, a.along_m) / 2;
      const double c = BackgroundAt(s, x[9 + j], k, a.along_m) / 2;
      const Vec3 bg(m + c + dx, m + c - dx, m - c + dy);
      for (int n = 0; n < 3; ++n) a.background[n](j) = bg(n);
      a.background[3](j) = m - c - dy;
    }
    for (int n = 0; n < 4; ++n) a.db[n] -= a.background[n];
  }
}

}  // namespace

void RemovePassBackground(std::vector<AnomalyFrame>& f, const Options& o) {
  if (f.empty()) return;
  const double block_m = std::max(o.window_m / 20, 2 * o.bin_m);
  const std::vector<Block> blocks = Blocks(f, block_m);
  std::vector<double> s, scratch;
  for (const Block& k : blocks) s.push_back(k.s);
  std::array<Series, 12> x = MakeSeries(f, blocks.size());
  const size_t want = std::max<size_t>(3, std::lround(o.window_m / block_m) + 1);
  // First the local slopes from plain block medians, then the levels from the
  // medians about those slopes.
  for (Series& series : x) BlockMedians(f, blocks, &series, &scratch);
  FitLines(s, want, true, &x, &scratch);
  for (Series& series : x) BlockMedians(f, blocks, &series, &scratch);
  FitLines(s, want, false, &x, &scratch);
  Subtract(f, s, x);
  for (AnomalyFrame& a : f) {
    a.dB = (a.db[0] + a.db[1] + a.db[2] + a.db[3]) / 4.0;
    a.dG = TensorEnu(a.db, a.platform_to_enu, o.baseline_m);
  }
}

}  // namespace tensorcal::locate::detail
