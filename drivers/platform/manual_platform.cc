// A platform turned by hand: postures from stillness.
#include "drivers/platform/manual_platform.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

namespace tensorcal::drivers::platform {

bool StillnessOptions::IsValid(std::string* error) const {
  if (window < 10 || !(max_sd_nT > 0) || hold_s < 0) {
    *error = "stillness needs window ≥ 10 frames, max_sd_nT > 0 and hold_s ≥ 0";
    return false;
  }
  return true;
}

namespace {

// The largest per-axis standard deviation of the frames, computed about their
// mean (a running sum of squares of ~5e4 nT values would lose the nT).
double Spread(const std::deque<Vec3>& frames) {
  if (frames.size() < 2) return INFINITY;
  Vec3 mean = Vec3::Zero(), var = Vec3::Zero();
  for (const Vec3& f : frames) mean += f;
  mean /= static_cast<double>(frames.size());
  for (const Vec3& f : frames) var += (f - mean).cwiseProduct(f - mean);
  return (var / static_cast<double>(frames.size())).cwiseSqrt().maxCoeff();
}

}  // namespace

void StillnessDetector::Add(const Vec3& b, double t) {
  std::lock_guard<std::mutex> l(mu_);
  frames_.push_back(b);
  if (frames_.size() > o_.window) frames_.pop_front();
  last_t_ = t;
  if (frames_.size() < o_.window || Spread(frames_) > o_.max_sd_nT) {
    still_since_ = -1;
  } else if (still_since_ < 0) {
    still_since_ = t;
  }
}

bool StillnessDetector::still() const {
  std::lock_guard<std::mutex> l(mu_);
  return still_since_ >= 0 && last_t_ - still_since_ >= o_.hold_s;
}

double StillnessDetector::still_for() const {
  std::lock_guard<std::mutex> l(mu_);
  return still_since_ >= 0 ? last_t_ - still_since_ : 0;
}

double StillnessDetector::spread() const {
  std::lock_guard<std::mutex> l(mu_);
  return Spread(frames_);
}

void StillnessDetector::Reset() {
  std::lock_guard<std::mutex> l(mu_);
  frames_.clear();
  still_since_ = -1;
}

namespace {

class ManualPlatform final : public Platform {
 public:
  ManualPlatform(StillnessDetector* s, std::function<void(const std::string&)> say)
      : still_(s), say_(std::move(say)) {}
  Status MoveTo(const Vec3& a) override {
    target_ = a;
    char b[160];
    std::snprintf(
        b, sizeof b,
        "turn the cross to roll %.1f°, pitch %.1f°, yaw %.1f° and hold it still", a.x(),
        a.y(), a.z());
    say_(b);
    moved_ = std::chrono::steady_clock::now();
    return Status::Ok();
  }
  Status Stop() override { return Status::Ok(); }
  Status Home() override { return MoveTo(Vec3::Zero()); }
  Result<PlatformState> Read() override {
    PlatformState s;
    s.attitude_deg = target_;  // the operator's claim; the data decide the rest
    s.in_position = still_->still();
    s.moving = !s.in_position;
    return s;
  }
  Result<PlatformState> WaitInPosition(int timeout_ms) override {
    const auto end =
        std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    // Stillness must begin after the request, or the old posture would count.
    bool seen_motion_or_waited = false;
    while (std::chrono::steady_clock::now() < end) {
      if (!still_->still()) seen_motion_or_waited = true;
      if (std::chrono::steady_clock::now() - moved_ > std::chrono::seconds(3))
        seen_motion_or_waited = true;
      if (seen_motion_or_waited && still_->still()) return Read();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    char b[160];
    std::snprintf(
        b, sizeof b,
        "platform manual: the field was not still within %.0f s (spread %.1f nT)",
        timeout_ms / 1000.0, still_->spread());
    return Error(b);
  }
  std::string name() const override { return "platform manual"; }

 private:
  StillnessDetector* still_;
  std::function<void(const std::string&)> say_;
  Vec3 target_ = Vec3::Zero();
  std::chrono::steady_clock::time_point moved_ = std::chrono::steady_clock::now();
};

}  // namespace

std::unique_ptr<Platform> MakeManualPlatform(
    StillnessDetector* still, std::function<void(const std::string&)> say) {
  return std::make_unique<ManualPlatform>(still, std::move(say));
}

}  // namespace tensorcal::drivers::platform
