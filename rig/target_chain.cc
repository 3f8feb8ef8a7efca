// TargetChain: frames into the survey's local frame, through the live locator,
// and targets back onto the earth.
#include "rig/target_chain.h"

#include <algorithm>
#include <cmath>

namespace tensorcal::rig {

TargetChain::TargetChain(const locate::Options& o, double height_m,
                         const PositionTrackOptions& track)
    : height_m_(height_m), live_(o), track_(track) {}

void TargetChain::AddFix(const drivers::gnss::Tpv& report) {
  reports_ = true;
  track_.Add(report);
}

bool TargetChain::Take(int64_t utc_ns, const CalibrationId& calibration,
                       const std::optional<FramePosition>& position,
                       const calib::PostureVectors& b, locate::Frame* out,
                       const char** why) {
  const FramePosition* p = position ? &*position : nullptr;
  if (calibration.str().empty()) {
    *why = "no calibration";
  } else if (!p || p->fix < 2 || !std::isfinite(p->lat_deg)) {
    *why = "no fix";
  } else if (!std::isfinite(p->heading_deg)) {
    *why = "no heading";
  } else {
    if (!origin_) origin_.emplace(p->lat_deg, p->lon_deg);
    out->utc_ns = utc_ns;
    out->centre_enu = origin_->ToEnu(p->lat_deg, p->lon_deg, height_m_);
    out->heading_deg = p->heading_deg;
    out->roll_deg = p->roll_deg;
    out->pitch_deg = p->pitch_deg;
    out->b = b;
    return true;
  }
  return false;
}

void TargetChain::Release(bool all, const char** why) {
  const drivers::gnss::Tpv* newest = track_.newest();
  const int64_t last = held_.empty() ? 0 : held_.back().utc_ns;
  const auto wait_ns = static_cast<int64_t>(track_.options().stale_s * 1e9);
  while (!held_.empty()) {
    const Held& h = held_.front();
    const bool bracketed = newest && newest->utc_ns >= h.utc_ns;
    if (!all && !bracketed && last - h.utc_ns <= wait_ns) break;
    locate::Frame lf;
    if (Take(h.utc_ns, h.calibration, track_.At(h.utc_ns), h.b, &lf, why)) {
      taken_.push_back(lf);
    } else {
      ++skipped_;
    }
    held_.pop_front();
  }
}

std::vector<formats::TargetRecord> TargetChain::Add(std::span<const TensorFrame> frames) {
  taken_.clear();
  const char* why = nullptr;
  if (reports_) {
    for (const TensorFrame& f : frames) held_.push_back({f.utc_ns, f.calibration, f.b});
    Release(false, &why);
  } else {
    for (const TensorFrame& f : frames) {
      locate::Frame lf;
      if (Take(f.utc_ns, f.calibration, f.position, f.b, &lf, &why)) taken_.push_back(lf);
    }
    skipped_ += frames.size() - taken_.size();
  }
  idle_ = taken_.empty() && why ? why : "";
  if (!frames.empty()) calibration_ = frames.back().calibration.str();
  if (taken_.empty()) return {};
  return Keep(live_.Add(taken_));
}

std::vector<formats::TargetRecord> TargetChain::Finish() {
  taken_.clear();
  const char* why = nullptr;
  Release(true, &why);
  std::vector<formats::TargetRecord> out;
  if (!taken_.empty()) out = Keep(live_.Add(taken_));
  for (formats::TargetRecord& r : Keep(live_.Finish())) out.push_back(std::move(r));
  return out;
}

// Placed on the earth and kept by id (an update replaces its earlier self).
std::vector<formats::TargetRecord> TargetChain::Keep(
    const std::vector<locate::Target>& out) {
  std::vector<formats::TargetRecord> changed;
  for (const locate::Target& t : out) {
    formats::TargetRecord r{t, 0, 0, calibration_};
    std::tie(r.lat_deg, r.lon_deg) =
        origin_->ToLatLon(t.position_enu.x(), t.position_enu.y());
    auto it = std::find_if(found_.begin(), found_.end(),
                           [&](const auto& f) { return f.target.id == t.id; });
    if (it == found_.end()) {
      found_.push_back(r);
    } else {
      *it = r;
    }
    changed.push_back(std::move(r));
  }
  std::sort(found_.begin(), found_.end(),
            [](const auto& a, const auto& b) { return a.target.id < b.target.id; });
  return changed;
}

}  // namespace tensorcal::rig
