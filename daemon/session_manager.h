// SessionManager: starts the calibration session a config names (when it has
// not run yet and none is running), with its own platform connection, and
// keeps the SessionRunner (daemon/session.h) that runs it.
//
// Threading: the processing thread; the runner has a thread of its own and
// meets the processing loop only in the PostureWindow, the publish hook (which
// must be safe from its thread) and the activated flag.
#pragma once

#include <atomic>
#include <functional>
#include <memory>
#include <string>

#include "daemon/config.h"
#include "daemon/device_set.h"
#include "daemon/observed_platform.h"
#include "daemon/session.h"

namespace tensorcal::daemon {

class SessionManager {
 public:
  // publish: SESSION lines, from the runner's thread.
  // board and box (the platform's capture records) are lent and outlive this.
  SessionManager(PostureWindow* window, StatusBoard* board, RecordBox* box,
                 std::function<void(const std::string&)> publish)
      : window_(window), board_(board), box_(box), publish_(std::move(publish)) {}
  ~SessionManager() { Stop(); }
  // Starts c's session if it is pending and none runs (true when it did);
  // capture: the capture's path for session.json. The error says why not.
  Result<bool> MaybeStart(const Config& c, const DeviceSet& devices,
                          const std::string& capture);
  // Leaves the session resumable (its postures so far stay on disk).
  void Stop();
  std::string state() const { return runner_ ? runner_->state() : "idle"; }
  // Whether a session is turning the platform or calibrating now.
  bool running() const { return runner_ && runner_->active(); }
  // True once after a session put a new active.json in place.
  bool TakeActivated() { return activated_.exchange(false); }

 private:
  PostureWindow* window_;
  StatusBoard* board_;
  RecordBox* box_;
  std::function<void(const std::string&)> publish_;
  std::atomic<bool> activated_{false};
  std::unique_ptr<SessionRunner> runner_;
};

}  // namespace tensorcal::daemon
