// RotatingCapture: the daemon's capture (docs/capture-format.md) in
// STATE_DIR/captures, a new file each rotate_mb or rotate_h, each with the
// rig's header so it replays on its own.
//
//   RotatingCapture cap(opts, header_json);
//   cap.Open();                   // a failure leaves it "failing"; it retries
//   cap.AddAdc(block);            // buffered, or counted as lost while failing
//   cap.Tick();                   // on the processing loop: flush, rotate, retry
//   board.SetOutput("capture", cap.Health());
//
// A write that fails (a full disk) does not stop the daemon and does not grow
// memory: the file is closed, what was buffered for it is dropped and counted,
// records are counted as lost while it fails, and a new file is tried every
// retry_s. The first ADC block of the new file carries a gap marker naming the
// loss, so a replay reports the hole. Errors reach the log at most once per
// log_every_s, with a count of the ones held back.
//
// Threading: the processing thread only (Health() is copied to the board).
#pragma once

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "common/result.h"
#include "daemon/error_throttle.h"
#include "daemon/sink.h"

namespace tensorcal::daemon {

struct RotatingCaptureOptions {
  std::string folder;       // where the captures go (STATE_DIR/captures)
  double rotate_mb = 512;   // a new file beyond this size (MB, 1e6 bytes)
  double rotate_h = 6;      // or this age
  double retry_s = 1;       // while failing, how often a new file is tried
  double log_every_s = 60;  // at most one error line per this, with a count
  double flush_s = 1.0;     // the writer's flush period (bounds what is buffered)
  bool IsValid(std::string* error) const;
};

class RotatingCapture {
 public:
  RotatingCapture(RotatingCaptureOptions o, std::string header_json);
  ~RotatingCapture();
  // Opens the first file; on error (returned, naming it) the capture is failing
  // and Tick() tries again.
  Status Open();
  void Add(const capture::Record& r);
  // An ADC block; the first one after a loss is marked as following a gap.
  void AddAdc(const drivers::adc::AdcBlock& b);
  // Flushes when due; rotates when the file is big or old enough; retries a
  // new file while failing.
  void Tick();
  // "ok", or "failing: <why>" with the records lost since start.
  SinkHealth Health() const;
  // What waits in memory for the next write.
  size_t buffered_bytes() const { return w_ ? w_->buffered_bytes() : 0; }
  std::string path() const { return w_ ? w_->path() : ""; }
  // Every file opened so far, the current one last.
  const std::vector<std::string>& files() const { return files_; }

 private:
  // Closes the current file (if any) and opens the next; false when failing.
  bool OpenNext();
  void Fail(const std::string& why);
  RotatingCaptureOptions o_;
  std::string header_;
  std::unique_ptr<capture::CaptureWriter> w_;
  std::chrono::steady_clock::time_point opened_, tried_;
  std::vector<std::string> files_;
  std::string why_;        // empty while ok
  std::string lost_why_;   // the last failure, for the gap marker after it
  uint64_t pending_ = 0;   // records buffered since the last good flush
  uint64_t dropped_ = 0;   // records lost since start
  uint64_t lost_now_ = 0;  // records lost since the last good write
  ErrorThrottle throttle_;
};

}  // namespace tensorcal::daemon
