// RotatingCapture: the daemon's capture (docs/capture-format.md) in
// STATE_DIR/captures, a new file each rotate_mb or rotate_h, each with the
// rig's header so it replays on its own.
//
//   RotatingCapture cap(opts, header_json);
//   cap.Writer()->AddAdc(block);   // nullptr while no file is open
//   cap.Tick();                    // on the processing loop: flush, maybe rotate
//
// Threading: the processing thread only.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "capture/capture.h"
#include "common/result.h"

namespace tensorcal::daemon {

struct RotatingCaptureOptions {
  std::string folder;      // where the captures go (STATE_DIR/captures)
  double rotate_mb = 512;  // a new file beyond this size (MB, 1e6 bytes)
  double rotate_h = 6;     // or this age
  bool IsValid(std::string* error) const;
};

class RotatingCapture {
 public:
  RotatingCapture(RotatingCaptureOptions o, std::string header_json);
  ~RotatingCapture();
  // Opens the first file; the error names it.
  Status Open();
  capture::CaptureWriter* Writer() { return w_.get(); }
  std::string path() const { return w_ ? w_->path() : ""; }
  // Flushes when due; rotates when the file is big or old enough.
  Status Tick();
  // Every file opened so far, the current one last.
  const std::vector<std::string>& files() const { return files_; }

 private:
  RotatingCaptureOptions o_;
  std::string header_;
  std::unique_ptr<capture::CaptureWriter> w_;
  std::chrono::steady_clock::time_point opened_;
  std::vector<std::string> files_;
};

}  // namespace tensorcal::daemon
