// ErrorThrottle: at most one log line per output per period (a minute by
// default), with a count of the ones held back, so that a full disk writes one
// line a minute instead of thousands.
//
//   ErrorThrottle t;                                  // one per output
//   if (auto line = t.Note("disk full")) spdlog::error("capture: {}", *line);
//
// Threading: one thread (the output's).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

namespace tensorcal::daemon {

class ErrorThrottle {
 public:
  using Clock = std::chrono::steady_clock;
  explicit ErrorThrottle(double period_s = 60) : period_(period_s) {}
  // The line to log now: `why`, followed by how many were held back since the
  // last line; nullopt while within the period of the last line.
  std::optional<std::string> Note(const std::string& why, Clock::time_point now) {
    if (logged_once_ && now - last_ < period_) {
      ++held_;
      return std::nullopt;
    }
    std::string line = why;
    if (held_ > 0)
      line += " (and " + std::to_string(held_) + " more errors since the last line)";
    logged_once_ = true;
    last_ = now;
    held_ = 0;
    return line;
  }
  std::optional<std::string> Note(const std::string& why) {
    return Note(why, Clock::now());
  }
  // Held back since the last line.
  uint64_t held() const { return held_; }

 private:
  std::chrono::duration<double> period_;
  bool logged_once_ = false;
  Clock::time_point last_{};
  uint64_t held_ = 0;
};

}  // namespace tensorcal::daemon
