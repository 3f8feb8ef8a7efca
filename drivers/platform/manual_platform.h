// A platform turned by hand: no Modbus. The operator is told where to turn the
// cross; "in position" means the field has been still for a while, as seen in
// the ADC data fed to the StillnessDetector.
//
//   StillnessDetector still({.window = 200, .max_sd_nT = 2.0});
//   ... for each frame: still.Add(centre_field_nT);
//   auto p = MakeManualPlatform(&still, [](const std::string& say) { log(say); });
//   p->MoveTo({0, 0, 90});           // says "turn the cross to …"
//   p->WaitInPosition(60000);         // returns once the field is still
#pragma once

#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <string>

#include "drivers/platform/platform.h"

namespace tensorcal::drivers::platform {

struct StillnessOptions {
  size_t window = 200;     // frames the spread is measured over
  double max_sd_nT = 2.0;  // still: every axis' standard deviation below this
  double hold_s = 1.0;     // and for this long
  bool IsValid(std::string* error) const;
};

// Safe to feed from the processing thread and to ask from the sampler's.
class StillnessDetector {
 public:
  explicit StillnessDetector(StillnessOptions o) : o_(o) {}
  void Add(const Vec3& field_nT, double t_s);
  bool still() const;
  // The largest per-axis standard deviation over the window, nT.
  double spread() const;
  // Seconds the field has been still (0 when it is not).
  double still_for() const;
  void Reset();

 private:
  StillnessOptions o_;
  mutable std::mutex mu_;
  std::deque<Vec3> frames_;
  double last_t_ = 0, still_since_ = -1;
};

std::unique_ptr<Platform> MakeManualPlatform(StillnessDetector* still,
                                             std::function<void(const std::string&)> say);

}  // namespace tensorcal::drivers::platform
