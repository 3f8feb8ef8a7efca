// SessionManager: the session a config names.
#include "daemon/session_manager.h"

namespace tensorcal::daemon {

Result<bool> SessionManager::MaybeStart(const Config& c, const DeviceSet& devices,
                                        const std::string& capture) {
  if (!SessionRunner::Pending(c) || state().rfind("running", 0) == 0) return false;
  auto p = devices.OpenPlatform(c, window_);
  if (!p) return Error("session " + c.session + ": " + p.error());
  runner_.reset();
  runner_ = std::make_unique<SessionRunner>(
      c, window_, std::make_unique<ObservedPlatform>(std::move(*p), board_, box_),
      capture, SessionRunner::Hooks{publish_, [this] { activated_ = true; }});
  runner_->Start();
  return true;
}

void SessionManager::Stop() {
  if (runner_) runner_->Stop();
}

}  // namespace tensorcal::daemon
