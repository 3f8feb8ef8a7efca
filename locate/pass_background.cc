// The robust running background of one pass, and the anomaly that is left.
//
// The four sensors' ENU vectors are first recombined into their mean, the two
// differences along the rig's arms and the difference of the arms' means (12
// series). The backgrounds of the differences are the regional gradient and the
// sensors' own offsets, nearly constant along a pass, and a target's anomaly in
// them falls off as 1/r⁴ or faster: their running estimate stays clear of even a
// strong target's skirt, so the tensor, and μ, come out without ripples. Only
// the mean carries the slow 1/r³ tails, which is why the fit (fit.cc) estimates
// a background of its own with every dipole in the window taken off.
//
// Each series is cut into blocks window_m/20 long and reduced to its block
// medians, each taken about the local slope (a block of a steep series is a
// ramp, whose plain median is one noisy sample); that slope is the Theil–Sen
// slope of the last window_m of plain block medians. The background at a block
// is the Theil–Sen line (median of pairwise slopes, median intercept) through the
// medians of the window's worth of blocks nearest to it among those in when the
// track is window_m/8 past it, evaluated there, and interpolated linearly
// between blocks: a median ignores what a target adds to a few blocks, and a
// line follows the regional gradient to the ends of a pass, where the window
// lies to one side. Looking only window_m/8 ahead keeps the stream's delay
// short enough for the target to be fitted when the rig is window_m/2 past it.
#include <algorithm>
#include <cmath>

#include "locate/stream.h"

