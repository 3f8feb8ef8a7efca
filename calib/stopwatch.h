// A scope's wall time added to a running total, for the solve's phase times
// (calib::SolvePhases): steady_clock, a few tens of nanoseconds a scope.
//
//   double fit_ms = 0;
//   { const ScopeTimer t(&fit_ms); Fit(); }  // fit_ms += the time Fit() took
#pragma once

#include <chrono>

namespace tensorcal::calib {

class ScopeTimer {
 public:
  explicit ScopeTimer(double* total_ms)
      : total_ms_(total_ms), start_(std::chrono::steady_clock::now()) {}
  ~ScopeTimer() {
    *total_ms_ += std::chrono::duration<double, std::milli>(
                      std::chrono::steady_clock::now() - start_)
                      .count();
  }
  ScopeTimer(const ScopeTimer&) = delete;
  ScopeTimer& operator=(const ScopeTimer&) = delete;

 private:
  double* total_ms_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace tensorcal::calib
