// PositionTrack: the rig's position at a frame's time, from the recent fixes.
#include "rig/position_track.h"

#include <algorithm>
#include <bit>
#include <cmath>

namespace tensorcal::rig {

namespace gnss = drivers::gnss;

// The ring's size is a power of two, so that finding the k-th report (eight
// times a frame in At's binary search) is a mask, not a division; it holds
// `capacity` reports of it.
PositionTrack::PositionTrack(PositionTrackOptions o)
    : o_(o), capacity_(std::max<size_t>(2, o_.capacity)) {
  ring_.resize(std::bit_ceil(capacity_));
  mask_ = ring_.size() - 1;
}

const gnss::Tpv& PositionTrack::Get(size_t k) const { return ring_[(head_ + k) & mask_]; }

const gnss::Tpv* PositionTrack::newest() const {
  return len_ == 0 ? nullptr : &Get(len_ - 1);
}

bool PositionTrack::Add(const gnss::Tpv& r) {
  if (r.utc_ns == 0 || (len_ > 0 && r.utc_ns <= newest()->utc_ns)) return false;
  if (len_ == capacity_) {
    head_ = (head_ + 1) & mask_;
    --len_;
  }
  ring_[(head_ + len_) & mask_] = r;
  ++len_;
  return true;
}

// Fix 0, aged from the last fix among the first `upto` reports (NaN: none).
FramePosition PositionTrack::NoFix(size_t upto, int64_t utc_ns) const {
  FramePosition p;
  p.lat_deg = p.lon_deg = p.alt_m = p.eph_m = p.epv_m = gnss::kNaN;
  p.age_s = p.heading_deg = gnss::kNaN;
  for (size_t k = upto; k-- > 0;) {
    if (Get(k).mode < 2) continue;
    p.age_s = (utc_ns - Get(k).utc_ns) / 1e9;
    break;
  }
  p.stale = p.age_s > o_.stale_s;
  return p;
}

FramePosition PositionTrack::At(int64_t utc_ns) const {
  // The first report after the frame (len_ when none): a binary search.
  size_t lo = 0, hi = len_;
  while (lo < hi) {
    const size_t mid = (lo + hi) / 2;
    if (Get(mid).utc_ns <= utc_ns) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  if (lo == 0 || Get(lo - 1).mode < 2) return NoFix(lo, utc_ns);
  const gnss::Tpv& a = Get(lo - 1);
  FramePosition p;
  p.lat_deg = a.lat_deg;
  p.lon_deg = a.lon_deg;
  p.alt_m = a.alt_m;
  p.eph_m = a.eph_m;
  p.epv_m = a.epv_m;
  p.fix = a.mode;
  p.age_s = (utc_ns - a.utc_ns) / 1e9;
  if (lo < len_ && Get(lo).mode >= 2) {  // bracketed by two fixes
    const gnss::Tpv& b = Get(lo);
    const double w =
        static_cast<double>(utc_ns - a.utc_ns) / static_cast<double>(b.utc_ns - a.utc_ns);
    auto mix = [w](double x, double y) { return x + w * (y - x); };
    p.lat_deg = mix(a.lat_deg, b.lat_deg);
    // Across the antimeridian (179.9 → -179.9) the short way, back in [-180, 180).
    double dlon = b.lon_deg - a.lon_deg;
    if (dlon > 180) dlon -= 360;
    if (dlon < -180) dlon += 360;
    p.lon_deg = a.lon_deg + w * dlon;
    if (p.lon_deg >= 180) p.lon_deg -= 360;
    if (p.lon_deg < -180) p.lon_deg += 360;
    p.alt_m = mix(a.alt_m, b.alt_m);  // NaN when either has none
    p.eph_m = std::max(a.eph_m, b.eph_m);
    p.epv_m = std::max(a.epv_m, b.epv_m);
    p.fix = std::min(a.mode, b.mode);
  }
  if (p.fix < 3) p.alt_m = gnss::kNaN;  // a 2-D fix has no height
  p.heading_deg = Heading(a, lo < len_ && Get(lo).mode >= 2 ? &Get(lo) : nullptr, utc_ns);
  p.stale = p.age_s > o_.stale_s;
  return p;
}

// The course over ground between two fixes (the short way round), plus the
// mounting offset, in [0, 360); NaN when a fix has none or the rig is slower than
// min_speed_m_s, where the course is noise.
double PositionTrack::Heading(const gnss::Tpv& a, const gnss::Tpv* b,
                              int64_t utc_ns) const {
  auto usable = [this](const gnss::Tpv& r) {
    return std::isfinite(r.track_deg) &&
           !(std::isfinite(r.speed_m_s) && r.speed_m_s < o_.min_speed_m_s);
  };
  if (!usable(a)) return gnss::kNaN;
  double h = a.track_deg;
  if (b && usable(*b)) {
    const double w = static_cast<double>(utc_ns - a.utc_ns) /
                     static_cast<double>(b->utc_ns - a.utc_ns);
    double dh = std::fmod(b->track_deg - a.track_deg, 360.0);
    if (dh > 180) dh -= 360;
    if (dh < -180) dh += 360;
    h += w * dh;
  }
  h = std::fmod(h + o_.heading_offset_deg, 360.0);
  return h < 0 ? h + 360 : h;
}

void SetPositions(const PositionTrack& track, std::vector<TensorFrame>* frames) {
  for (TensorFrame& f : *frames) f.position = track.At(f.utc_ns);
}

}  // namespace tensorcal::rig
