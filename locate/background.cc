// Stage 1: frames averaged into bins along the track, the track cut into passes
// at turns and gaps, and each pass's background removed (pass_background.cc).
//
// Binning first keeps the robust statistics per bin, not per input frame: the
// per-frame work is a few checks and additions. Bins are averaged in P and
// rotated to ENU once, so a bin closes when the attitude has changed by 2°.
// A pass ends once the heading has turned 30° from its start, and its ends are
// trimmed while the track still turns (1° within a metre): there the sensors'
// offsets swing through the regional gradient and through the rig's own
// residual field in P, which no background along the track can follow.
#include <algorithm>
#include <cmath>

#include "locate/internal.h"
#include "locate/locate.h"

namespace tensorcal::locate {
namespace {

// A bin closes once the platform has turned this much since its first frame: its
// vectors are averaged in P, which matches one ENU rotation only at one attitude.
constexpr double kBinTurnDeg = 2.0;
// A pass ends once the track has turned this much since its first bin (a
// lawnmower's turn): the rig's residual field in P then points elsewhere in ENU,
// so one background window must not straddle the turn.
constexpr double kPassTurnDeg = 30.0;
// The ends of a pass are trimmed until the heading stays within kCalmTurnDeg
// over kCalmTrackM of track.
constexpr double kCalmTurnDeg = 1.0;
constexpr double kCalmTrackM = 1.0;

double WrapDeg(double d) {
  if (d > 180.0 || d < -180.0) d -= 360.0 * std::round(d / 360.0);
  return d;
}

struct Accumulator {
  size_t first = 0, count = 0;
  int64_t t0 = 0, dt_sum = 0;
  double along0 = 0, along_sum = 0;
  double h0 = 0, dh_sum = 0, roll0 = 0, pitch0 = 0, roll_sum = 0, pitch_sum = 0;
  Vec3 c_sum, c_first, c_last;
  std::array<Vec3, 4> b_sum;
  bool gap_before = false;