namespace tensorcal::locate::detail {
namespace {

std::array<double, 12> SeriesOf(const AnomalyFrame& f) {
  std::array<double, 12> x;
  const auto& d = f.db;
  for (int j = 0; j < 3; ++j) {
    x[j] = (d[0](j) + d[1](j) + d[2](j) + d[3](j)) / 4;
    x[3 + j] = d[0](j) - d[1](j);
    x[6 + j] = d[2](j) - d[3](j);
    x[9 + j] = (d[0](j) + d[1](j) - d[2](j) - d[3](j)) / 2;
  }
  return x;
}

// The `want` blocks nearest to s[k] along the track among s[lo, hi): a
// window_m-long window, slid inwards at the ends so that it keeps its length.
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

// The Theil–Sen slope through (s[i], v[i]) for i in idx.
double TheilSen(const std::vector<double>& s, const std::vector<double>& v,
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

}  // namespace

PassBackground::PassBackground(const Options& o) : o_(o) {
  block_m_ = std::max(o.window_m / 20, 2 * o.bin_m);
  want_ = std::max<size_t>(3, std::lround(o.window_m / block_m_) + 1);
  ahead_ = std::max<size_t>(1, static_cast<size_t>(std::ceil(o.window_m / 8 / block_m_)));
}

void PassBackground::Add(const AnomalyFrame& raw, std::vector<AnomalyFrame>* out) {
  // The open block is the bins from the last closed block's end on.
  const size_t open_first =
      blocks_.empty() ? 0 : blocks_.back().first + blocks_.back().count;
  if (bins_total_ > open_first &&
      raw.along_m - bins_[open_first - bins_base_].along_m >= block_m_) {
    CloseBlock();
    Emit(false, out);
  }
  bins_.push_back(raw);
  series_.push_back(SeriesOf(raw));
  ++bins_total_;
}

// The open block's medians, then every line that now has its blocks ahead.
void PassBackground::CloseBlock() {
  Block k;
  k.first = blocks_.empty() ? 0 : blocks_.back().first + blocks_.back().count;
  k.count = bins_total_ - k.first;
  for (size_t b = k.first; b < bins_total_; ++b) k.s += bins_[b - bins_base_].along_m;
  k.s /= static_cast<double>(k.count);
  // The local slope: Theil–Sen through the last window's plain medians.
  std::vector<double> s, v;
  std::vector<size_t> idx;
  const size_t from = blocks_.size() + 1 > want_ ? blocks_.size() + 1 - want_ : 0;
  for (size_t i = from; i < blocks_.size(); ++i) s.push_back(blocks_[i].s);
  s.push_back(k.s);
  for (size_t i = 0; i < s.size(); ++i) idx.push_back(i);
  for (int x = 0; x < 12; ++x) {
    scratch_.clear();
    for (size_t b = k.first; b < bins_total_; ++b)
      scratch_.push_back(series_[b - bins_base_][x]);
    k.plain[x] = Median(scratch_);
    v.clear();
    for (size_t i = from; i < blocks_.size(); ++i) v.push_back(blocks_[i].plain[x]);
    v.push_back(k.plain[x]);
    const double slope = TheilSen(s, v, idx, &scratch2_);
    scratch_.clear();
    for (size_t b = k.first; b < bins_total_; ++b) {
      scratch_.push_back(series_[b - bins_base_][x] -
                         slope * (bins_[b - bins_base_].along_m - k.s));
    }
    k.med[x] = Median(scratch_);
  }
  blocks_.push_back(k);
  const size_t last = blocks_base_ + blocks_.size() - 1;
  while (lines_ + ahead_ <= last) Line(lines_++);
}

// The line at block k through the medians of its support among the blocks in.
void PassBackground::Line(size_t k) {
  std::vector<double> s, v;
  for (const Block& b : blocks_) s.push_back(b.s);
  std::vector<size_t> idx;
  Support(s, k - blocks_base_, want_, &idx);
  Block& at = blocks_[k - blocks_base_];
  for (int x = 0; x < 12; ++x) {
    v.clear();
    for (const Block& b : blocks_) v.push_back(b.med[x]);
    at.slope[x] = TheilSen(s, v, idx, &scratch_);
    scratch_.clear();
    for (size_t i : idx) scratch_.push_back(v[i] - at.slope[x] * (s[i] - at.s));
    at.level[x] = Median(scratch_);
  }
  at.line = true;
}

// Gives out the bins whose background is now known: those before the last line
// (interpolated between two lines, or before the first), or all at the end.
void PassBackground::Emit(bool all, std::vector<AnomalyFrame>* out) {
  if (lines_ == 0) return;
  size_t k = 0;  // into blocks_: the last line at or before the bin
  const size_t lines_here = lines_ - blocks_base_;
  while (!bins_.empty()) {
    const double t = bins_.front().along_m;
    if (!all && !(t < blocks_[lines_here - 1].s)) break;
    while (k + 1 < lines_here && blocks_[k + 1].s <= t) ++k;
    const Block& a = blocks_[k];
    std::array<double, 12> bg;
    const bool extrapolate = t <= a.s || k + 1 == lines_here;
    for (int x = 0; x < 12; ++x) {
      bg[x] = extrapolate ? a.level[x] + a.slope[x] * (t - a.s)
                          : a.level[x] + (blocks_[k + 1].level[x] - a.level[x]) *
                                             (t - a.s) / (blocks_[k + 1].s - a.s);
    }
    out->push_back(Anomaly(bins_.front(), bg));
    bins_.pop_front();
    series_.pop_front();
    ++bins_base_;
  }
  // Blocks no line and no bin still to come can reach.
  while (blocks_.size() > want_ + ahead_ + 2 && k > 1) {
    blocks_.pop_front();
    ++blocks_base_;
    --k;
  }
}

// The 12 series' backgrounds taken off the sensors' vectors.
AnomalyFrame PassBackground::Anomaly(const AnomalyFrame& raw,
                                     const std::array<double, 12>& x) const {
  AnomalyFrame a = raw;
  for (int j = 0; j < 3; ++j) {
    const double m = x[j], dx = x[3 + j] / 2, dy = x[6 + j] / 2, c = x[9 + j] / 2;
    a.background[0](j) = m + c + dx;
    a.background[1](j) = m + c - dx;
    a.background[2](j) = m - c + dy;
    a.background[3](j) = m - c - dy;
  }
  for (int n = 0; n < 4; ++n) a.db[n] -= a.background[n];
  a.dB = (a.db[0] + a.db[1] + a.db[2] + a.db[3]) / 4.0;
  a.dG = TensorEnu(a.db, a.platform_to_enu, o_.baseline_m);
  return a;
}

void PassBackground::EndPass(std::vector<AnomalyFrame>* out) {
  if (bins_total_ > 0) {
    const size_t open_first =
        blocks_.empty() ? 0 : blocks_.back().first + blocks_.back().count;
    if (bins_total_ > open_first) CloseBlock();
    const size_t last = blocks_base_ + blocks_.size();
    while (lines_ < last) Line(lines_++);
    Emit(true, out);
  }
  bins_.clear();
  series_.clear();
  blocks_.clear();
  bins_base_ = bins_total_ = blocks_base_ = lines_ = 0;
}

}  // namespace tensorcal::locate::detail
