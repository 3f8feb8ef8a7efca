// ObservedPlatform: the session's platform, seen by the rest of the daemon.
// It forwards every call to the real driver and, on the way, records what it
// read (for the capture, through a RecordBox the processing loop drains) and
// the platform's state and last error (on the status board), so a platform
// outage shows in STATUS and the capture holds where the platform was.
//
// Threading: the platform belongs to the session's thread; RecordBox and
// StatusBoard are safe from any thread.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include "capture/capture.h"
#include "daemon/status_board.h"
#include "drivers/platform/platform.h"

namespace tensorcal::daemon {

// Capture records made off the processing thread, waiting for it.
class RecordBox {
 public:
  void Post(capture::Record r);
  void Take(std::vector<capture::Record>* out);

 private:
  std::mutex mu_;
  std::vector<capture::Record> records_;
};

class ObservedPlatform final : public drivers::platform::Platform {
 public:
  // board and box are lent and must outlive this.
  ObservedPlatform(std::unique_ptr<drivers::platform::Platform> real, StatusBoard* board,
                   RecordBox* box)
      : real_(std::move(real)), board_(board), box_(box) {}
  Status MoveTo(const drivers::platform::Vec3& attitude_deg) override;
  Status Stop() override;
  Status Home() override;
  Result<drivers::platform::PlatformState> Read() override;
  Result<drivers::platform::PlatformState> WaitInPosition(int timeout_ms) override;
  std::string name() const override { return real_->name(); }

 private:
  Status Command(capture::PlatformCommand::Kind kind, const drivers::platform::Vec3& a,
                 const Status& s);
  Result<drivers::platform::PlatformState> Reading(
      Result<drivers::platform::PlatformState> r);
  std::unique_ptr<drivers::platform::Platform> real_;
  StatusBoard* board_;
  RecordBox* box_;
};

}  // namespace tensorcal::daemon