  void Start(const Frame& f, size_t i, double along, bool gap) {
    first = i;
    count = 0;
    t0 = f.utc_ns;
    dt_sum = 0;
    along0 = along;
    along_sum = 0;
    h0 = f.heading_deg;
    dh_sum = 0;
    roll0 = f.roll_deg;
    pitch0 = f.pitch_deg;
    roll_sum = pitch_sum = 0;
    c_sum.setZero();
    c_first = f.centre_enu;
    for (Vec3& b : b_sum) b.setZero();
    gap_before = gap;
    Add(f, along);
  }
  void Add(const Frame& f, double along) {
    ++count;
    dt_sum += f.utc_ns - t0;
    along_sum += along;
    dh_sum += WrapDeg(f.heading_deg - h0);
    roll_sum += f.roll_deg;
    pitch_sum += f.pitch_deg;
    c_sum += f.centre_enu;
    c_last = f.centre_enu;
    for (int n = 0; n < 4; ++n) b_sum[n] += f.b[n];
  }
};

// One bin before its background is removed: db holds the raw ENU vectors.
struct Bin {
  AnomalyFrame f;
  double heading_deg = 0;
  bool gap_before = false;
};

Bin Close(const Accumulator& a) {
  Bin bin;
  const double inv = 1.0 / static_cast<double>(a.count);
  AnomalyFrame& f = bin.f;
  f.first = a.first;
  f.count = a.count;
  f.utc_ns = a.t0 + a.dt_sum / static_cast<int64_t>(a.count);
  f.along_m = a.along_sum * inv;
  f.centre_enu = a.c_sum * inv;
  bin.heading_deg = a.h0 + a.dh_sum * inv;
  f.platform_to_enu = PlatformToEnu(bin.heading_deg, a.roll_sum * inv, a.pitch_sum * inv);
  for (int n = 0; n < 4; ++n) f.db[n] = f.platform_to_enu * (a.b_sum[n] * inv);
  f.noise_scale = std::sqrt(inv);
  if (a.count > 1) {
    // Evenly spaced frames from c_first to c_last: their RMS offset from the mean.
    const double c = static_cast<double>(a.count);
    f.spread_enu = (a.c_last - a.c_first) * std::sqrt((c + 1) / (12 * (c - 1)));
  }
  bin.gap_before = a.gap_before;
  return bin;
}

bool Closes(const Accumulator& a, const Frame& f, double along, double step,
            const Options& o) {
  return step > o.bin_m || along - a.along0 >= o.bin_m ||
         std::abs(WrapDeg(f.heading_deg - a.h0)) > kBinTurnDeg ||
         std::abs(f.roll_deg - a.roll0) > kBinTurnDeg ||
         std::abs(f.pitch_deg - a.pitch0) > kBinTurnDeg;
}

// The per-input-frame loop: only validity checks, one distance and sums.
std::vector<Bin> BinFrames(const std::vector<Frame>& in, const Options& o,
                           Background* bg) {
  std::vector<Bin> bins;
  bins.reserve(static_cast<size_t>(in.size() / 8) + 1);
  const double gap_m = o.window_m / 4;
  Accumulator acc;
  bool open = false;
  double along = 0;
  for (size_t i = 0; i < in.size(); ++i) {
    const Frame& f = in[i];
    const Vec3& c = f.centre_enu;
    if (!(std::isfinite(c.x()) && std::isfinite(c.y()) && std::isfinite(c.z()))) {
      ++bg->skipped_no_fix;
      continue;
    }
    if (!std::isfinite(f.heading_deg)) {
      ++bg->skipped_no_heading;
      continue;
    }
    if (!open) {
      acc.Start(f, i, along, true);
      open = true;
      continue;
    }
    const double step = (c - acc.c_last).norm();
    along += step;
    if (Closes(acc, f, along, step, o)) {
      bins.push_back(Close(acc));
      acc.Start(f, i, along, step > gap_m);
    } else {
      acc.Add(f, along);
    }
  }
  if (open) bins.push_back(Close(acc));
  return bins;
}

// [begin, end) of each pass: a new one after a gap or once the heading has
// turned kPassTurnDeg from the pass's first bin.
std::vector<std::pair<size_t, size_t>> Passes(const std::vector<Bin>& bins) {
  std::vector<std::pair<size_t, size_t>> passes;
  size_t start = 0;
  for (size_t k = 1; k <= bins.size(); ++k) {
    if (k == bins.size() || bins[k].gap_before ||
        std::abs(WrapDeg(bins[k].heading_deg - bins[start].heading_deg)) > kPassTurnDeg) {
      passes.emplace_back(start, k);
      start = k;
    }
  }
  if (bins.empty()) passes.clear();
  return passes;
}

// Whether the track still turns within a metre after (dir +1) or before (−1) bin
// k of [begin, end): such ends of a pass are the rest of a turn, where the
// sensors' offsets rotate through the regional gradient and no per-sensor
// background along the track can hold.
bool Turning(const std::vector<Bin>& bins, size_t k, size_t begin, size_t end, int dir) {
  size_t j = k;
  while (true) {
    if (dir > 0 ? j + 1 >= end : j <= begin) break;
    j = dir > 0 ? j + 1 : j - 1;
    if (std::abs(bins[j].f.along_m - bins[k].f.along_m) >= kCalmTrackM) break;
  }
  return std::abs(WrapDeg(bins[j].heading_deg - bins[k].heading_deg)) > kCalmTurnDeg;
}

}  // namespace

Background RemoveBackground(const std::vector<Frame>& frames, const Options& o) {
  Background bg;
  const std::vector<Bin> bins = BinFrames(frames, o, &bg);
  bg.frames.reserve(bins.size());
  std::vector<AnomalyFrame> pass;
  for (auto [begin, end] : Passes(bins)) {
    const size_t first = begin, last = end;
    while (begin < end && Turning(bins, begin, first, last, +1)) ++begin;
    while (end > begin && Turning(bins, end - 1, first, last, -1)) --end;
    const double length =
        end > begin ? bins[end - 1].f.along_m - bins[begin].f.along_m : 0;
    if (length < o.window_m / 4) begin = end;
    for (size_t k = first; k < begin; ++k) bg.skipped_turning += bins[k].f.count;
    for (size_t k = end; k < last; ++k) bg.skipped_turning += bins[k].f.count;
    if (begin == end) continue;
    pass.clear();
    for (size_t k = begin; k < end; ++k) {
      pass.push_back(bins[k].f);
      pass.back().segment = bg.segments;
    }
    detail::RemovePassBackground(pass, o);
    bg.frames.insert(bg.frames.end(), pass.begin(), pass.end());
    ++bg.segments;
  }
  return bg;
}

}  // namespace tensorcal::locate
