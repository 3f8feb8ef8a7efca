// TargetChain: frames into the survey's local frame, through the live locator,
// and targets back onto the earth.
#include "rig/target_chain.h"

#include <algorithm>
#include <cmath>

namespace tensorcal::rig {

TargetChain::TargetChain(const locate::Options& o, double height_m)
    : height_m_(height_m), live_(o) {}

bool TargetChain::Take(const TensorFrame& f, locate::Frame* out, const char** why) {
  const FramePosition* p = f.position ? &*f.position : nullptr;
  if (f.calibration.str().empty()) {
    *why = "no calibration";
  } else if (!p || p->fix < 2 || !std::isfinite(p->lat_deg)) {
    *why = "no fix";
  } else if (!std::isfinite(p->heading_deg)) {
    *why = "no heading";
  } else {
    if (!origin_) origin_.emplace(p->lat_deg, p->lon_deg);
    out->utc_ns = f.utc_ns;
    out->centre_enu = origin_->ToEnu(p->lat_deg, p->lon_deg, height_m_);
    out->heading_deg = p->heading_deg;
    out->roll_deg = p->roll_deg;
    out->pitch_deg = p->pitch_deg;
    out->b = f.b;
    return true;
  }
  return false;
}

std::vector<formats::TargetRecord> TargetChain::Add(std::span<const TensorFrame> frames) {
  taken_.clear();
  const char* why = nullptr;
  for (const TensorFrame& f : frames) {
    locate::Frame lf;
    if (Take(f, &lf, &why)) taken_.push_back(lf);
  }
  skipped_ += frames.size() - taken_.size();
  idle_ = taken_.empty() && why ? why : "";
  if (taken_.empty()) return {};
  calibration_ = frames.back().calibration.str();
  return Keep(live_.Add(taken_));
}

std::vector<formats::TargetRecord> TargetChain::Finish() { return Keep(live_.Finish()); }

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
