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
//
// All of it is a stream (stream.h): a bin is given out as soon as the bins after
// it can no longer change whether it is kept, which at the start of a pass is a
// metre of track, within a pass at once, and at its end the rest of the turn.
#include <algorithm>
#include <cmath>

#include "locate/locate.h"
#include "locate/stream.h"

namespace tensorcal::locate {
namespace detail {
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

using Accumulator = Binner::Accumulator;

void Accumulate(Accumulator& a, const Frame& f, double along) {
  ++a.count;
  a.dt_sum += f.utc_ns - a.t0;
  a.along_sum += along;
  a.dh_sum += WrapDeg(f.heading_deg - a.h0);
  a.roll_sum += f.roll_deg;
  a.pitch_sum += f.pitch_deg;
  a.c_sum += f.centre_enu;
  a.c_last = f.centre_enu;
  for (int n = 0; n < 4; ++n) a.b_sum[n] += f.b[n];
}

void Start(Accumulator& a, const Frame& f, size_t i, double along, bool gap) {
  a = Accumulator{};
  a.first = i;
  a.t0 = f.utc_ns;
  a.along0 = along;
  a.h0 = f.heading_deg;
  a.roll0 = f.roll_deg;
  a.pitch0 = f.pitch_deg;
  a.c_first = f.centre_enu;
  a.gap_before = gap;
  Accumulate(a, f, along);
}

RawBin Close(const Accumulator& a) {
  RawBin bin;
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

}  // namespace

// The per-input-frame step: only validity checks, one distance and sums.
std::optional<RawBin> Binner::Add(const Frame& f, size_t index) {
  const Vec3& c = f.centre_enu;
  if (!(std::isfinite(c.x()) && std::isfinite(c.y()) && std::isfinite(c.z()))) {
    ++skipped_no_fix;
    return std::nullopt;
  }
  if (!std::isfinite(f.heading_deg)) {
    ++skipped_no_heading;
    return std::nullopt;
  }
  if (!open_) {
    Start(acc_, f, index, along_, true);
    open_ = true;
    return std::nullopt;
  }
  const double step = (c - acc_.c_last).norm();
  along_ += step;
  if (!Closes(acc_, f, along_, step, o_)) {
    Accumulate(acc_, f, along_);
    return std::nullopt;
  }
  RawBin b = Close(acc_);
  Start(acc_, f, index, along_, step > o_.window_m / 4);
  return b;
}

std::optional<RawBin> Binner::Flush() {
  if (!open_) return std::nullopt;
  open_ = false;
  return Close(acc_);
}

void PassCutter::Add(const RawBin& b, PassSink* sink) {
  if (open_ &&
      (b.gap_before || std::abs(WrapDeg(b.heading_deg - heading0_)) > kPassTurnDeg)) {
    EndPass(sink);
  }
  if (!open_) {
    open_ = true;
    kept_ = false;
    heading0_ = b.heading_deg;
    q_.clear();
    base_ = next_ = given_ = 0;
    begin_.reset();
    calm_.reset();
  }
  q_.push_back(b);
  Classify(false, sink);
}

void PassCutter::Flush(PassSink* sink) {
  if (open_) EndPass(sink);
}

// Whether the heading changes by more than kCalmTurnDeg between bin k and the
// first bin kCalmTrackM after it (the last bin of the pass if none): the start
// of a pass is the rest of a turn until it does not. *known: whether the bins
// that decide it are in.
bool PassCutter::TurningAhead(size_t k, bool at_end, bool* known) const {
  const size_t total = base_ + q_.size();
  const RawBin& at = q_[k - base_];
  size_t j = k;
  *known = false;
  while (j + 1 < total) {
    ++j;
    if (q_[j - base_].f.along_m - at.f.along_m >= kCalmTrackM) {
      *known = true;
      break;
    }
  }
  *known = *known || at_end;
  return std::abs(WrapDeg(q_[j - base_].heading_deg - at.heading_deg)) > kCalmTurnDeg;
}

// The same looking back from bin k (to the pass's first bin if it is nearer):
// the end of a pass is the start of a turn from its last calm bin on.
bool PassCutter::TurningBehind(size_t k) const {
  const RawBin& at = q_[k - base_];
  size_t j = k;
  while (j > base_) {
    --j;
    if (at.f.along_m - q_[j - base_].f.along_m >= kCalmTrackM) break;
  }
  return std::abs(WrapDeg(q_[j - base_].heading_deg - at.heading_deg)) > kCalmTurnDeg;
}

void PassCutter::Classify(bool at_end, PassSink* sink) {
  const size_t total = base_ + q_.size();
  while (next_ < total) {
    if (!begin_) {
      bool known = false;
      const bool turning = TurningAhead(next_, at_end, &known);
      if (!known) break;
      if (turning) {
        Drop(++next_);
        continue;
      }
      begin_ = next_;
      Drop(next_);
    }
    if (!TurningBehind(next_)) calm_ = next_;
    ++next_;
  }
  Release(sink);
  // A bin can go once it is given out and the one after it lies a metre behind
  // every bin still to be classified: no look-back reaches past that one.
  const double ref = q_[std::min(next_, total - 1) - base_].f.along_m;
  while (q_.size() >= 2 && base_ < given_ && base_ < next_ &&
         ref - q_[1].f.along_m >= kCalmTrackM) {
    q_.pop_front();
    ++base_;
  }
}

void PassCutter::Drop(size_t upto) {
  for (; given_ < upto; ++given_) skipped_turning += q_[given_ - base_].f.count;
}

// The calm bins once the pass is long enough to keep, in order.
void PassCutter::Release(PassSink* sink) {
  if (!begin_ || !calm_) return;
  if (!kept_ &&
      q_[*calm_ - base_].f.along_m - q_[*begin_ - base_].f.along_m >= o_.window_m / 4) {
    kept_ = true;
    segment_ = segments++;
  }
  if (!kept_) return;
  for (; given_ <= *calm_; ++given_) {
    AnomalyFrame f = q_[given_ - base_].f;
    f.segment = segment_;
    sink->Kept(f);
  }
}

void PassCutter::EndPass(PassSink* sink) {
  Classify(true, sink);
  // What is left is the start of the turn, or a pass too short to keep.
  Drop(base_ + q_.size());
  open_ = false;
  q_.clear();
  if (kept_) sink->PassEnd(segment_);
  kept_ = false;
}

}  // namespace detail

Background RemoveBackground(const std::vector<Frame>& frames, const Options& o) {
  struct Sink final : detail::PassSink {
    explicit Sink(const Options& o) : pb(o) {}
    void Kept(const AnomalyFrame& raw) override { pb.Add(raw, &out); }
    void PassEnd(int) override { pb.EndPass(&out); }
    detail::PassBackground pb;
    std::vector<AnomalyFrame> out;
  } sink(o);
  sink.out.reserve(frames.size() / 8 + 1);
  detail::Binner binner(o);
  detail::PassCutter cutter(o);
  for (size_t i = 0; i < frames.size(); ++i) {
    if (auto b = binner.Add(frames[i], i)) cutter.Add(*b, &sink);
  }
  if (auto b = binner.Flush()) cutter.Add(*b, &sink);
  cutter.Flush(&sink);
  Background bg;
  bg.frames = std::move(sink.out);
  bg.skipped_no_fix = binner.skipped_no_fix;
  bg.skipped_no_heading = binner.skipped_no_heading;
  bg.skipped_turning = cutter.skipped_turning;
  bg.segments = cutter.segments;
  return bg;
}

}  // namespace tensorcal::locate
