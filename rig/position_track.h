// PositionTrack: a small ring of the receiver's recent reports, and the rig's
// position at a frame's time from them (docs/timing.md). Pure: reports in, positions
// out, no clock, so the daemon and `tensorcal replay` give the same frames.
//
//   PositionTrack track({.stale_s = 2});
//   track.Add(tpv);                                 // in the order they arrive
//   rig::FramePosition p = track.At(frame.utc_ns);  // fix, lat/lon/alt, age, stale
//
// At(t) takes the last report at or before t (by the fix's own time) and the
// first after it: between two fixes, lat, lon and alt are linear in time (alt
// NaN when either has none; lon the short way across ±180°, kept in [-180, 180))
// and fix is the lower of the two modes; after the
// newest fix it is held. age_s is t minus the fix at or before t; stale is
// age_s > stale_s. When the report at or before t has no fix (mode < 2), or
// there is none, the frame has fix 0 (age from the last fix, NaN if none).
// A frame before the first report has fix 0 and age NaN. Reports whose time is
// not after the newest one's are dropped (the ring is in time order).
//
// Threading: belongs to the processing thread.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "drivers/gnss/gnss.h"
#include "rig/tensor_frame.h"

namespace tensorcal::rig {

struct PositionTrackOptions {
  double stale_s = 2;     // a frame further than this from its fix is stale
  size_t capacity = 256;  // reports held (at 10 Hz: 25 s)
  // The attitude's source today is the course over ground with the rig level:
  // heading = course + heading_offset_deg ([gnss], for a rig mounted askew),
  // none below min_speed_m_s. An IMU would set the frame's attitude instead.
  double heading_offset_deg = 0;
  double min_speed_m_s = 0.3;
};

class PositionTrack {
 public:
  explicit PositionTrack(PositionTrackOptions o = {});
  // False when it was dropped (no time, or not after the newest).
  bool Add(const drivers::gnss::Tpv& report);
  FramePosition At(int64_t utc_ns) const;
  size_t size() const { return len_; }
  // The newest report held (nullptr when none).
  const drivers::gnss::Tpv* newest() const;
  const PositionTrackOptions& options() const { return o_; }

 private:
  const drivers::gnss::Tpv& Get(size_t k) const;  // k-th oldest
  FramePosition NoFix(size_t upto, int64_t utc_ns) const;
  double Heading(const drivers::gnss::Tpv& a, const drivers::gnss::Tpv* b,
                 int64_t utc_ns) const;

  PositionTrackOptions o_;
  size_t capacity_;                       // reports held: o_.capacity, at least 2
  std::vector<drivers::gnss::Tpv> ring_;  // capacity_ rounded up to a power of two
  size_t mask_ = 0;                       // ring_.size() - 1
  size_t head_ = 0, len_ = 0;             // the oldest is at head_
};

// Every frame's position from the track (the daemon and replay alike).
void SetPositions(const PositionTrack& track, std::vector<TensorFrame>* frames);

}  // namespace tensorcal::rig
