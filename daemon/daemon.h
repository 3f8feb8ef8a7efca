// tensorcald: the rig daemon. Opens the devices of the config, writes their raw
// stream to a capture, applies the active calibration, and streams calibrated
// tensors to clients.
//
// Threads: one acquisition thread per device (the ADC, the magnetometer), each
// owning its driver and pushing into a lock-free SpscQueue; the processing loop
// (the thread that calls Run) owns the capture writer, the Processor and the
// stream publishing; the StreamServer has its own thread. Signals only set
// flags that the processing loop reads.
#pragma once

#include <csignal>
#include <string>

namespace tensorcal::daemon {

class Daemon {
 public:
  explicit Daemon(std::string config_path) : config_path_(std::move(config_path)) {}
  // Runs until SIGTERM/SIGINT; returns the process exit code.
  int Run();
  // Async-signal-safe: what the signal handlers call.
  static void RequestStop() { stop_ = 1; }
  static void RequestReload() { reload_ = 1; }

 private:
  std::string config_path_;
  static volatile std::sig_atomic_t stop_, reload_;
};

}  // namespace tensorcal::daemon
